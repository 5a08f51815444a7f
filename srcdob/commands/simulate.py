"""``srcdob simulate``: disturbance steps and tracking of the paper's controllers (Figs. 11–14)."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

from srcdob.commands import (
    add_config,
    add_controller_arguments,
    add_formats_argument,
    add_out,
    controllers_from_args,
    formats_from_args,
    study_from_args,
    true_JL_factor_from_args,
)
from srcdob.errors import InputError
from srcdob.io import check_output_folder, staged_output
from srcdob.params import Implementation, Study, plant_for
from srcdob.simulate import SCENARIO_NAMES, Scenario

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    add_out(parser)
    parser.add_argument(
        "--scenario",
        choices=[*SCENARIO_NAMES, "all"],
        default="all",
        help="which built-in scenario to run (default: all)",
    )
    parser.add_argument(
        "--trajectory",
        metavar="CSV",
        default=None,
        help="tracking reference from a CSV file with columns t [s] and theta_L_ref [rad], "
        "sampled at the controller's sample time (replaces the built-in knee cycle)",
    )
    add_controller_arguments(parser)
    parser.add_argument(
        "--torque-limit",
        type=float,
        default=None,
        metavar="N_M",
        help="motor torque saturation in N·m (default: none)",
    )
    parser.add_argument(
        "--motor-encoder-counts",
        type=int,
        default=None,
        metavar="COUNTS",
        help="motor encoder counts per revolution (default: ideal)",
    )
    parser.add_argument(
        "--load-encoder-counts",
        type=int,
        default=None,
        metavar="COUNTS",
        help="load encoder counts per revolution (default: ideal)",
    )
    parser.add_argument(
        "--with-continuous",
        action="store_true",
        help="also run the ideal continuous-time loops (dashed lines)",
    )
    add_formats_argument(parser)


def _implementation(args: argparse.Namespace, study: Study) -> Implementation:
    overrides = {
        "torque_limit": ("--torque-limit", args.torque_limit),
        "motor_encoder_counts": ("--motor-encoder-counts", args.motor_encoder_counts),
        "load_encoder_counts": ("--load-encoder-counts", args.load_encoder_counts),
    }
    impl = study.implementation
    for key, (flag, value) in overrides.items():
        if value is None:
            continue
        try:
            impl = replace(impl, **{key: value})
        except InputError as err:
            raise InputError(flag, value, err.problem) from None
    return impl


def _scenarios(args: argparse.Namespace, impl: Implementation) -> list[Scenario]:
    from srcdob.simulate import builtin_scenario, trajectory_scenario
    from srcdob.trajectory import load_trajectory_csv

    names = list(SCENARIO_NAMES) if args.scenario == "all" else [args.scenario]
    if args.trajectory is not None and "tracking" not in names:
        raise InputError("--trajectory", args.trajectory, "only the tracking scenario uses it")
    scenarios = []
    for name in names:
        if name == "tracking" and args.trajectory is not None:
            trajectory = load_trajectory_csv(
                args.trajectory, impl.sample_time, field="--trajectory"
            )
            try:
                scenarios.append(trajectory_scenario(trajectory))
            except InputError as err:
                raise InputError(
                    "--trajectory", args.trajectory, f"{err.value}: {err.problem}"
                ) from None
        else:
            try:
                scenarios.append(builtin_scenario(name, impl.sample_time))
            except InputError as err:  # too many samples at the study's sampling
                raise InputError(f"implementation.{err.field}", err.value, err.problem) from None
    return scenarios


def run(args: argparse.Namespace) -> int:
    from srcdob.pipeline import simulate_study, true_plant_rule
    from srcdob.reports.outputs import simulation_text, write_simulation

    study = study_from_args(args)
    impl = _implementation(args, study)
    ctrls, notes = controllers_from_args(args, study)
    factor = true_JL_factor_from_args(args)
    plant_for(study, "--true-JL-factor", factor, J_L=true_plant_rule(study, factor)[0])
    scenarios = _scenarios(args, impl)
    formats = formats_from_args(args)
    check_output_folder(args.out)  # refused before the work, not after it
    simulation = simulate_study(
        study,
        ctrls,
        scenarios=scenarios,
        true_JL_factor=factor,
        implementation=impl,
        with_continuous=args.with_continuous,
        on_warning=lambda note: print(f"warning: {note}", file=sys.stderr),
        notes=notes,
    )
    with staged_output(args.out) as stage:
        write_simulation(stage, simulation, formats)
    print(simulation_text(simulation))
    if simulation.unstable:  # the files record the divergence; the exit code says it
        names = ", ".join(simulation.unstable)
        print(
            f"srcdob simulate: unstable on the true plant: {names} (the responses diverge)",
            file=sys.stderr,
        )
        return 1
    return 0
