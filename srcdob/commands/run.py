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
from srcdob.commands.report import StageProgress, add_quiet, quiet_stderr, stage_study_report
from srcdob.errors import CheckFailed
from srcdob.io import StagedOutput, staged_output
from srcdob.params import Study
from srcdob.pipeline import STAGES

__all__ = ["FOLDERS", "add_arguments", "run"]

# stage -> its folder under --out (verify writes nothing)
FOLDERS = {
    "derive": "derivation",
    "analyse": "analysis",
    "simulate": "simulation",
    "tune": "tuning",
    "certify": "certificates",
}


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


def _finished(files: StagedOutput, stage: str, result: Any) -> None:
    """Stage the files of a finished stage and print what its own command prints."""
    from srcdob.reports import outputs

    if isinstance(result, CheckFailed):  # e.g. an infeasible tuning spec: report, go on
        print(f"srcdob {stage}: {result}", file=sys.stderr)
        return
    if result is None:
        print(f"== srcdob {stage}: skipped (it needs the output of a failed stage)")
        return
    if stage == "verify":
        print(outputs.verification_text(result))
        return
    folder = files.folder(FOLDERS[stage])
    if stage == "derive":
        outputs.write_derivation(folder, result)
        print(outputs.derivation_text(result))
    elif stage == "analyse":
        outputs.write_analysis(folder, result)
        print(outputs.analysis_text(result))
        if result.unstable:
            print(f"srcdob analyse: {outputs.unstable_analysis_text(result)}", file=sys.stderr)
    elif stage == "simulate":
        outputs.write_simulation(folder, result)
        print(outputs.simulation_text(result))
        if result.unstable:
            names = ", ".join(result.unstable)
            print(f"srcdob simulate: unstable on the true plant: {names}", file=sys.stderr)
    elif stage == "tune":
        outputs.write_tuning(folder, result)
        print(outputs.tuning_text(result))
    else:
        outputs.write_certificates(folder, result)
        print(outputs.certificates_text(result))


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
    progress = StageProgress(len(STAGES) - len(set(args.skip)) + 1, "srcdob run", quiet=args.quiet)

    def started(stage: str) -> None:
        progress.started(stage)
        print(f"== srcdob {stage}")

    with staged_output(args.out) as files:

        def finished(stage: str, result: Any) -> None:
            _finished(files, stage, result)
            progress.finished(stage, result)

        with quiet_stderr(args.quiet):
            results = run_study(study, skip=args.skip, started=started, finished=finished)
        stage_study_report(results, files, args, "run", progress)  # report.html, .pdf
    for name in sorted({n.split("/")[0] for n in files.names}):
        print(f"wrote {Path(args.out, name).as_posix()}", file=sys.stderr)
    code = results.exit_code
    print(f"== done: results in {args.out}" + ("" if code == 0 else f" (exit code {code})"))
    return code
