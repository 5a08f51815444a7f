"""``srcdob run``: the main job on a study — verify, derive, analyse, simulate, tune, certify.

:func:`srcdob.pipeline.run_study` runs the stages; this command writes each stage's files into
its own folder under ``--out`` as the stage finishes and prints what the stage's own command
prints, and ends with the design report ``report.html`` and ``report.pdf`` (its data in
``report/report.json``, :mod:`srcdob.commands.report`). The exit code is 1 when a check
failed, a tuning specification is infeasible or a design is unstable (later stages still run
unless they need the failed stage's result), 2 on bad input (before anything is written).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from srcdob.commands import add_config, config_from_args
from srcdob.commands.progress import StageDisplay
from srcdob.commands.reporting import add_quiet, stage_study_report
from srcdob.commands.stages import write_stage
from srcdob.io import staged_output
from srcdob.params import Study
from srcdob.pipeline import STAGES

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    parser.add_argument(
        "--out", metavar="DIR", default="results", help="directory to write into (default: results)"
    )
    parser.add_argument(
        "--skip",
        action="append",
        default=[],
        choices=STAGES,
        help="leave out a stage (repeatable)",
    )
    add_quiet(parser)
    from srcdob.commands.robots import add_workers

    add_workers(parser)


def run(args: argparse.Namespace) -> int:
    """Run the stages, stage every file of the run (and the report) in memory, and move the
    whole set into ``--out`` at the end: an error or Ctrl-C leaves the previous results."""
    from srcdob.pipeline import run_study

    study = config_from_args(args)
    if not isinstance(study, Study):  # a robot file: each joint into DIR/<joint>/
        from srcdob.commands.robots import run_robot

        return run_robot(args, study)
    from srcdob.commands.robots import workers_of

    workers_of(args, None)  # --workers is for robot files
    stages = len(STAGES) - len(set(args.skip)) + 1  # and the report
    with (
        staged_output(args.out) as files,
        StageDisplay(stages, "srcdob run", quiet=args.quiet) as show,
    ):

        def started(stage: str) -> None:
            show.started(stage)
            if stage != "compare":
                show.echo(f"== srcdob {stage}")

        made: list[Any] = []

        def finished(stage: str, result: Any) -> None:
            library = write_stage(files, stage, result, show)
            if library is not None:
                made.append(library)
            show.finished(stage, result)

        results = run_study(
            study, skip=args.skip, started=started, finished=finished, progress=show.step
        )
        codegen = made[0] if made else None
        stage_study_report(results, files, args, "run", show, codegen=codegen)  # report files
    for name in sorted({n.split("/")[0] for n in files.names}):
        print(f"wrote {Path(args.out, name).as_posix()}", file=sys.stderr)
    code = results.exit_code
    print(f"== done: results in {args.out}" + ("" if code == 0 else f" (exit code {code})"))
    return code
