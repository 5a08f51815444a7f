"""``srcdob run``: the main job on a study — verify, derive, analyse, simulate, tune, certify.

:func:`srcdob.pipeline.run_study` runs the stages; this command writes each stage's files into
its own folder under ``--out`` as the stage finishes and prints what the stage's own command
prints. The exit code is 1 when a check failed, a tuning specification is infeasible or a
design is unstable (later stages still run unless they need the failed stage's result), 2 on
bad input (before anything is written).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from srcdob.commands import add_config, study_from_args
from srcdob.errors import CheckFailed
from srcdob.io import staged_output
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


def _finished(out: Path, stage: str, result: Any) -> None:
    from srcdob.reports import outputs

    if isinstance(result, CheckFailed):  # e.g. an infeasible tuning spec: report, go on
        print(f"srcdob {stage}: {result}", file=sys.stderr)
        return
    if result is None:
        print(f"== srcdob {stage}: skipped (it needs the output of a failed stage)")
        return
    folder = out / FOLDERS.get(stage, stage)
    if stage == "verify":
        print(outputs.verification_text(result))
        return
    with staged_output(folder) as files:
        if stage == "derive":
            outputs.write_derivation(files, result)
        elif stage == "analyse":
            outputs.write_analysis(files, result)
        elif stage == "simulate":
            outputs.write_simulation(files, result)
        elif stage == "tune":
            outputs.write_tuning(files, result)
        else:
            outputs.write_certificates(files, result)
    text = {
        "derive": lambda: outputs.derivation_text(result),
        "analyse": lambda: outputs.analysis_text(result),
        "simulate": lambda: outputs.simulation_text(result),
        "tune": lambda: outputs.tuning_text(result),
        "certify": lambda: outputs.certificates_text(result),
    }[stage]()
    print(text)
    print(f"wrote {', '.join(files.names)} to {folder.as_posix()}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from srcdob.pipeline import run_study

    study = study_from_args(args)
    out = Path(args.out)
    results = run_study(
        study,
        skip=args.skip,
        started=lambda stage: print(f"== srcdob {stage}"),
        finished=lambda stage, result: _finished(out, stage, result),
    )
    code = results.exit_code
    print(f"== done: results in {args.out}" + ("" if code == 0 else f" (exit code {code})"))
    return code
