"""Sub-commands of the ``srcdob`` CLI, one module each (``add_arguments`` and ``run``).

A command parses its arguments, calls the library (a stage of :mod:`srcdob.pipeline`, the
fit of :mod:`srcdob.optimise.fit`, the synthetic data of :mod:`srcdob.identify`, a robot's
joints through :mod:`srcdob.commands.robots`), hands the results to the writers of
:mod:`srcdob.reports` and shows progress (:mod:`srcdob.commands.progress`). A command module
never imports another command module; what several share lives in this module (options) and in
:mod:`.stages`, :mod:`.reporting`, :mod:`.robots` and :mod:`.progress`.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from srcdob.paper import paper_setting
from srcdob.params import Study, load_study
from srcdob.validate import positive

if TYPE_CHECKING:
    from srcdob.controllers import Controller
    from srcdob.robot import Robot

__all__ = [
    "add_config",
    "add_controller_arguments",
    "add_formats_argument",
    "add_out",
    "any_controller_flag",
    "config_from_args",
    "controllers_from_args",
    "formats_from_args",
    "print_warnings",
    "study_from_args",
    "true_JL_factor_from_args",
]


def add_config(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config",
        metavar="FILE",
        default=None,
        help="TOML study file, or robot file with [[joint]] entries (see the README, Robot "
        "studies; default: the built-in knee study of Table I)",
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
    study = load_study(args.config, field="--config")
    print_warnings(study)
    return study


def config_from_args(args: argparse.Namespace) -> Study | Robot:
    """The study or the robot (a file with ``[[joint]]``) that ``--config`` names; a study's
    warnings printed on stderr (a robot's are printed per joint when it runs)."""
    from srcdob.robot import load_config

    config = load_config(args.config, field="--config")
    if isinstance(config, Study):
        print_warnings(config)
    return config


# (flag, controller, parameter, the paper's setting): the controllers that analyse and simulate
# compare, the paper's values by default
_SRC, _PID = paper_setting("src+srcdob"), paper_setting("pid+dob")
_CONTROLLER_FLAGS = (
    ("--omega-C", "src+srcdob", "omega_C", _SRC.omega_C),
    ("--omega-Q", "src+srcdob", "omega_Q", _SRC.omega_Q),
    ("--pid-omega-C", "pid+dob", "omega_C", _PID.omega_C),
    ("--pid-omega-Q", "pid+dob", "omega_Q", _PID.omega_Q),
)


def add_controller_arguments(parser: argparse.ArgumentParser) -> None:
    """The compared controllers' ω_C, ω_Q, the B_Mn = 0 design and the true plant."""
    for flag, ctrl, param, default in _CONTROLLER_FLAGS:
        parser.add_argument(
            flag,
            type=float,
            default=None,
            metavar="RAD_S",
            help=f"{param} of {ctrl} in rad/s (default: the paper's {default:.6g}, capped at "
            "the study's sampling limit)",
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
        default=None,
        metavar="X",
        help="the true plant has J_L = X·J_Ln (default: 2, as in the paper, when the study's "
        "J_L range contains 2·J_Ln; else the end of the range farthest from J_Ln)",
    )


def _positive_flag(flag: str, value: float, unit: str = "") -> float:
    return positive(flag, value, reason="must be a finite number > 0" + unit)


def controllers_from_args(
    args: argparse.Namespace, study: Study
) -> tuple[dict[str, Controller], tuple[str, ...]]:
    """The two controllers compared in the paper, keyed by name, from the command line: a flag
    not given is the paper's value as :func:`srcdob.pipeline.study_controllers` fits it to the
    study's sampling; with the notes of what it changed."""
    from srcdob.pipeline import study_controllers

    values = {
        flag: None
        if getattr(args, _dest(flag)) is None
        else _positive_flag(flag, getattr(args, _dest(flag)), " (rad/s)")
        for flag, *_ in _CONTROLLER_FLAGS
    }
    return study_controllers(
        study,
        (values["--omega-C"], values["--omega-Q"]),
        (values["--pid-omega-C"], values["--pid-omega-Q"]),
        b_mn_zero=bool(args.b_mn_zero),
    )


def any_controller_flag(args: argparse.Namespace) -> bool:
    """Whether the command line gives any of the compared controllers' ω_C, ω_Q."""
    return any(getattr(args, _dest(flag)) is not None for flag, *_ in _CONTROLLER_FLAGS)


def _dest(flag: str) -> str:
    return flag.lstrip("-").replace("-", "_")


def true_JL_factor_from_args(args: argparse.Namespace) -> float | None:
    if args.true_JL_factor is None:
        return None
    return _positive_flag("--true-JL-factor", args.true_JL_factor)


def add_formats_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--formats",
        default="png,svg,pdf",
        metavar="LIST",
        help="figure formats, comma-separated from png, svg, pdf (default: all three)",
    )


def formats_from_args(args: argparse.Namespace) -> tuple[str, ...]:
    from srcdob.reports.outputs import parse_formats

    return parse_formats(args.formats)
