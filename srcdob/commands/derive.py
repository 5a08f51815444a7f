"""``srcdob derive``: the derived expressions, checks and errata as LaTeX, Markdown and JSON."""

from __future__ import annotations

import argparse

from srcdob.commands import add_config, add_out, study_from_args
from srcdob.io import staged_output

__all__ = ["add_arguments", "run", "write_derivation"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    add_out(parser)


def write_derivation(stage: object, plant: dict[str, float]) -> None:
    """Add derivation.{tex,md,json} to a :class:`srcdob.io.StagedOutput`."""
    from srcdob.symbolic.artifacts import derivation, to_json, to_latex, to_markdown

    d = derivation(plant)
    stage.write_text("derivation.tex", to_latex(d))  # type: ignore[attr-defined]
    stage.write_text("derivation.md", to_markdown(d))  # type: ignore[attr-defined]
    stage.write_json("derivation.json", to_json(d))  # type: ignore[attr-defined]


def run(args: argparse.Namespace) -> int:
    study = study_from_args(args)
    with staged_output(args.out) as stage:
        write_derivation(stage, study.plant.as_dict())
    print(f"wrote {', '.join(stage.names)} to {args.out}")
    return 0
