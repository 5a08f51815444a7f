"""Tests of srcdob.frequency: the controller's frequency model is its state space.

The one model (:func:`srcdob.frequency.controller_response`) against the frequency response of
:func:`srcdob.digital.controller_ss` for every controller, both observer forms, several delays
and the ideal loop, evaluated on numpy arrays and on casadi pairs (the tuner's form, with ω_C and
ω_Q symbolic)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from srcdob.controllers import PID, PIDDOB, SRC, SRCDOB, Controller, pid_gains
from srcdob.digital import ControllerParameters, controller_ss, difference_equations, q_pole
from srcdob.errors import InputError
from srcdob.frequency import (
    CasadiComplex,
    controller_blocks,
    controller_response,
    frequency_variable,
)
from srcdob.params import Implementation, knee_params

KNEE = knee_params()
TS = 1e-4
CONTROLLERS: dict[str, Controller] = {
    "src": SRC(KNEE, 50 * math.pi),
    "src-bmn": SRC(KNEE, 50 * math.pi, b_mn_zero=False),
    "src+srcdob": SRCDOB(KNEE, 50 * math.pi, 1200 * math.pi),
    "src+srcdob-bmn": SRCDOB(KNEE, 50 * math.pi, 1200 * math.pi, b_mn_zero=False),
    "pid+dob": PIDDOB(KNEE, 60 * math.pi, 50 * math.pi),
    "pid": PID(KNEE, 60 * math.pi),
}
IMPLS = {
    f"{observer}-d{delay}": Implementation(sample_time=TS, delay_samples=delay, observer=observer)
    for observer in ("velocity", "matched")
    for delay in (0, 1, 3)
}
# from 1 rad/s (below, the state space's own solve loses digits to its poles at z = 1) to
# Nyquist included
OMEGA = np.concatenate([np.geomspace(1.0, math.pi / TS, 60, endpoint=False), [math.pi / TS]])


def _reference(ctrl: Controller, impl: Implementation | None) -> np.ndarray:
    """``(K_M, K_L)`` from the state space: the applied torque per θ_M and θ_L (r = 0)."""
    if impl is not None:
        sys = controller_ss(ctrl, impl, include_delay=True)
        return np.asarray(sys.select(["theta_M", "theta_L"], ["T_M"]).freqresp(OMEGA)[0])
    H = controller_ss(ctrl, None).select(["theta_M", "theta_L", "omega_M", "omega_L"], ["T_M"])
    K = H.freqresp(OMEGA)[0]
    s = 1j * OMEGA
    return np.asarray([K[0] + s * K[2], K[1] + s * K[3]])  # the ideal loop sees ω = s θ


def _assert_matches(ours: tuple[np.ndarray, np.ndarray], ref: np.ndarray) -> None:
    assert_allclose(ours[0], ref[0], rtol=1e-9, atol=0)
    # K_L is zero for the PID types, exactly in both routes
    assert_allclose(ours[1], ref[1], rtol=1e-9, atol=1e-12 * np.abs(ref[0]).max())


@pytest.mark.parametrize("impl", [*IMPLS.values(), None], ids=[*IMPLS.keys(), "ideal"])
@pytest.mark.parametrize("ctrl", CONTROLLERS.values(), ids=CONTROLLERS.keys())
def test_numpy_model_is_the_state_space(ctrl: Controller, impl: Implementation | None) -> None:
    par = ControllerParameters.of(ctrl, impl)
    x = frequency_variable(OMEGA, par.sample_time)
    _assert_matches(controller_response(par, x), _reference(ctrl, impl))


@pytest.mark.parametrize("impl", [*IMPLS.values(), None], ids=[*IMPLS.keys(), "ideal"])
@pytest.mark.parametrize("ctrl", CONTROLLERS.values(), ids=CONTROLLERS.keys())
def test_casadi_model_is_the_state_space(ctrl: Controller, impl: Implementation | None) -> None:
    """The tuner's form: ω_C and ω_Q symbolic, gains from the symbolic placement, the Q pole
    and the observer gain casadi expressions; evaluated at the controller's values."""
    wC, wQ = ca.SX.sym("wC"), ca.SX.sym("wQ")
    par = ControllerParameters.of(ctrl, impl).retuned(wC, None if ctrl.omega_Q is None else wQ)
    K_M, K_L = controller_response(par, frequency_variable(OMEGA, par.sample_time, casadi=True))
    f = ca.Function("K", [wC, wQ], [K_M.re, K_M.im, K_L.re, K_L.im])
    parts = [np.array(v).ravel() for v in f(ctrl.omega_C, ctrl.omega_Q or 1.0)]
    ours = (parts[0] + 1j * parts[1], parts[2] + 1j * parts[3])
    _assert_matches(ours, _reference(ctrl, impl))
    gains = ca.Function("g", [wC], [par.kp, par.ki, par.kd])(ctrl.omega_C)
    assert_allclose([float(g) for g in gains], pid_gains(ctrl.omega_C, par.J), rtol=1e-14)


