"""``srcdob report``: the design report (``report.html`` and ``report.pdf``) of a study.

``srcdob report [--config F] --out DIR`` runs every stage of the study in memory
(:func:`srcdob.pipeline.run_study`) and writes only the report: ``DIR/report.html``,
``DIR/report.pdf`` and the report's data ``DIR/report/report.json``.  ``srcdob report --from
DIR`` prints the report again from the data a finished ``srcdob run --out DIR`` (or ``srcdob
report``) saved, without recomputing; it writes into ``DIR`` unless ``--out`` says otherwise.
The exit code is the run's (1 when a stage failed, e.g. an infeasible tuning specification,
whose report says so at the top); 2 on bad input.

While the study runs, its progress goes to stderr (:mod:`srcdob.commands.progress`: bars on a
terminal, a line per stage elsewhere); ``--quiet`` silences it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from srcdob.commands import add_config, config_from_args
from srcdob.commands.progress import StageDisplay
from srcdob.commands.reporting import add_quiet, stage_study_report, sweep_of, with_sweep
from srcdob.errors import InputError
from srcdob.io import check_output_folder, staged_output
from srcdob.pipeline import STAGES

if TYPE_CHECKING:
    pass

__all__ = [
    "add_arguments",
    "run",
]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    parser.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="directory to write report.html, report.pdf and report/report.json into "
        "(required unless --from is given; default with --from: that directory)",
    )
    parser.add_argument(
        "--from",
        dest="from_dir",
        metavar="DIR",
        default=None,
        help="rebuild the report of a finished run from DIR/report/report.json, without "
        "recomputing",
    )
    parser.add_argument(
        "--sweep",
        metavar="DIR",
        default=None,
        help="add the summary of a finished `srcdob sweep` (DIR/sweep.json and its figures) "
        "as a section of the report",
    )
    add_quiet(parser)


def run(args: argparse.Namespace) -> int:
    from srcdob.pipeline import run_study
    from srcdob.reports.report import load_report_data, stage_report, write_report

    if args.from_dir is not None:
        if args.config is not None:
            raise InputError("--config", args.config, "not with --from (the run's study is used)")
        extra = sweep_of(args)
        data = with_sweep(load_report_data(args.from_dir), extra)
        if args.out is None or Path(args.out).resolve() == Path(args.from_dir).resolve():
            # beside the run's other files: the three report files replaced, each atomically
            written = [p.as_posix() for p in write_report(args.from_dir, data, save_data=False)]
        else:
            with staged_output(args.out) as files:
                stage_report(files, data)
            written = [Path(args.out, name).as_posix() for name in files.names]
        print(f"wrote {', '.join(written)}", file=sys.stderr)
        return 0
    if args.out is None:
        raise InputError("--out", None, "required (or --from DIR to rebuild a finished run)")
    from srcdob.params import Study

    study = config_from_args(args)
    if not isinstance(study, Study):  # a robot file: each joint's report and the robot's
        from srcdob.commands.robots import report_robot

        if args.sweep is not None:
            raise InputError("--sweep", args.sweep, "not with a robot file (give one study)")
        return report_robot(args, study)
    check_output_folder(args.out)
    sweep = sweep_of(args)  # read once, before the study runs (a bad --sweep stops here)
    with StageDisplay(len(STAGES) + 1, "srcdob report", quiet=args.quiet) as progress:
        results = run_study(
            study, started=progress.started, finished=progress.finished, progress=progress.step
        )
        for stage, message in results.failures.items():
            progress.echo(f"srcdob report: {stage}: {message}", sys.stderr)
        with staged_output(args.out) as files:
            written = stage_study_report(results, files, args, "report", progress, sweep=sweep)
            if not written:
                raise InputError("--out", args.out, "no stage produced a result: nothing to report")
    print(f"wrote {', '.join(written)} to {Path(args.out).as_posix()}", file=sys.stderr)
    return results.exit_code
