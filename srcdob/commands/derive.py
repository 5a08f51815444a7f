"""``srcdob derive``: the derived expressions, checks and errata as LaTeX, Markdown and JSON."""

from __future__ import annotations

import argparse
import sys

from srcdob.commands import add_config, add_out, study_from_args
from srcdob.io import StagedOutput, staged_output

__all__ = ["add_arguments", "run", "write_derivation"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    add_out(parser)


def write_derivation(stage: StagedOutput, plant: dict[str, float]) -> bool:
    """Add derivation.{tex,md,json} to ``stage``; whether every check holds."""
    from srcdob.symbolic.artifacts import derivation, to_json, to_latex, to_markdown

    d = derivation(plant)
    stage.write_text("derivation.tex", to_latex(d))
    stage.write_text("derivation.md", to_markdown(d))
    stage.write_json("derivation.json", to_json(d))
    return all(c.holds for c in d.checks)


def run(args: argparse.Namespace) -> int:
    """Write the artifacts; exit 1 (after writing them: they record it) if a check fails."""
    study = study_from_args(args)
    with staged_output(args.out) as stage:
        holds = write_derivation(stage, study.plant.as_dict())
    print(f"wrote {', '.join(stage.names)} to {args.out}")
    if not holds:
        print("srcdob derive: a check failed (see the checks in derivation.md)", file=sys.stderr)
    return 0 if holds else 1
