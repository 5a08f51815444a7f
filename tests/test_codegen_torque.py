"""Tests of srcdob codegen: the C torque against the Python controller, exact arithmetic and
the closed form, and the float build against ``numpy.float32`` (tests/codegen_support.py builds
and drives the harness)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from codegen_support import (
    CC,
    IMPL,
    KNEE,
    Harness,
    _controllers,
    _harness,
    _scenario,
    _step_response,
    hexes,
    steps,
)

from srcdob.controllers import Controller
from srcdob.digital import ControllerParameters, controller_program
from srcdob.params import TwoInertiaParams
from srcdob.plant import plant_ss, zoh
from srcdob.precision import single_precision
from srcdob.runtime import DriveController
from srcdob.simulate import Scenario, simulate

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine")


@pytest.fixture(scope="module")
def harness_double(tmp_path_factory: pytest.TempPathFactory) -> Harness:
    return _harness(tmp_path_factory.mktemp("double"))


@pytest.fixture(scope="module")
def harness_single(tmp_path_factory: pytest.TempPathFactory) -> Harness:
    return _harness(tmp_path_factory.mktemp("single"), single=True)


@pytest.fixture(scope="module")
def harness_pid(tmp_path_factory: pytest.TempPathFactory) -> Harness:
    return _harness(tmp_path_factory.mktemp("pid"), tag="pid_dob")


# ---------------------------------------------------------------------------------------------
# the torque, against the Python controller and the analysed loop


@pytest.mark.parametrize("scenario", ["motor-step", "load-step", "tracking"])
@pytest.mark.parametrize("label", list(_controllers()))
def test_double_torque_is_the_python_controllers_bit_for_bit(
    scenario: str, label: str, harness_double: Harness, harness_pid: Harness
) -> None:
    tag, index, ctrl = _controllers()[label]
    sc = _scenario(scenario, 1.5 if scenario == "tracking" else 1.0)
    # the plain steps (step_by_step): replayed angles then carry no block-start rounding
    # (the lifted linear path's replay is measured in test_codegen_studies and the README)
    run = simulate(ctrl, KNEE.with_values(J_L=0.2), IMPL, sc, step_by_step=True)
    harness = harness_double if tag == "src_srcdob" else harness_pid
    got = harness.torques([f"row {index}", *steps(run.r, run.theta_M, run.theta_L)])
    want = np.array(DriveController(ctrl, IMPL).run(run.r, run.theta_M, run.theta_L))
    assert np.array_equal(got, want)
    # the analysed loop computes the same torque in another order (its state space): the
    # sampled torque applied one sample later agrees to rounding amplified by the controller's
    # integrators, largest for the high-gain bin on the tracking cycle (see the README)
    peak = np.max(np.abs(run.T_M))
    error = np.max(np.abs(got[:-1] - run.T_M[1:])) / peak
    assert error < (1e-5 if scenario == "tracking" else 2e-9), error


def _exact_program(
    ctrl: Controller, r: np.ndarray, th_M: np.ndarray, th_L: np.ndarray
) -> list[float]:
    """The torques of the block description evaluated with 50 significant digits (mpmath):
    the same numbers and inputs, without the rounding of double precision."""
    import mpmath

    program = controller_program(ControllerParameters.of(ctrl, IMPL))
    with mpmath.workdps(50):
        numbers = {name: mpmath.mpf(float(program.number(name))) for name in program.number_names()}
        state = dict.fromkeys(program.states, mpmath.mpf(0))
        out = []
        for a, b, c in zip(r, th_M, th_L, strict=True):
            inputs = {
                "r": mpmath.mpf(float(a)),
                "theta_M": mpmath.mpf(float(b)),
                "theta_L": mpmath.mpf(float(c)),
            }
            values: dict[str, Any] = {}

            def value(
                name: str,
                values: dict[str, Any] = values,
                inputs: dict[str, Any] = inputs,
                state: dict[str, Any] = state,
            ) -> Any:
                if name in values:
                    return values[name]
                return state[name] if name in state else inputs[name]

            for eq in program.signal_equations:
                values[eq.target] = eq.evaluate(value, numbers.__getitem__)
            out.append(float(values["T_M"]))
            state = {eq.target: eq.evaluate(value, numbers.__getitem__) for eq in program.updates}
    return out


@pytest.mark.parametrize("label", list(_controllers()))
def test_the_c_torque_is_closer_to_exact_arithmetic_than_the_analysed_loops(
    label: str, harness_double: Harness, harness_pid: Harness
) -> None:
    """On a load step, the C torque (the program's order) is within 1e-12 of the peak from
    the program evaluated with 50 digits (measured: 1e-15 to 7e-13, the high-gain bin the
    largest), and no farther than the state-space simulation's torque is (5e-14 to 1.4e-12)."""
    tag, index, ctrl = _controllers()[label]
    t = np.arange(600, dtype=float) * 1e-4
    sc = Scenario("short", t, np.zeros(t.size), np.zeros(t.size), np.where(t >= 0.01, 120.0, 0.0))
    # the plain steps (step_by_step): replayed angles then carry no block-start rounding
    # (the lifted linear path's replay is measured in test_codegen_studies and the README)
    run = simulate(ctrl, KNEE.with_values(J_L=0.2), IMPL, sc, step_by_step=True)
    harness = harness_double if tag == "src_srcdob" else harness_pid
    got = harness.torques([f"row {index}", *steps(run.r, run.theta_M, run.theta_L)])
    exact = np.array(_exact_program(ctrl, run.r, run.theta_M, run.theta_L))
    peak = np.max(np.abs(exact))
    c_error = np.max(np.abs(got - exact)) / peak
    loop_error = np.max(np.abs(run.T_M[1:] - exact[:-1])) / peak
    assert c_error < 1e-12
    assert c_error <= loop_error


@pytest.mark.parametrize(
    ("R", "M", "L"), [(1e-3, 0, 0), (0, 1e-2, 0), (0, 0, 1e-3), (2e-3, 0.1, 5e-4)],
    ids=["reference", "motor", "load", "all"],
)  # fmt: skip
@pytest.mark.parametrize("label", ["src_srcdob-0", "src_srcdob-2", "pid_dob-0"])
def test_step_responses_equal_the_closed_form(
    label: str, R: float, M: float, L: float, harness_double: Harness, *, harness_pid: Harness
) -> None:
    tag, index, ctrl = _controllers()[label]
    N = 3000
    harness = harness_double if tag == "src_srcdob" else harness_pid
    got = harness.torques([f"row {index}", *steps([R] * N, [M] * N, [L] * N)])
    exact = np.array([float(v) for v in _step_response(ctrl, R, M, L, N)])
    assert np.max(np.abs(got - exact)) <= 1e-12 * np.max(np.abs(exact))


# ---------------------------------------------------------------------------------------------
# single precision


@pytest.mark.parametrize("scenario", ["load-step", "tracking"])
@pytest.mark.parametrize("index", [0, 1])
def test_float_build_is_the_float32_controller_bit_for_bit(
    scenario: str, index: int, harness_single: Harness
) -> None:
    ctrl = _controllers()[f"src_srcdob-{index}"][2]
    run = simulate(ctrl, KNEE.with_values(J_L=0.1), IMPL, _scenario(scenario, 1.0))
    got = harness_single.torques([f"row {index}", *steps(run.r, run.theta_M, run.theta_L)])
    program = single_precision(controller_program(ControllerParameters.of(ctrl, IMPL)))
    want = DriveController(program, IMPL, real=np.float32).run(run.r, run.theta_M, run.theta_L)
    assert np.array_equal(got, np.array(want, dtype=float))


def _loop_script(index: int, plant: TwoInertiaParams, sc: Scenario) -> list[str]:
    pd = zoh(plant_ss(plant), IMPL.sample_time)
    return [
        f"row {index}",
        f"loop {sc.t.size}",
        hexes(*pd.A.ravel()),
        hexes(*pd.B.ravel()),
        *(hexes(a, b, c) for a, b, c in zip(sc.r, sc.d_M, sc.d_L, strict=True)),
    ]


def _loop(harness: Harness, script: list[str]) -> np.ndarray:
    return np.array([[float.fromhex(x) for x in line.split()] for line in harness.run(script)])


@pytest.mark.parametrize("scenario", ["load-step", "tracking"])
@pytest.mark.parametrize("index", [0, 1, 2])
def test_closed_loop_with_the_c_controller(
    scenario: str, index: int, harness_double: Harness, harness_single: Harness
) -> None:
    """The C controller in the loop (plant in double, the delay line of the library): in
    double it is the analysed loop; in float the load angle stays within 1 µrad of it and the
    tracking error statistics within 1 %."""
    ctrl = _controllers()[f"src_srcdob-{index}"][2]
    plant = KNEE.with_values(J_L=0.2)
    sc = _scenario(scenario, 1.5)
    ref = simulate(ctrl, plant, IMPL, sc)
    script = _loop_script(index, plant, sc)
    double, single = _loop(harness_double, script), _loop(harness_single, script)
    assert np.max(np.abs(double[:, 1] - ref.theta_L)) < 1e-12
    assert np.max(np.abs(double[:, 2] - ref.T_M)) < 1e-9 * np.max(np.abs(ref.T_M))
    assert np.max(np.abs(single[:, 1] - ref.theta_L)) < 1e-6
    rms = float(np.sqrt(np.mean((sc.r - single[:, 1]) ** 2)))
    assert rms == pytest.approx(ref.rms_error, rel=1e-2)
    emulated = simulate(ctrl, plant, IMPL, sc, single_precision=True)
    assert np.max(np.abs(emulated.theta_L - single[:, 1])) < 1e-6
