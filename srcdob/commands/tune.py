"""``srcdob tune``: robust ω_C, ω_Q over the J_L range, a schedule over J_L bins, gain tables."""

from __future__ import annotations

import argparse
import sys

from srcdob.commands import add_config, add_out, config_from_args
from srcdob.io import check_output_folder, staged_output

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from srcdob.optimise.config import TUNABLE_CONTROLLERS

    add_config(parser)
    add_out(parser)
    parser.add_argument(
        "--controller",
        choices=TUNABLE_CONTROLLERS,
        default=None,
        help="controller to tune (default: [tuning].controller, src+srcdob)",
    )
    parser.add_argument(
        "--no-schedule", action="store_true", help="only the robust design for the whole range"
    )
    from srcdob.commands.robots import add_workers

    add_workers(parser)


def run(args: argparse.Namespace) -> int:
    from srcdob.params import Study
    from srcdob.pipeline import tune_study, tuning_spec
    from srcdob.reports.outputs import tuning_text, write_tuning

    study = config_from_args(args)
    if not isinstance(study, Study):  # a robot file: each joint into DIR/<joint>/
        from srcdob.commands.robots import tune_robot

        return tune_robot(args, study)
    from srcdob.commands.robots import workers_of

    workers_of(args, None)  # --workers is for robot files
    spec = tuning_spec(study, args.controller)
    check_output_folder(args.out)  # refused before the work, not after it
    tuning = tune_study(study, spec, schedule=not args.no_schedule)
    with staged_output(args.out) as stage:
        written = write_tuning(stage, tuning)
    print(tuning_text(tuning))
    print(f"wrote {args.out}/{', '.join(written)}", file=sys.stderr)
    return 0
