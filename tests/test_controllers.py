"""Tests of srcdob.controllers: SRC parameters (eq. (11)), pole placement, validation."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from srcdob.controllers import (
    PID,
    PIDDOB,
    SRC,
    SRCDOB,
    Controller,
    controller_gains,
    make_controller,
    paper_controllers,
)
from srcdob.errors import InputError
from srcdob.params import knee_params

KNEE = knee_params()
SRC_BMN = SRC(KNEE, 50 * math.pi, b_mn_zero=False)
CONTROLLERS: dict[str, Controller] = {
    "src": SRC(KNEE, 50 * math.pi),
    "src-bmn": SRC_BMN,
    "src+srcdob": SRCDOB(KNEE, 100 * math.pi, 1200 * math.pi),
    "pid+dob": PIDDOB(KNEE, 60 * math.pi, 50 * math.pi),
    "pid": PID(KNEE, 60 * math.pi),
}


@pytest.mark.parametrize("ctrl", CONTROLLERS.values(), ids=CONTROLLERS.keys())
def test_pid_places_a_triple_root_at_minus_omega_c(ctrl: Controller) -> None:
    J = 1.0 if ctrl.alpha is not None else KNEE.J_M + KNEE.J_L / KNEE.n**2
    # closed loop of C_FB around 1/(J s²): J s³ + kd s² + kp s + ki = J (s + ω_C)³
    assert_allclose(
        [ctrl.kd, ctrl.kp, ctrl.ki],
        [3 * J * ctrl.omega_C, 3 * J * ctrl.omega_C**2, J * ctrl.omega_C**3],
        rtol=1e-12,
    )
    roots = np.roots([J, ctrl.kd, ctrl.kp, ctrl.ki])
    assert_allclose(roots, -ctrl.omega_C, rtol=1e-4)  # a triple root is ill-conditioned


def test_src_parameters_follow_eq_11() -> None:
    ctrl = SRC_BMN
    assert_allclose(
        [ctrl.alpha, ctrl.beta, ctrl.gamma, ctrl.delta],
        [KNEE.J_M, KNEE.B_M, KNEE.J_L / KNEE.n, KNEE.B_L / KNEE.n],
        rtol=1e-15,
    )
    assert CONTROLLERS["src"].beta == 0.0  # the B_Mn = 0 design of section III-C
    assert CONTROLLERS["src+srcdob"].beta == 0.0


@pytest.mark.parametrize(
    ("name", "has_q"),
    [("src", False), ("src+srcdob", True), ("pid+dob", True), ("pid", False)],
    ids=["src", "src+srcdob", "pid+dob", "pid"],
)
def test_make_controller_by_name(name: str, has_q: bool) -> None:
    ctrl = make_controller(name, KNEE, 100.0, 1000.0 if has_q else None)
    assert ctrl.name == name
    assert (ctrl.omega_Q is not None) == has_q
    assert (ctrl.alpha is None) == name.startswith("pid")
    json.dumps(controller_gains(ctrl))  # a gain-table row must serialise


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (("src", 0.0, None), "omega_C"),
        (("src", -1.0, None), "omega_C"),
        (("src", math.nan, None), "omega_C"),
        (("pid", math.inf, None), "omega_C"),
        (("src", True, None), "omega_C"),
        (("src+srcdob", 100.0, 0.0), "omega_Q"),
        (("pid+dob", 100.0, -5.0), "omega_Q"),
        (("pid+dob", 100.0, None), "omega_Q"),
        (("pid", 100.0, 10.0), "omega_Q"),
        (("lqr", 100.0, None), "controller"),
    ],
    ids=[
        "wc-zero",
        "wc-negative",
        "wc-nan",
        "wc-inf",
        "wc-bool",
        "wq-zero",
        "wq-negative",
        "wq-missing",
        "wq-extra",
        "unknown-name",
    ],
)
def test_bad_tunables_name_the_field(args: tuple[str, float, float | None], field: str) -> None:
    with pytest.raises(InputError) as err:
        make_controller(args[0], KNEE, args[1], args[2])
    assert err.value.field == field


def test_direct_construction_validates() -> None:
    with pytest.raises(InputError, match="omega_Q"):
        SRCDOB(KNEE, 10.0, -1.0)
    with pytest.raises(InputError, match="nominal"):
        PID("knee", 10.0)  # type: ignore[arg-type]
    with pytest.raises(InputError, match="b_mn_zero"):
        SRC(KNEE, 10.0, b_mn_zero="yes")  # type: ignore[arg-type]


def test_paper_settings() -> None:
    ctrls = paper_controllers(KNEE)
    src_dob, pid_dob = ctrls["src+srcdob"], ctrls["pid+dob"]
    assert isinstance(src_dob, SRCDOB)
    assert isinstance(ctrls["src+srcdob (conclusion)"], SRCDOB)
    assert isinstance(pid_dob, PIDDOB)
    assert_allclose(src_dob.omega_C, 50 * math.pi)
    assert_allclose(ctrls["src+srcdob (conclusion)"].omega_C, 50 * 2 * math.pi)
    assert_allclose(src_dob.omega_Q, 600 * 2 * math.pi)
    assert_allclose(pid_dob.omega_C, 30 * 2 * math.pi)
    assert_allclose(pid_dob.omega_Q, 25 * 2 * math.pi)
    assert ctrls["pid+dob"].name == "pid+dob"
