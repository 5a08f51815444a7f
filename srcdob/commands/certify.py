"""``srcdob certify``: robust-stability certificates (cvxpy LMIs) for designs over J_L ranges.

Without ``--gains`` it certifies the paper's SRC+SRCDOB (ω_C = 50π, ω_Q = 600·2π) over the
study's J_L range; with ``--gains DIR/gains.json`` (written by ``srcdob tune``) every row of the
table over the row's own range, rebuilt from the file alone — the plant family, uncertainty and
implementation included. Exit code 1 when a design is unstable at a sampled J_L (by
eigenvalues); a range that the conservative LMI cannot cover is reported plainly, with what is
proven, and is not a failure.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from srcdob.commands import add_config, study_from_args
from srcdob.errors import CheckFailed, InputError
from srcdob.io import check_output_folder, staged_output
from srcdob.params import Study

if TYPE_CHECKING:
    from srcdob.optimise.tables import GainTable
    from srcdob.params import Loop

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    parser.add_argument(
        "--gains",
        metavar="FILE",
        default=None,
        help="gains.json of `srcdob tune` (default: the paper's SRC+SRCDOB)",
    )
    parser.add_argument(
        "--loop",
        choices=("digital", "continuous", "both"),
        default="both",
        help="which loop to certify (default: both)",
    )
    parser.add_argument(
        "--fast",
        action="store_true",
        help="prove stability without refining the certified decay rate",
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="also write certificates.json and certificates.md into DIR",
    )


def _table(path: str) -> GainTable:
    from srcdob.io import GAINS_FILE_LIMIT, read_text_file
    from srcdob.optimise.tables import from_json

    text = read_text_file(path, "--gains", GAINS_FILE_LIMIT, "gains file")
    try:
        return from_json(text)
    except RecursionError:
        raise InputError(
            "--gains", path, "not a gains.json of srcdob tune (nested too deeply)"
        ) from None
    except (ValueError, KeyError, TypeError) as err:
        raise InputError("--gains", path, f"not a gains.json of srcdob tune ({err})") from None


def _check_agrees(args: argparse.Namespace, study: Study, tuned_for: Study) -> None:
    """A ``--config`` given beside ``--gains`` must describe the study the table was tuned for."""
    if args.config is None:
        return
    for name in ("plant", "uncertainty", "implementation"):
        if getattr(tuned_for, name) != getattr(study, name):
            raise InputError(
                "--gains", args.gains, f"was tuned for another {name} than --config {args.config}"
            )


def run(args: argparse.Namespace) -> int:
    from srcdob.pipeline import (
        CERTIFIED_LOOPS,
        certify_design,
        certify_table,
        check_table,
        study_of_table,
    )
    from srcdob.reports.outputs import certificates_text, write_certificates

    study = study_from_args(args)
    loops: tuple[Loop, ...] = CERTIFIED_LOOPS if args.loop == "both" else (args.loop,)
    if args.out is not None:  # refused before the work, not after it
        check_output_folder(args.out)
    if args.gains is None:
        certificates = certify_design(study, loops=loops, fast=args.fast)
    else:
        table = _table(args.gains)
        name = f"{study.name} (from {Path(args.gains).name})"
        _check_agrees(args, study, study_of_table(table, name))
        problems = check_table(table)
        if problems:  # certify what the file holds, or nothing
            raise CheckFailed(
                f"{args.gains} does not hold together ({len(problems)} findings): "
                + "; ".join(problems)
            )
        certificates = certify_table(table, loops=loops, fast=args.fast, name=name)
    print(certificates_text(certificates))
    if args.out is not None:
        with staged_output(args.out) as stage:
            write_certificates(stage, certificates)
        print(f"wrote certificates.json, certificates.md to {args.out}", file=sys.stderr)
    return 1 if certificates.unstable else 0
