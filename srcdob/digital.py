"""The controllers as LTI systems: the digital implementation (docs/design.md) and the ideal loop.

Digital (``impl`` given, ``dt = T_s``; inputs ``[r, theta_M, theta_L]``, the sampled encoder
angles): velocities by backward difference ``ω̂[k] = (θ[k] − θ[k−1])/T_s``; the integrators of the
SRC error (eq. (12)) and of the PID by forward Euler ``I[k+1] = I[k] + T_s e[k]``; the PID
derivative by backward difference of its error; the Q filter (eq. (21)) exact for a held input,
``z[k+1] = a z[k] + (1 − a) v[k]``, ``a = exp(−ω_Q T_s)``; the observer in velocity form
``d̂ = Q(T_M + ω_Q p) − ω_Q p`` with ``p = θ̇_SRC`` of eq. (14) (SRCDOB) or ``p = J_t ω̂_M``
(DOB), ``T_M`` being the torque the controller computes at the same sample.
The computation delay is *not* part of :func:`controller_ss` unless ``include_delay=True``;
:mod:`srcdob.loops` adds it between the controller and the ZOH.

Ideal (``impl=None``, continuous time): inputs ``[r, theta_M, theta_L, omega_M, omega_L,
r_dot]`` (true velocities and the reference derivative ``r_dot`` that the PID derivative of
the error needs; feed ``r_dot = ṙ``, or 0 for derivative-on-measurement), exact integrators,
no delay.

Outputs: ``T_M``; with ``extra_outputs=True`` also ``e_SRC`` (the PID's error: ``e_SRC`` of
eq. (12), or ``e_M`` for the PID types) and ``d_hat`` (observer types).

The numbers of the blocks (``α…δ``, ``J``, ``k_p, k_i, k_d``, ``ω_Q``, the Q pole ``a`` and the
observer gain ``w``) are computed in one place, :class:`ControllerParameters`
(:mod:`srcdob.digital_parameters`); the time-domain views here and the frequency-domain view
of :mod:`srcdob.frequency` read them from there.

The blocks themselves are described once, as a :class:`ControllerProgram`
(:func:`controller_program`, :mod:`srcdob.digital_program`): the signals of one sample as an
ordered list of linear equations in named signals and named numbers, then the state updates.
:func:`controller_ss` evaluates that program on coefficient vectors;
:class:`srcdob.runtime.DriveController` steps it on numbers (with the torque limit,
anti-windup and bumpless gain switching a drive needs); ``srcdob codegen`` prints its
equations as C. Those names are re-exported here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from srcdob.controllers import SRCDOB, Controller
from srcdob.digital_parameters import ControllerParameters, q_pole
from srcdob.digital_program import (
    CONSTANT_NUMBERS,
    CONTINUOUS_INPUTS,
    DIGITAL_INPUTS,
    ControllerProgram,
    Equation,
    Term,
    controller_program,
)
from srcdob.errors import InputError
from srcdob.params import Implementation
from srcdob.plant import StateSpace

__all__ = [
    "CONSTANT_NUMBERS",
    "CONTINUOUS_INPUTS",
    "DIGITAL_INPUTS",
    "ControllerParameters",
    "ControllerProgram",
    "Equation",
    "Term",
    "controller_program",
    "controller_ss",
    "difference_equations",
    "q_pole",
]


def controller_ss(
    ctrl: Controller,
    impl: Implementation | None,
    extra_outputs: bool = False,
    include_delay: bool = False,
) -> StateSpace:
    """The controller as an LTI system (see the module docstring for inputs and outputs): its
    program (:func:`controller_program`) evaluated on coefficient vectors.

    ``include_delay`` (digital only) appends ``impl.delay_samples`` delay states so that ``T_M``
    is the torque applied to the ZOH at sample k (computed at k − delay).
    """
    sys = controller_program(ControllerParameters.of(ctrl, impl)).state_space(extra_outputs)
    if include_delay:
        if impl is None:
            raise InputError("include_delay", include_delay, "needs a digital implementation")
        sys = _delay_output(sys, impl.delay_samples)
    return sys


def _delay_output(sys: StateSpace, samples: int) -> StateSpace:
    """Delay the first output (``T_M``) by ``samples`` samples (a shift register)."""
    if samples == 0:
        return sys
    nx, nu = sys.B.shape
    N = nx + samples
    A = np.zeros((N, N))
    B = np.zeros((N, nu))
    A[:nx, :nx], B[:nx] = sys.A, sys.B
    A[nx, :nx], B[nx] = sys.C[0], sys.D[0]  # w_1[k+1] = T_M[k]
    for i in range(1, samples):
        A[nx + i, nx + i - 1] = 1.0
    C = np.hstack([sys.C, np.zeros((sys.C.shape[0], samples))])
    D = sys.D.copy()
    C[0] = 0.0
    C[0, N - 1] = 1.0
    D[0] = 0.0
    names = tuple(f"T_M_delay{i + 1}" for i in range(samples))
    return StateSpace(A, B, C, D, sys.dt, sys.inputs, sys.outputs, sys.states + names)


def _numerator(sys: StateSpace, j: int, den: np.ndarray) -> np.ndarray:
    """Numerator of output 0 per input ``j``: ``det(zI − A + b c) + (d − 1) det(zI − A)``
    (the rank-one determinant identity; what ``scipy.signal.ss2tf`` computes, without its
    2 s import)."""
    b, c, d = sys.B[:, j], sys.C[0], float(sys.D[0, j])
    if not sys.A.size:
        return np.array([d])
    return np.asarray(np.poly(sys.A - np.outer(b, c)) + (d - 1.0) * den, dtype=float)


def _tf(b: list[float], a: list[float], x: str, y: str) -> dict[str, Any]:
    return {"input": x, "output": y, "b": [float(c) for c in b], "a": [float(c) for c in a]}


def difference_equations(ctrl: Controller, impl: Implementation) -> dict[str, Any]:
    """Every block of the digital controller as ``y = (b(z⁻¹)/a(z⁻¹)) x`` (JSON-ready).

    ``blocks`` maps a block name to ``{"input", "output", "b", "a"}`` with coefficient lists in
    powers of ``z⁻¹`` (``a[0] = 1``). Signals: ``e_M = n r − θ_M``, ``e_L = r − θ_L``;
    ``e_SRC = α e_M + γ e_L + I_SRC`` with ``I_SRC`` the integral of ``e_I = β e_M + δ e_L``
    (eq. (12)), or ``e_SRC = e_M`` (PID types);
    ``T' = C_FB e_SRC``; observer: ``p`` from ``momentum_weights`` (eq. (14); ``omega_*_hat`` are
    the velocity estimates), ``v = T_M + w p``, ``z = Q v``, ``d_hat = z − w p`` with
    ``w = observer_gain`` (ω_Q, or (1 − a)/T_s for ``impl.observer = "matched"``),
    ``T_M = T' + d_hat``. ``controller`` gives the overall transfers from each input to ``T_M``
    (delay excluded; ``delay_samples`` says how many samples later the torque is applied);
    these overall polynomials have several roots at ``z = 1`` and are ill-conditioned (about
    1e-5 relative in a simulation), so implement the blocks, not the overall transfers.
    """
    if not isinstance(impl, Implementation):
        raise InputError("impl", impl, "a digital implementation is required")
    Ts = impl.sample_time
    states = controller_program(ControllerParameters.of(ctrl, impl)).states
    use_I, observer = "I_SRC" in states, "z" in states
    integrator = ([0.0, Ts], [1.0, -1.0])  # forward Euler: I[k] = I[k−1] + T_s e[k−1]
    difference = ([1.0 / Ts, -1.0 / Ts], [1.0])  # backward difference
    blocks: dict[str, Any] = {}
    if observer:
        blocks["omega_M_hat"] = _tf(*difference, "theta_M", "omega_M_hat")
        if "theta_L_prev" in states:
            blocks["omega_L_hat"] = _tf(*difference, "theta_L", "omega_L_hat")
    if use_I:
        blocks["I_SRC"] = _tf(*integrator, "e_I", "I_SRC")
    par = ControllerParameters.of(ctrl, impl)
    kp, ki, kd = par.kp, par.ki, par.kd
    # kp + ki T_s z⁻¹/(1 − z⁻¹) + kd (1 − z⁻¹)/T_s over the common denominator 1 − z⁻¹
    blocks["C_FB"] = _tf(
        [kp + kd / Ts, -kp + ki * Ts - 2 * kd / Ts, kd / Ts], [1.0, -1.0], "e_SRC", "T_fb"
    )
    result: dict[str, Any] = {
        "controller_name": ctrl.name,
        "sample_time": Ts,
        "delay_samples": impl.delay_samples,
        "n": ctrl.nominal.n,
        "error_weights": (
            {"e_M": ctrl.alpha, "e_L": ctrl.gamma, "I_SRC": 1.0 if use_I else 0.0}
            if ctrl.alpha is not None
            else {"e_M": 1.0}
        ),
        "integrator_weights": ({"e_M": ctrl.beta, "e_L": ctrl.delta} if use_I else {}),
        "blocks": blocks,
    }
    if observer:
        omega_Q, a, w = par.observer_numbers()
        blocks["Q"] = _tf([0.0, 1.0 - a], [1.0, -a], "v", "z")
        result["omega_Q"] = omega_Q
        result["observer"] = impl.observer
        result["observer_gain"] = w  # w of v = T_M + w p, d̂ = z − w p
        result["momentum_weights"] = (
            {
                "omega_M_hat": ctrl.alpha,
                "theta_M": ctrl.beta,
                "omega_L_hat": ctrl.gamma,
                "theta_L": ctrl.delta,
            }
            if isinstance(ctrl, SRCDOB)
            else {"omega_M_hat": par.J}
        )
    sys = controller_ss(ctrl, impl)
    overall = {}
    den = np.poly(sys.A) if sys.A.size else np.ones(1)
    for j, name in enumerate(sys.inputs):
        num = _numerator(sys, j, den)
        # same-degree numerator and denominator in z read directly as polynomials in z⁻¹
        overall[name] = _tf(list(num), list(den), name, "T_M")
    result["controller"] = overall
    return result
