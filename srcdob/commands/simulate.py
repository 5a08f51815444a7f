"""``srcdob simulate``: disturbance steps and tracking of the paper's controllers (Figs. 11–14).

Also holds the controller and true-plant options shared with ``srcdob analyse``.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from dataclasses import replace
from typing import Any

import numpy as np

from srcdob.commands import add_config, add_out, study_from_args
from srcdob.controllers import Controller, controller_gains, make_controller
from srcdob.errors import InputError
from srcdob.io import StagedOutput, staged_output
from srcdob.loops import closed_loop
from srcdob.params import Implementation, Study, TwoInertiaParams
from srcdob.reports.figures import (
    figure_bytes,
    time_response_figure,
    tracking_error_figure,
    tracking_figure,
)
from srcdob.simulate import (
    SCENARIO_NAMES,
    Scenario,
    SimulationResult,
    builtin_scenario,
    simulate,
    simulate_continuous,
    trajectory_scenario,
)
from srcdob.trajectory import load_trajectory_csv

__all__ = [
    "add_arguments",
    "add_controller_arguments",
    "add_formats_argument",
    "controllers_from_args",
    "csv_text",
    "figure_files",
    "formats_from_args",
    "run",
    "slug",
    "true_plant_from_args",
]

# (flag, controller, parameter, default): the paper's settings (sections IV, VI)
_CONTROLLER_FLAGS = (
    ("--omega-C", "src+srcdob", "omega_C", 50 * math.pi),
    ("--omega-Q", "src+srcdob", "omega_Q", 1200 * math.pi),
    ("--pid-omega-C", "pid+dob", "omega_C", 60 * math.pi),
    ("--pid-omega-Q", "pid+dob", "omega_Q", 50 * math.pi),
)

_FIGURES = {
    "motor-step": ("fig11_motor_step", "Motor-side step disturbance d_M = 1 N·m (Fig. 11)"),
    "load-step": ("fig12_load_step", "Load-side step disturbance d_L = 120 N·m (Fig. 12)"),
    "tracking": ("fig13_tracking", "Reference tracking (Fig. 13)"),
}


def slug(name: str) -> str:
    """A file-name-safe form of a controller label (``src+srcdob`` -> ``src-srcdob``)."""
    return re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-")


def add_controller_arguments(parser: argparse.ArgumentParser) -> None:
    for flag, ctrl, param, default in _CONTROLLER_FLAGS:
        parser.add_argument(
            flag,
            type=float,
            default=default,
            metavar="RAD_S",
            help=f"{param} of {ctrl} in rad/s (default {default:.6g})",
        )
    parser.add_argument(
        "--b-mn-zero",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="design SRC and SRCDOB with B_Mn = 0 (section III-C; default on)",
    )
    parser.add_argument(
        "--true-JL-factor",
        dest="true_JL_factor",
        type=float,
        default=2.0,
        metavar="X",
        help="the true plant has J_L = X·J_Ln (default 2, as in the paper)",
    )


def controllers_from_args(
    args: argparse.Namespace, nominal: TwoInertiaParams
) -> dict[str, Controller]:
    """The two controllers compared in the paper, keyed by name, from the command line."""
    values: dict[str, dict[str, float]] = {"src+srcdob": {}, "pid+dob": {}}
    for flag, ctrl, param, _ in _CONTROLLER_FLAGS:
        value = getattr(args, flag.lstrip("-").replace("-", "_"))
        if not (math.isfinite(value) and value > 0):
            raise InputError(flag, value, "must be a finite number > 0 (rad/s)")
        values[ctrl][param] = value
    return {
        name: make_controller(
            name,
            nominal,
            v["omega_C"],
            v["omega_Q"],
            b_mn_zero=bool(args.b_mn_zero) if name == "src+srcdob" else True,
        )
        for name, v in values.items()
    }


def true_plant_from_args(args: argparse.Namespace, nominal: TwoInertiaParams) -> TwoInertiaParams:
    factor = args.true_JL_factor
    if not (math.isfinite(factor) and factor > 0):
        raise InputError("--true-JL-factor", factor, "must be a finite number > 0")
    return nominal.with_values(J_L=factor * nominal.J_L)


def csv_text(columns: dict[str, Any]) -> str:
    """Columns of equal length as CSV text with a header (``%.12g``, deterministic)."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[name], dtype=float) for name in names])
    lines = [",".join(names)]
    lines += [",".join(f"{x:.12g}" for x in row) for row in data.tolist()]
    return "\n".join(lines) + "\n"