def test_parameters_are_the_controllers_and_the_blocks() -> None:
    """The record holds what the controller and difference_equations say, computed once."""
    ctrl = SRCDOB(KNEE, 50 * math.pi, 1200 * math.pi)
    impl = IMPLS["matched-d1"]
    par = ControllerParameters.of(ctrl, impl)
    eqs = difference_equations(ctrl, impl)
    assert (par.alpha, par.beta, par.gamma, par.delta) == (
        ctrl.alpha,
        ctrl.beta,
        ctrl.gamma,
        ctrl.delta,
    )
    assert (par.kp, par.ki, par.kd, par.J) == (ctrl.kp, ctrl.ki, ctrl.kd, 1.0)
    assert par.a == q_pole(ctrl.omega_Q, TS) == math.exp(-ctrl.omega_Q * TS)
    assert eqs["blocks"]["Q"]["a"] == [1.0, -par.a]
    assert par.w == eqs["observer_gain"] == impl.observer_gain(ctrl.omega_Q)
    ideal = ControllerParameters.of(ctrl, None)
    assert (ideal.a, ideal.w, ideal.delay_samples) == (None, ctrl.omega_Q, 0)
    dob = ControllerParameters.of(CONTROLLERS["pid+dob"], impl)
    assert not dob.src
    assert KNEE.rigid_inertia == dob.J
    assert ControllerParameters.of(CONTROLLERS["pid"], impl).a is None


def test_blocks_at_low_frequency() -> None:
    """The blocks' limits: ω̂ → jω θ, I → 1/(jω), Q → 1, the delay a pure phase."""
    par = ControllerParameters.of(CONTROLLERS["src+srcdob"], IMPLS["velocity-d3"])
    w = np.array([1e-2])
    b = controller_blocks(par, frequency_variable(w, TS))
    assert_allclose(b.velocity, 1j * w, rtol=1e-5)
    assert_allclose(b.integrator, 1 / (1j * w), rtol=1e-5)
    assert_allclose(b.Q, 1.0, rtol=1e-5)
    assert_allclose(b.delay, np.exp(-3j * w * TS), rtol=1e-15)


def test_retuning_needs_the_observer_exactly_when_the_controller_has_one() -> None:
    par = ControllerParameters.of(CONTROLLERS["pid"], IMPLS["velocity-d1"])
    with pytest.raises(InputError, match="omega_Q"):
        par.retuned(100.0, 50.0)


def test_casadi_complex_arithmetic() -> None:
    z = CasadiComplex(1.0, 2.0)
    w = (3 - z) * z / (1 + z) + z**3 - (-z)
    ref = (3 - (1 + 2j)) * (1 + 2j) / (2 + 2j) + (1 + 2j) ** 3 + (1 + 2j)
    assert_allclose(complex(w.re, w.im), ref, rtol=1e-15)
    assert_allclose((1 / z).abs2(), 1 / 5, rtol=1e-15)
