"""Tests of srcdob.runtime: the controller stepped as the drive runs it, and simulate's options."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from srcdob.controllers import PID, PIDDOB, SRC, SRCDOB, Controller, make_controller
from srcdob.digital import ControllerParameters, controller_ss
from srcdob.errors import InputError
from srcdob.params import Implementation, knee_params
from srcdob.runtime import DriveController, select_row
from srcdob.simulate import builtin_scenario, simulate

KNEE = knee_params()
IMPL = Implementation()
CONTROLLERS: dict[str, Controller] = {
    "src+srcdob": SRCDOB(KNEE, 50 * math.pi, 1200 * math.pi),
    "src+srcdob-bmn": SRCDOB(KNEE, 50 * math.pi, 1200 * math.pi, b_mn_zero=False),
    "src": SRC(KNEE, 50 * math.pi),
    "pid+dob": PIDDOB(KNEE, 60 * math.pi, 50 * math.pi),
    "pid": PID(KNEE, 60 * math.pi),
}
IMPLS = {
    "velocity": IMPL,
    "matched": Implementation(sample_time=5e-4, delay_samples=2, observer="matched"),
}


def _inputs(steps: int, seed: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(steps) * 1e-4
    rng = np.random.default_rng(seed)
    r = 0.2 * np.sin(2 * math.pi * 2 * t)
    th_L = r + 1e-4 * np.sin(2 * math.pi * 40 * t) + 1e-6 * rng.standard_normal(steps)
    th_M = KNEE.n * th_L + 1e-3 * np.cos(2 * math.pi * 67 * t)
    return r, th_M, th_L


def _state_space_run(
    ctrl: Controller, impl: Implementation, u: tuple[np.ndarray, ...]
) -> np.ndarray:
    ss = controller_ss(ctrl, impl)
    x = np.zeros(ss.A.shape[0])
    out = []
    for k in range(u[0].size):
        v = np.array([u[0][k], u[1][k], u[2][k]])
        out.append(float((ss.C @ x + ss.D @ v)[0]))
        x = ss.A @ x + ss.B @ v
    return np.array(out)


@pytest.mark.parametrize("impl", IMPLS.values(), ids=IMPLS.keys())
@pytest.mark.parametrize("ctrl", CONTROLLERS.values(), ids=CONTROLLERS.keys())
def test_the_drive_controller_is_the_state_space(ctrl: Controller, impl: Implementation) -> None:
    u = _inputs(3000)
    got = np.array(DriveController(ctrl, impl).run(*u))
    want = _state_space_run(ctrl, impl, u)
    assert np.max(np.abs(got - want)) <= 1e-11 * np.max(np.abs(want))


def test_a_limit_and_anti_windup_change_nothing_while_the_limit_is_not_reached() -> None:
    ctrl = CONTROLLERS["src+srcdob"]
    u = _inputs(2000)
    free = DriveController(ctrl, IMPL).run(*u)
    peak = max(abs(x) for x in free)
    limited = DriveController(ctrl, IMPL, torque_limit=2 * peak).run(*u)
    assert limited == free


def test_the_limit_holds_the_integrators_and_feeds_the_observer() -> None:
    ctrl = CONTROLLERS["src+srcdob"]
    drive = DriveController(ctrl, IMPL, torque_limit=0.1)
    loose = DriveController(ctrl, IMPL, torque_limit=0.1, anti_windup=False)
    for d in (drive, loose):
        d.step(0.01, 0.0, 0.0)  # a large positive error: the command is far beyond +0.1
    before = dict(drive.state)
    assert drive.step(0.01, 0.0, 0.0) == 0.1
    assert drive.signals["T_M"] > 0.1
    assert drive.state["I_e"] == before["I_e"]  # held: e_SRC > 0 pushes further
    assert drive.state["I_SRC"] == before["I_SRC"]
    w, p = drive.parameters.w, drive.signals["p"]
    assert drive.signals["v"] == 0.1 + w * p  # the observer is told the applied torque
    assert loose.step(0.01, 0.0, 0.0) == 0.1
    assert loose.state["I_e"] != before["I_e"]  # without anti-windup it integrates
    assert loose.signals["v"] == loose.signals["T_M"] + w * loose.signals["p"]
    # an error of the other sign is integrated even while the limit acts
    drive.step(-0.001, 0.0, 0.0)
    held = dict(drive.state)
    drive.step(-0.001, 0.0, 0.0)
    if drive.signals["T_M"] > 0.1 and drive.signals["e_SRC"] < 0:
        assert drive.state["I_e"] != held["I_e"]


@pytest.mark.parametrize("name", ["src+srcdob", "pid+dob", "src"])
def test_switch_is_bumpless(name: str) -> None:
    ctrl = CONTROLLERS[name]
    omega_Q = None if ctrl.omega_Q is None else 0.3 * ctrl.omega_Q
    other = make_controller(name, KNEE.with_values(J_L=0.25), 4 * ctrl.omega_C, omega_Q)
    u = _inputs(1200)
    k = 800
    drive, old = DriveController(ctrl, IMPL), DriveController(ctrl, IMPL)
    torques = drive.run(u[0][:k], u[1][:k], u[2][:k])
    old.run(u[0][:k], u[1][:k], u[2][:k])
    drive.switch(other)
    at_switch = drive.step(u[0][k], u[1][k], u[2][k])
    assert at_switch == pytest.approx(old.step(u[0][k], u[1][k], u[2][k]), abs=1e-12 * max(
        abs(x) for x in torques))  # fmt: skip
    if "d_hat" in old.signals:
        assert drive.signals["d_hat"] == pytest.approx(old.signals["d_hat"], abs=1e-12)
    # the derivative at the switch is the new weights' difference of consecutive samples
    new = DriveController(other, IMPL)
    new.run(u[0][: k + 1], u[1][: k + 1], u[2][: k + 1])
    rate = "de_SRC" if "de_SRC" in new.signals else "de_M"
    assert drive.signals[rate] == pytest.approx(new.signals[rate], rel=1e-9, abs=1e-15)
    assert drive.parameters.omega_C == other.omega_C


def test_switch_to_another_type_or_timing_is_refused() -> None:
    drive = DriveController(CONTROLLERS["src+srcdob"], IMPL)
    with pytest.raises(InputError, match="same type"):
        drive.switch(CONTROLLERS["pid+dob"])
    drive.switch(CONTROLLERS["src+srcdob-bmn"])  # β ≠ 0: the same blocks, other numbers
    with pytest.raises(InputError, match="sample_time"):
        drive.switch(ControllerParameters.of(CONTROLLERS["src+srcdob"], IMPLS["matched"]))
    with pytest.raises(InputError, match="impl"):
        DriveController(CONTROLLERS["src"], None)  # type: ignore[arg-type]


def test_reset_starts_at_the_samples() -> None:
    ctrl = CONTROLLERS["src+srcdob"]
    drive = DriveController(ctrl, IMPL)
    drive.reset(0.5, 0.5 * KNEE.n - 0.002, 0.5, torque=0.25)
    first = drive.step(0.5, 0.5 * KNEE.n - 0.002, 0.5)
    assert first == pytest.approx(0.25, rel=1e-12)
    assert drive.signals["omega_M_hat"] == drive.signals["omega_L_hat"] == 0.0
    assert drive.signals["d_hat"] == pytest.approx(0.25, rel=1e-12)
    assert drive.signals["de_SRC"] == 0.0


def test_select_row() -> None:
    ranges = [(0.05, 0.1), (0.1, 0.2), (0.2, 0.3)]
    assert [select_row(ranges, J) for J in (0.01, 0.05, 0.1, 0.15, 0.2, 0.3, 1.0)] == [
        0, 0, 0, 1, 1, 2, 2,
    ]  # fmt: skip
    assert select_row(ranges, 0.203, current=1, hysteresis=0.02) == 1
    assert select_row(ranges, 0.21, current=1, hysteresis=0.02) == 2
    assert select_row(ranges, 0.099, current=1, hysteresis=0.02) == 1
    with pytest.raises(InputError, match="hysteresis"):
        select_row(ranges, 0.1, hysteresis=-1.0)
    with pytest.raises(InputError, match="ranges"):
        select_row([], 0.1)


def test_single_precision_arithmetic() -> None:
    drive = DriveController(CONTROLLERS["pid+dob"], IMPL, real=np.float32)
    torque = drive.step(0.0, -1e-3, 0.0)
    assert isinstance(torque, np.float32)
    assert all(isinstance(v, np.float32) for v in drive.state.values())
    double = DriveController(CONTROLLERS["pid+dob"], IMPL).step(0.0, -1e-3, 0.0)
    assert float(torque) == pytest.approx(double, rel=1e-6)


# ---------------------------------------------------------------------------------------------
# simulate's options


@pytest.mark.parametrize("scenario", ["load-step", "tracking"])
def test_the_drive_path_of_simulate_is_the_linear_loop(scenario: str) -> None:
    ctrl = CONTROLLERS["src+srcdob"]
    sc = builtin_scenario(scenario, 1e-4, 1.0)
    a = simulate(ctrl, KNEE.with_values(J_L=0.2), IMPL, sc)
    b = simulate(ctrl, KNEE.with_values(J_L=0.2), IMPL, sc, anti_windup=True)
    assert np.max(np.abs(a.theta_L - b.theta_L)) < 1e-12
    assert np.max(np.abs(a.T_M - b.T_M)) < 1e-9 * np.max(np.abs(a.T_M))


def test_anti_windup_shortens_the_recovery_after_saturation() -> None:
    ctrl = CONTROLLERS["pid+dob"]
    impl = replace(IMPL, torque_limit=0.8)
    base = builtin_scenario("load-step", 1e-4, 2.0)
    d_L = np.where((base.t >= 0.2) & (base.t < 0.6), 120.0, 0.0)
    sc = replace(base, d_L=d_L)
    wound = simulate(ctrl, KNEE.with_values(J_L=0.2), impl, sc)
    held = simulate(ctrl, KNEE.with_values(J_L=0.2), impl, sc, anti_windup=True)
    after = base.t > 0.6
    assert np.max(np.abs(held.T_M)) <= 0.8
    assert np.max(np.abs(held.e_L[after])) < 0.25 * np.max(np.abs(wound.e_L[after]))
    assert abs(held.e_L[-1]) < 1e-3 < abs(wound.e_L[-1])


def test_switches_are_checked() -> None:
    ctrl = CONTROLLERS["src+srcdob"]
    sc = builtin_scenario("motor-step", 1e-4, 1.0)
    with pytest.raises(InputError, match="switches"):
        simulate(ctrl, KNEE, IMPL, sc, switches=[(0.1, CONTROLLERS["pid+dob"])])
    with pytest.raises(InputError, match="switches"):
        simulate(ctrl, KNEE, IMPL, sc, switches=[0.1])  # type: ignore[list-item]
    with pytest.raises(InputError, match="step_by_step"):
        simulate(ctrl, KNEE, IMPL, sc, step_by_step=False, anti_windup=True)
    same = simulate(ctrl, KNEE, IMPL, sc, switches=[(0.7, ctrl)])
    plain = simulate(ctrl, KNEE, IMPL, sc)
    assert np.max(np.abs(same.T_M - plain.T_M)) < 1e-9 * np.max(np.abs(plain.T_M))
