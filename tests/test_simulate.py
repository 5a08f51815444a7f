"""Tests of srcdob.simulate: scenarios, the two simulation paths, nonlinearities, summaries."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_allclose

from srcdob.controllers import Controller, paper_controllers
from srcdob.errors import CheckFailed, InputError
from srcdob.params import Implementation, TwoInertiaParams, knee_params
from srcdob.simulate import (
    SCENARIO_NAMES,
    Scenario,
    SimulationResult,
    builtin_scenario,
    simulate,
    simulate_continuous,
    trajectory_scenario,
)
from srcdob.trajectory import Trajectory

TS = 1e-4
NOMINAL = knee_params()
TRUE = NOMINAL.with_values(J_L=2 * NOMINAL.J_L)
IMPL = Implementation(sample_time=TS, delay_samples=1)
CTRLS = paper_controllers(NOMINAL)


def _short(name: str, duration: float = 0.8) -> Scenario:
    return (
        builtin_scenario(name, TS, duration=duration)
        if name != "tracking"
        else (builtin_scenario(name, TS, duration=2.0))
    )


@pytest.fixture(scope="module")
def load_step() -> Scenario:
    return builtin_scenario("load-step", TS)


def test_step_scenarios_step_on_the_sample_at_half_a_second() -> None:
    motor = builtin_scenario("motor-step", TS)
    load = builtin_scenario("load-step", TS)
    k = int(np.flatnonzero(motor.d_M)[0])
    assert_allclose(motor.t[k], 0.5, rtol=1e-12)
    assert_allclose([motor.d_M[-1], load.d_L[-1]], [1.0, 120.0], rtol=0)
    assert not motor.r.any()
    assert not motor.d_L.any()
    assert not load.d_M.any()
    assert_allclose(motor.t[-1], 2.0, rtol=1e-12)


def test_tracking_scenario_has_reference_and_reaction() -> None:
    sc = builtin_scenario("tracking", TS)
    assert sc.r.max() > 0.5
    assert np.abs(sc.d_L).max() > 1.0
    assert not sc.d_M.any()


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"r": np.zeros(3)}, "r"),
        ({"d_M": np.full(4, np.nan)}, "d_M"),
        ({"t": np.zeros((2, 2))}, "t"),
    ],
    ids=["length", "nan", "2-d"],
)
def test_scenario_validation(kwargs: dict[str, np.ndarray], field: str) -> None:
    base = {"t": np.arange(4) * TS, "r": np.zeros(4), "d_M": np.zeros(4), "d_L": np.zeros(4)}
    signals = {**base, **kwargs}
    with pytest.raises(InputError) as err:
        Scenario("x", signals["t"], signals["r"], signals["d_M"], signals["d_L"])
    assert err.value.field == field


def test_unknown_scenario() -> None:
    with pytest.raises(InputError, match="unknown"):
        builtin_scenario("jump", TS)


def test_sample_time_must_match_the_controller() -> None:
    sc = builtin_scenario("motor-step", 2 * TS, duration=0.1)
    with pytest.raises(InputError, match="differs from the controller's sample time"):
        simulate(CTRLS["pid+dob"], TRUE, IMPL, sc)


@pytest.mark.parametrize("scenario", SCENARIO_NAMES)
@pytest.mark.parametrize("ctrl", ["src+srcdob", "pid+dob"])
def test_linear_and_step_by_step_paths_agree(ctrl: str, scenario: str) -> None:
    sc = _short(scenario)
    fast = simulate(CTRLS[ctrl], TRUE, IMPL, sc)
    steps = simulate(CTRLS[ctrl], TRUE, IMPL, sc, step_by_step=True)
    scale = np.abs(fast.theta_L).max()
    # same arithmetic in a different order: agreement to rounding (relative 1e-9 of the peak)
    assert_allclose(steps.theta_L, fast.theta_L, rtol=0, atol=1e-9 * scale)
    assert_allclose(steps.theta_M, fast.theta_M, rtol=0, atol=1e-9 * np.abs(fast.theta_M).max())
    assert_allclose(steps.T_M, fast.T_M, rtol=0, atol=1e-9 * np.abs(fast.T_M).max())
    assert_allclose(steps.omega_L, fast.omega_L, rtol=0, atol=1e-9 * np.abs(fast.omega_L).max())


def test_pid_dob_load_step_settles_at_the_spring_deflection(load_step: Scenario) -> None:
    """PID + DOB holds θ_M = 0, so the spring carries d_L: θ_L = −d_L/(n² K) (rad)."""
    res = simulate(CTRLS["pid+dob"], TRUE, IMPL, load_step)
    expected = 120.0 / (TRUE.n**2 * TRUE.K)
    assert_allclose(res.steady_state_error, expected, rtol=1e-6)
    assert_allclose(res.T_M[-1], 120.0 / TRUE.n, rtol=1e-6)  # the DOB supplies d_L/n


def test_motor_step_is_compensated_by_the_observer() -> None:
    res = simulate(CTRLS["src+srcdob"], TRUE, IMPL, builtin_scenario("motor-step", TS))
    assert_allclose(res.T_M[-1], 1.0, rtol=1e-8)
    assert abs(res.steady_state_error) < 1e-9


def test_result_applies_the_torque_one_sample_late() -> None:
    sc = _short("motor-step", 0.6)
    res = simulate(CTRLS["pid+dob"], TRUE, IMPL, sc)
    k = int(np.flatnonzero(sc.d_M)[0])
    # the step arrives at sample k; the angles at k are not yet affected, so the torque
    # computed at k + 1 reacts and is applied at k + 2
    assert res.T_M[k + 1] == 0.0
    assert res.T_M[k + 2] != 0.0


def test_no_delay_reacts_one_sample_earlier() -> None:
    sc = _short("motor-step", 0.6)
    res = simulate(CTRLS["pid+dob"], TRUE, replace(IMPL, delay_samples=0), sc)
    k = int(np.flatnonzero(sc.d_M)[0])
    assert res.T_M[k] == 0.0
    assert res.T_M[k + 1] != 0.0


def test_torque_limit_is_respected_and_changes_the_response(load_step: Scenario) -> None:
    limit = 1.2
    free = simulate(CTRLS["pid+dob"], TRUE, IMPL, load_step)
    assert np.abs(free.T_M).max() > limit  # the limit is active in this run
    capped = simulate(CTRLS["pid+dob"], TRUE, replace(IMPL, torque_limit=limit), load_step)
    assert np.abs(capped.T_M).max() <= limit * (1 + 1e-12)
    assert capped.peak_error > free.peak_error


@pytest.mark.parametrize("ctrl", ["src+srcdob", "pid+dob"])
def test_quantisation_perturbs_little_with_fine_encoders(ctrl: str) -> None:
    sc = _short("load-step")
    ideal = simulate(CTRLS[ctrl], TRUE, IMPL, sc)
    fine = simulate(
        CTRLS[ctrl], TRUE, replace(IMPL, motor_encoder_counts=2**20, load_encoder_counts=2**22), sc
    )
    coarse = simulate(
        CTRLS[ctrl], TRUE, replace(IMPL, motor_encoder_counts=2**10, load_encoder_counts=2**12), sc
    )
    fine_dev = np.abs(fine.theta_L - ideal.theta_L).max()
    coarse_dev = np.abs(coarse.theta_L - ideal.theta_L).max()
    assert 0 < fine_dev < coarse_dev
    # a load-angle resolution of 2π/2^22 rad: the deviation stays within a few hundred counts
    assert fine_dev < 300 * 2 * math.pi / 2**22


def test_forcing_the_linear_path_with_nonlinearities_is_refused() -> None:
    with pytest.raises(InputError, match="step_by_step"):
        simulate(
            CTRLS["pid+dob"],
            TRUE,
            replace(IMPL, torque_limit=1.0),
            _short("motor-step"),
            step_by_step=False,
        )


@pytest.mark.parametrize("ctrl", ["src+srcdob", "pid+dob"])
def test_continuous_loop_is_close_to_the_digital_one(ctrl: str, load_step: Scenario) -> None:
    digital = simulate(CTRLS[ctrl], TRUE, IMPL, load_step)
    ideal = simulate_continuous(CTRLS[ctrl], TRUE, load_step)
    assert ideal.controller.endswith("(continuous)")
    # one sample of delay and discrete derivatives cost a little: peaks within 10 %
    assert_allclose(ideal.peak_error, digital.peak_error, rtol=0.1)
    assert_allclose(
        ideal.steady_state_error, digital.steady_state_error, atol=1e-6 * digital.peak_error
    )


def test_result_summary_numbers() -> None:
    t = np.arange(10, dtype=np.float64) * TS
    r = np.ones(10)
    theta = np.array([0.0, 0.5, 1.5, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.9])
    zero = np.zeros(10)
    res = SimulationResult("s", "c", t, theta * 120, theta, zero, zero, zero, r, zero, zero)
    e = r - theta
    assert_allclose(res.steady_state_error, 0.1, rtol=1e-12)  # last 10 %: one sample
    assert_allclose(res.rms_error, np.sqrt(np.mean(e**2)), rtol=1e-12)
    assert res.peak_error == 1.0
    assert next(iter(res.columns())) == "t"


def test_trajectory_scenario_runs_from_a_user_reference() -> None:
    t = np.arange(2001, dtype=np.float64) * TS
    # a 2 Hz swing of 0.1 rad that starts at rest
    traj = Trajectory(t=t, theta_L_ref=0.05 * (1 - np.cos(2 * np.pi * 2 * t)), source="unit")
    sc = trajectory_scenario(traj)
    assert sc.name == "tracking"
    assert "unit" in sc.description
    assert not sc.d_L.any()
    res = simulate(CTRLS["src+srcdob"], TRUE, IMPL, sc)
    assert_allclose(res.r, traj.theta_L_ref, rtol=0)
    assert res.rms_error < 0.02 * 0.1  # well inside the 157 rad/s loop bandwidth


def _run(ctrl: Controller, plant: TwoInertiaParams) -> SimulationResult:
    return simulate(ctrl, plant, IMPL, _short("motor-step"))


def test_label_names_the_run() -> None:
    res = simulate(CTRLS["pid+dob"], TRUE, IMPL, _short("motor-step", 0.1), label="baseline")
    assert res.controller == "baseline"
    assert _run(CTRLS["pid+dob"], TRUE).controller == "pid+dob"


@pytest.mark.parametrize("step_by_step", [False, True], ids=["linear", "step-by-step"])
def test_a_diverging_run_is_a_failed_check(step_by_step: bool) -> None:
    """SRC + SRCDOB with ω_Q = 1200π is unstable at 1 kHz sampling (ω_Q T_s = 3.8)."""
    slow = Implementation(sample_time=1e-3, delay_samples=1)
    sc = builtin_scenario("motor-step", 1e-3, duration=10.0)
    with pytest.raises(CheckFailed, match="unstable"):
        simulate(CTRLS["src+srcdob"], TRUE, slow, sc, step_by_step=step_by_step)
