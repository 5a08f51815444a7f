"""``srcdob verify``: every identity checked exactly, and the paper's errata (exit 1 on failure)."""

from __future__ import annotations

import argparse
import json

from srcdob.commands import add_config, study_from_args

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")


def run(args: argparse.Namespace) -> int:
    from srcdob.pipeline import verify_study
    from srcdob.reports.outputs import verification_text

    verification = verify_study(study_from_args(args))
    if args.json:
        print(json.dumps(verification.as_dict(), indent=2, ensure_ascii=False))
    else:
        print(verification_text(verification))
    return 0 if verification.holds else 1
