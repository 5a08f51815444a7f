"""``srcdob run``: the main job on a study — verify, derive, analyse, simulate, tune, certify.

Each stage is the sub-command of the same name, writing into its own folder under ``--out``;
the exit code is the worst of the stages' (1: a check failed or a tuning specification is
infeasible — later stages still run unless they need the failed stage's output; 2: bad input
stops at once).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from srcdob.commands import add_config
from srcdob.errors import CheckFailed

__all__ = ["STAGES", "add_arguments", "run"]

# stage -> extra arguments its sub-command needs besides --config
STAGES: dict[str, list[str]] = {
    "verify": [],
    "derive": ["--out", "{out}/derivation"],
    "analyse": ["--out", "{out}/analysis"],
    "simulate": ["--out", "{out}/simulation"],
    "tune": ["--out", "{out}/tuning"],
    "certify": ["--gains", "{out}/tuning/gains.json", "--fast", "--out", "{out}/certificates"],
}


# stage -> the stages that read its output
NEEDED_BY: dict[str, set[str]] = {"tune": {"certify"}}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    parser.add_argument(
        "--out", metavar="DIR", default="results", help="directory to write into (default: results)"
    )
    parser.add_argument(
        "--skip",
        action="append",
        default=[],
        choices=sorted(STAGES),
        help="leave out a stage (repeatable)",
    )


def run(args: argparse.Namespace) -> int:
    worst = 0
    skip = set(args.skip)
    for stage, extra in STAGES.items():
        if stage in skip:
            if stage not in args.skip:
                print(f"== srcdob {stage}: skipped (it needs the output of a failed stage)")
            continue
        print(f"== srcdob {stage}")
        module = importlib.import_module(f"srcdob.commands.{stage}")
        parser = argparse.ArgumentParser(prog=f"srcdob {stage}")
        module.add_arguments(parser)
        argv = [a.format(out=Path(args.out).as_posix()) for a in extra]
        if args.config is not None:
            argv += ["--config", args.config]
        try:
            code = int(module.run(parser.parse_args(argv)))
        except CheckFailed as err:  # e.g. an infeasible tuning spec: report, go on
            print(f"srcdob {stage}: {err}", file=sys.stderr)
            code = 1
        worst = max(worst, code)
        if code != 0 and stage in NEEDED_BY:
            skip.update(NEEDED_BY[stage])
    print(f"== done: results in {args.out}" + ("" if worst == 0 else f" (exit code {worst})"))
    return worst
