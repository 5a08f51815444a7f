"""Sub-commands of the ``srcdob`` CLI, one module each (``add_arguments`` and ``run``)."""

from __future__ import annotations

import argparse
import sys

from srcdob.params import Study, load_study

__all__ = ["add_config", "add_out", "print_warnings", "study_from_args"]


def add_config(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config",
        metavar="FILE",
        default=None,
        help="TOML study file (default: the built-in knee study of Table I)",
    )


def add_out(parser: argparse.ArgumentParser, default: str | None = None) -> None:
    parser.add_argument(
        "--out",
        metavar="DIR",
        default=default,
        required=default is None,
        help="directory to write into" + (f" (default: {default})" if default else ""),
    )


def print_warnings(study: Study) -> None:
    for note in study.warnings:
        print(f"warning: {note}", file=sys.stderr)


def study_from_args(args: argparse.Namespace) -> Study:
    """Load the study named by ``--config`` and print its warnings on stderr."""
    study = load_study(args.config)
    print_warnings(study)
    return study