def add_formats_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--formats",
        default="png,svg,pdf",
        metavar="LIST",
        help="figure formats, comma-separated from png, svg, pdf (default: all three)",
    )


def formats_from_args(args: argparse.Namespace) -> tuple[str, ...]:
    allowed = ("png", "svg", "pdf")
    chosen = tuple(dict.fromkeys(f.strip().lower() for f in args.formats.split(",") if f.strip()))
    bad = [f for f in chosen if f not in allowed]
    if bad or not chosen:
        raise InputError("--formats", args.formats, f"choose from {', '.join(allowed)}")
    return chosen


def figure_files(stage: StagedOutput, stem: str, fig: Any, formats: tuple[str, ...]) -> None:
    """Stage a figure in each of ``formats``."""
    for fmt in formats:
        stage.write_bytes(f"{stem}.{fmt}", figure_bytes(fig, fmt))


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
    names = list(SCENARIO_NAMES) if args.scenario == "all" else [args.scenario]
    if args.trajectory is not None and "tracking" not in names:
        raise InputError("--trajectory", args.trajectory, "only the tracking scenario uses it")
    scenarios = []
    for name in names:
        if name == "tracking" and args.trajectory is not None:
            trajectory = load_trajectory_csv(args.trajectory, impl.sample_time)
            scenarios.append(trajectory_scenario(trajectory))
        else:
            scenarios.append(builtin_scenario(name, impl.sample_time))
    return scenarios


def _figures(
    stage: StagedOutput,
    scenario: Scenario,
    results: list[SimulationResult],
    formats: tuple[str, ...],
) -> None:
    stem, title = _FIGURES[scenario.name]
    if scenario.name == "tracking":
        figure_files(stage, stem, tracking_figure(results, title), formats)
        figure_files(
            stage,
            "fig14_tracking_error",
            tracking_error_figure(results, "Tracking error (Fig. 14)"),
            formats,
        )
    else:
        figure_files(stage, stem, time_response_figure(results, title), formats)


def run(args: argparse.Namespace) -> int:
    study = study_from_args(args)
    impl = _implementation(args, study)
    ctrls = controllers_from_args(args, study.plant)
    true = true_plant_from_args(args, study.plant)
    scenarios = _scenarios(args, impl)
    formats = formats_from_args(args)
    summary: dict[str, Any] = {
        "study": study.name,
        "true_plant": true.as_dict(),
        "implementation": impl.as_dict(),
        "controllers": {name: controller_gains(c) for name, c in ctrls.items()},
        "runs": [],
    }
    for name, ctrl in ctrls.items():
        if not closed_loop(ctrl, true, impl).is_stable:
            print(
                f"warning: {name} is unstable on the true plant (closed-loop eigenvalues)",
                file=sys.stderr,
            )
    with staged_output(args.out) as stage:
        print(f"{'scenario':12}{'controller':28}{'steady e_L':>14}{'RMS e_L':>12}{'peak e_L':>12}")
        for scenario in scenarios:
            results = []
            for name, ctrl in ctrls.items():
                results.append(simulate(ctrl, true, impl, scenario, label=name))
                if args.with_continuous:
                    results.append(simulate_continuous(ctrl, true, scenario))
            for res in results:
                stage.write_text(
                    f"sim_{scenario.name}_{slug(res.controller)}.csv", csv_text(res.columns())
                )
                summary["runs"].append({**res.summary(), "description": scenario.description})
                print(
                    f"{scenario.name:12}{res.controller:28}{res.steady_state_error:14.4e}"
                    f"{res.rms_error:12.4e}{res.peak_error:12.4e}"
                )
            _figures(stage, scenario, results, formats)
        stage.write_json("simulation.json", summary)
    return 0
