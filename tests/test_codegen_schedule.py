"""Tests of srcdob codegen: the C controller's bin switches, torque limit and anti-windup, reset,
interpolating schedule, design() and bin selection, against the Python controller."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from codegen_support import (
    CC,
    EDGE,
    IMPL,
    KNEE,
    SCHEDULED,
    Harness,
    _controllers,
    _gains,
    _harness,
    _python_gains,
    _scenario,
    hexes,
    knee_table,
    steps,
)

from srcdob.reports.codegen.designs import scheduled_design, study_of
from srcdob.runtime import DriveController, select_row
from srcdob.simulate import simulate

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine")


@pytest.fixture(scope="module")
def harness_double(tmp_path_factory: pytest.TempPathFactory) -> Harness:
    return _harness(tmp_path_factory.mktemp("double"))


@pytest.fixture(scope="module")
def harness_pid(tmp_path_factory: pytest.TempPathFactory) -> Harness:
    return _harness(tmp_path_factory.mktemp("pid"), tag="pid_dob")


# ---------------------------------------------------------------------------------------------
# switching, limits, start, schedules


def test_bin_switch_is_bumpless_and_the_python_switch(harness_double: Harness) -> None:
    """Bin 1 (ω_C = 713 rad/s) to bin 2 (ω_C = 57 rad/s) during the tracking cycle."""
    rows = [_controllers()[f"src_srcdob-{i}"][2] for i in range(3)]
    plant = KNEE.with_values(J_L=EDGE)
    sc = _scenario("tracking", 1.5)
    run = simulate(rows[1], plant, IMPL, sc, switches=[(1.0, rows[2])])
    k = int(np.searchsorted(sc.t, 1.0 - 0.5e-4))
    script = ["row 1", *steps(run.r[:k], run.theta_M[:k], run.theta_L[:k]), "switch-row 2"]
    script += steps(run.r[k:], run.theta_M[k:], run.theta_L[k:])
    got = harness_double.torques(script)
    assert np.array_equal(got[:-1], run.T_M[1:])  # the simulation's applied torque
    # continuity: at the switch the new gains give the old gains' torque
    old = harness_double.torques(["row 1", *steps(run.r[: k + 1], run.theta_M[: k + 1],
                                                  run.theta_L[: k + 1])])  # fmt: skip
    assert abs(got[k] - old[k]) <= 1e-12 * np.max(np.abs(got))
    assert abs(got[k] - got[k - 1]) < 3 * np.max(np.abs(np.diff(got[k - 50 : k])))


def test_switch_with_the_schedule_at_a_new_J_L(harness_double: Harness) -> None:
    design = scheduled_design({"scheduled": SCHEDULED}, "src+srcdob")
    assert design is not None
    study = study_of(knee_table())
    first, then = design.controller_at(study, 0.1), design.controller_at(study, 0.25)
    drive = DriveController(first, IMPL)
    sc = _scenario("tracking", 1.0)
    run = simulate(first, KNEE.with_values(J_L=0.25), IMPL, sc)
    k = 5000
    want = drive.run(run.r[:k], run.theta_M[:k], run.theta_L[:k])
    drive.switch(then)
    want += drive.run(run.r[k:], run.theta_M[k:], run.theta_L[k:])
    script = [f"sched {hexes(0.1)}", *steps(run.r[:k], run.theta_M[:k], run.theta_L[:k])]
    script += [f"switch-sched {hexes(0.25)}", *steps(run.r[k:], run.theta_M[k:], run.theta_L[k:])]
    assert np.array_equal(harness_double.torques(script), np.array(want))


@pytest.mark.parametrize("anti_windup", [True, False])
def test_saturating_run(anti_windup: bool, harness_double: Harness) -> None:
    """A load step needing 1.25 N·m against a 0.8 N·m limit for 0.3 s."""
    ctrl = _controllers()["src_srcdob-0"][2]
    limited = replace(IMPL, torque_limit=0.8)
    sc = _scenario("saturating", 1.5)
    run = simulate(ctrl, KNEE.with_values(J_L=0.2), limited, sc, anti_windup=anti_windup)
    script = ["row 0", f"limit {hexes(0.8)} {int(anti_windup)}"]
    got = harness_double.torques(script + steps(run.r, run.theta_M, run.theta_L))
    drive = DriveController(ctrl, limited, anti_windup=anti_windup)
    assert np.array_equal(got, np.array(drive.run(run.r, run.theta_M, run.theta_L)))
    assert np.max(np.abs(got)) == 0.8
    if not anti_windup:  # simulate's nonlinear path without the option: the state space
        assert np.max(np.abs(got[:-1] - run.T_M[1:])) < 1e-9
    else:  # the drive path of simulate, and the windup the option removes
        assert np.array_equal(got[:-1], run.T_M[1:])
        legacy = simulate(ctrl, KNEE.with_values(J_L=0.2), limited, sc)
        after = sc.t > 0.4
        assert np.max(np.abs(run.e_L[after])) < 0.2 * np.max(np.abs(legacy.e_L[after]))


def test_reset_starts_at_the_samples_without_a_kick(harness_double: Harness) -> None:
    ctrl = _controllers()["src_srcdob-0"][2]
    th_L, th_M, torque = 0.7, 0.7 * 120 + 0.01, 0.3
    script = ["row 0", f"reset {hexes(th_L, th_M, th_L, torque)}", *steps([th_L] * 5, [th_M] * 5,
                                                                         [th_L] * 5)]  # fmt: skip
    got = harness_double.torques(script)
    drive = DriveController(ctrl, IMPL)
    drive.reset(th_L, th_M, th_L, torque)
    want = drive.run([th_L] * 5, [th_M] * 5, [th_L] * 5)
    assert np.array_equal(got, np.array(want))
    assert got[0] == pytest.approx(torque, rel=1e-12)
    assert drive.signals["omega_M_hat"] == 0.0


@pytest.mark.parametrize("J_L", [0.01, 0.05, 0.0731, 0.1, 0.1225, 0.2, 0.3, 0.9])
def test_interpolating_schedule_in_c_is_the_python_schedule(
    J_L: float, harness_double: Harness
) -> None:
    design = scheduled_design({"scheduled": SCHEDULED}, "src+srcdob")
    assert design is not None
    ctrl = design.controller_at(study_of(knee_table()), J_L)
    assert _gains(harness_double, f"sched {hexes(J_L)}") == _python_gains(ctrl)


def test_design_reproduces_every_row(harness_double: Harness, harness_pid: Harness) -> None:
    for label, (tag, index, ctrl) in _controllers().items():
        harness = harness_double if tag == "src_srcdob" else harness_pid
        stored = _gains(harness, f"row {index}")
        designed = _gains(
            harness, f"design {hexes(ctrl.omega_C, ctrl.omega_Q or 1.0, ctrl.nominal.J_L)}"
        )
        assert stored == designed == _python_gains(ctrl), label


def test_bin_selection_is_the_python_rule(harness_double: Harness) -> None:
    table = knee_table()
    ranges = [r.J_L_range for r in table.rows[1:]]
    rng = np.random.default_rng(7)
    script, want = [], []
    for _ in range(200):
        J = float(np.exp(rng.uniform(np.log(0.02), np.log(0.5))))
        current = int(rng.integers(-1, 4))
        h = float(rng.choice([0.0, 0.02, 0.2]))
        script.append(f"bin {hexes(J)} {current} {hexes(h)}")
        cur = current - 1 if 1 <= current <= len(ranges) else None
        want.append(1 + select_row(ranges, J, cur, h))
    assert [int(x) for x in harness_double.run(["row 0", *script])] == want
