"""``srcdob derive``: the derived expressions, checks and errata as LaTeX, Markdown and JSON."""

from __future__ import annotations

import argparse
import sys

from srcdob.commands import add_config, add_out, study_from_args
from srcdob.io import staged_output

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    add_out(parser)


def run(args: argparse.Namespace) -> int:
    """Write the artifacts; exit 1 (after writing them: they record it) if a check fails."""
    from srcdob.pipeline import derive_study
    from srcdob.reports.outputs import write_derivation

    derivation = derive_study(study_from_args(args))
    with staged_output(args.out) as stage:
        write_derivation(stage, derivation)
    print(f"wrote {', '.join(stage.names)} to {args.out}", file=sys.stderr)
    holds = all(c.holds for c in derivation.checks)
    if not holds:
        print("srcdob derive: a check failed (see the checks in derivation.md)", file=sys.stderr)
    return 0 if holds else 1
