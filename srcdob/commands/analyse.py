"""``srcdob analyse``: Bode plots (Figs. 4, 8, 9, 10), compliances, margins, plant summary."""

from __future__ import annotations

import argparse
import sys

from srcdob.commands import (
    add_config,
    add_controller_arguments,
    add_formats_argument,
    add_out,
    any_controller_flag,
    controllers_from_args,
    formats_from_args,
    study_from_args,
    true_JL_factor_from_args,
)
from srcdob.io import check_output_folder, staged_output
from srcdob.params import plant_for
from srcdob.validate import integer

__all__ = ["MAX_SWEEP_POINTS", "add_arguments", "run"]

# the J_L samples of the margins-against-J_L sweep: about 10 ms each on the knee
MAX_SWEEP_POINTS = 1001


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    add_out(parser)
    add_controller_arguments(parser)
    add_formats_argument(parser)
    parser.add_argument(
        "--sweep-points",
        type=int,
        default=13,
        metavar="N",
        help=f"J_L samples of the margins-against-J_L sweep, 2 to {MAX_SWEEP_POINTS} (default: 13)",
    )


def run(args: argparse.Namespace) -> int:
    from srcdob.pipeline import analyse_study, true_plant_rule
    from srcdob.reports.outputs import analysis_text, unstable_analysis_text, write_analysis

    study = study_from_args(args)
    ctrls, notes = controllers_from_args(args, study)
    factor = true_JL_factor_from_args(args)
    plant_for(study, "--true-JL-factor", factor, J_L=true_plant_rule(study, factor)[0])
    formats = formats_from_args(args)
    integer(
        "--sweep-points", args.sweep_points, minimum=2, maximum=MAX_SWEEP_POINTS,
        reason=f"must be an integer from 2 to {MAX_SWEEP_POINTS}",
    )  # fmt: skip
    check_output_folder(args.out)  # refused before the work, not after it
    analysis = analyse_study(
        study,
        ctrls,
        true_JL_factor=factor,
        sweep_points=args.sweep_points,
        notes=notes,
        label="given" if any_controller_flag(args) else "paper",
    )
    with staged_output(args.out) as stage:
        write_analysis(stage, analysis, formats)
    print(analysis_text(analysis))
    if analysis.unstable:  # the files show it; the exit code says it
        print(f"srcdob analyse: {unstable_analysis_text(analysis)}", file=sys.stderr)
        return 1
    return 0
