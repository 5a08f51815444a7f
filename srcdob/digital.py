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
observer gain ``w``) are computed in one place, :class:`ControllerParameters`; the time-domain
views here and the frequency-domain view of :mod:`srcdob.frequency` read them from there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from srcdob.controllers import SRCDOB, Controller
from srcdob.errors import InputError
from srcdob.params import Implementation
from srcdob.plant import StateSpace

__all__ = [
    "CONTINUOUS_INPUTS",
    "DIGITAL_INPUTS",
    "ControllerParameters",
    "controller_ss",
    "difference_equations",
    "q_pole",
]

DIGITAL_INPUTS = ("r", "theta_M", "theta_L")
CONTINUOUS_INPUTS = ("r", "theta_M", "theta_L", "omega_M", "omega_L", "r_dot")


class _Builder:
    """Linear signals as coefficient vectors over ``[states; inputs]``."""

    def __init__(self, states: list[str], inputs: tuple[str, ...]) -> None:
        self.states, self.inputs = states, inputs
        self.size = len(states) + len(inputs)

    def __getitem__(self, name: str) -> np.ndarray:
        names = [*self.states, *self.inputs]
        vector = np.zeros(self.size)
        vector[names.index(name)] = 1.0
        return vector

    def zero(self) -> np.ndarray:
        return np.zeros(self.size)

    def build(
        self, updates: dict[str, np.ndarray], outputs: dict[str, np.ndarray], dt: float | None
    ) -> StateSpace:
        nx = len(self.states)
        rows = np.array([updates[name] for name in self.states]).reshape(nx, self.size)
        out = np.array(list(outputs.values())).reshape(len(outputs), self.size)
        return StateSpace(
            rows[:, :nx],
            rows[:, nx:],
            out[:, :nx],
            out[:, nx:],
            dt,
            self.inputs,
            tuple(outputs),
            tuple(self.states),
        )


Scalar = Any
"""A block parameter: a float, or a casadi expression (casadi ships no type information)."""


def _is_number(x: object) -> bool:
    return isinstance(x, int | float)


def q_pole(omega_Q: Scalar, sample_time: float) -> Scalar:
    """``a = exp(−ω_Q T_s)``: the pole of the Q filter of eq. (21) discretised exactly for a
    held input, ``z[k+1] = a z[k] + (1 − a) v[k]``.  The one place this number is computed;
    ``omega_Q`` may be a casadi expression (the tuner differentiates through it)."""
    x = -omega_Q * sample_time
    if _is_number(x):
        return math.exp(x)
    import casadi

    return casadi.exp(x)


def _observer_gain(omega_Q: Scalar, impl: Implementation) -> Scalar:
    """``w`` of the velocity-form observer: :meth:`Implementation.observer_gain` for numbers,
    the same formula in casadi for an expression."""
    if _is_number(omega_Q):
        return impl.observer_gain(float(omega_Q))
    if impl.observer == "matched":
        import casadi

        return -casadi.expm1(-omega_Q * impl.sample_time) / impl.sample_time
    return omega_Q


@dataclass(frozen=True)
class ControllerParameters:
    """The numbers of the controller's blocks (those :func:`difference_equations` lists),
    computed once from a controller and an implementation.

    ``src``: the SRC error and momentum (eqs. (12), (14)) with ``alpha``, ``beta``, ``gamma``,
    ``delta`` (eq. (11)); otherwise the PID types' ``e_M`` and, with an observer, the DOB
    momentum ``J ω̂_M``.  ``J``: the inertia the PID is placed for (1 for SRC, ``J_t`` for the
    PID types, which is also the DOB's).  ``kp``, ``ki``, ``kd``: ``C_FB``.  ``omega_Q``,
    ``a`` (:func:`q_pole`) and ``w`` (the observer gain of ``impl.observer``): ``None``
    without an observer; the ideal loop (``sample_time`` ``None``) has ``a = None`` and
    ``w = ω_Q``.  ``delay_samples``: 0 for the ideal loop.

    Built by :meth:`of`; :meth:`retuned` replaces ``ω_C`` and ``ω_Q`` by other values or casadi
    expressions (gains from the symbolic placement of section IV), as the tuner needs.
    """

    name: str
    n: float
    src: bool
    alpha: float
    beta: float
    gamma: float
    delta: float
    J: float
    omega_C: Scalar
    kp: Scalar
    ki: Scalar
    kd: Scalar
    omega_Q: Scalar | None
    a: Scalar | None
    w: Scalar | None
    sample_time: float | None
    delay_samples: int
    observer: str | None

    @classmethod
    def of(cls, ctrl: Controller, impl: Implementation | None) -> ControllerParameters:
        """The parameters of ``ctrl`` as implemented by ``impl`` (``None``: the ideal loop)."""
        src = ctrl.alpha is not None
        omega_Q = None if ctrl.omega_Q is None else float(ctrl.omega_Q)
        return cls(
            name=ctrl.name,
            n=ctrl.nominal.n,
            src=src,
            alpha=float(ctrl.alpha or 0.0),
            beta=float(ctrl.beta or 0.0),
            gamma=float(ctrl.gamma or 0.0),
            delta=float(ctrl.delta or 0.0),
            J=ctrl.placement_inertia,
            omega_C=ctrl.omega_C,
            kp=ctrl.kp,
            ki=ctrl.ki,
            kd=ctrl.kd,
            omega_Q=omega_Q,
            a=None if omega_Q is None or impl is None else q_pole(omega_Q, impl.sample_time),
            w=None
            if omega_Q is None
            else (impl.observer_gain(omega_Q) if impl is not None else omega_Q),
            sample_time=None if impl is None else impl.sample_time,
            delay_samples=0 if impl is None else impl.delay_samples,
            observer=None if impl is None else impl.observer,
        )

    @property
    def digital(self) -> bool:
        return self.sample_time is not None

    def observer_numbers(self) -> tuple[Scalar, Scalar, Scalar]:
        """``(ω_Q, a, w)`` of the observer (``a`` is ``None`` for the ideal loop)."""
        if self.omega_Q is None or self.w is None:
            raise InputError("controller", self.name, "has no observer")
        return self.omega_Q, self.a, self.w

    @property
    def implementation(self) -> Implementation | None:
        if self.sample_time is None:
            return None
        return Implementation(
            sample_time=self.sample_time,
            delay_samples=self.delay_samples,
            observer=self.observer or "velocity",
        )

    def retuned(self, omega_C: Scalar, omega_Q: Scalar | None = None) -> ControllerParameters:
        """The same controller with ``ω_C`` (and ``ω_Q``) replaced by numbers or casadi
        expressions: ``k_p, k_i, k_d`` from :func:`srcdob.symbolic.placement.\
pid_multiple_root_gains` (sympy → casadi), ``a`` and ``w`` recomputed."""
        from srcdob.symbolic.compile import to_casadi
        from srcdob.symbolic.placement import pid_multiple_root_gains, placement_symbols

        _, sym_C, sym_J = placement_symbols()
        gains = pid_multiple_root_gains()
        values = {sym_C: omega_C, sym_J: self.J}
        kp, ki, kd = (to_casadi(gains[k], values) for k in ("kp", "ki", "kd"))
        if (omega_Q is None) != (self.omega_Q is None):
            raise InputError("omega_Q", omega_Q, f"{self.name} needs it exactly with an observer")
        impl = self.implementation
        a = w = None
        if omega_Q is not None:
            a = None if impl is None else q_pole(omega_Q, impl.sample_time)
            w = omega_Q if impl is None else _observer_gain(omega_Q, impl)
        return replace(self, omega_C=omega_C, kp=kp, ki=ki, kd=kd, omega_Q=omega_Q, a=a, w=w)


def _uses(ctrl: Controller) -> tuple[bool, bool]:
    """Which optional states the controller needs: (the SRC integrator, the observer).

    The integral terms of eq. (12), ``(β e_M + δ e_L)/s``, share one integrator ``I_SRC``:
    two integrators would leave the combination ``δ I_M − β I_L`` unobservable, a spurious
    closed-loop pole at s = 0; with β = δ = 0 there is none."""
    return bool(ctrl.beta or ctrl.delta), ctrl.omega_Q is not None


def _state_names(ctrl: Controller, digital: bool) -> list[str]:
    use_I, observer = _uses(ctrl)
    states: list[str] = []
    if digital and observer:
        states.append("theta_M_prev")
        if isinstance(ctrl, SRCDOB):
            states.append("theta_L_prev")
    states += ["I_SRC"] * use_I + ["I_e"]
    if digital:
        states.append("e_prev")
    if observer:
        states.append("z")
    return states


def controller_ss(
    ctrl: Controller,
    impl: Implementation | None,
    extra_outputs: bool = False,
    include_delay: bool = False,
) -> StateSpace:
    """The controller as an LTI system (see the module docstring for inputs and outputs).

    ``include_delay`` (digital only) appends ``impl.delay_samples`` delay states so that ``T_M``
    is the torque applied to the ZOH at sample k (computed at k − delay).
    """
    digital = impl is not None
    states = _state_names(ctrl, digital)
    b = _Builder(states, DIGITAL_INPUTS if digital else CONTINUOUS_INPUTS)
    n = ctrl.nominal.n
    use_I, observer = _uses(ctrl)
    Ts = impl.sample_time if impl is not None else 0.0
    par = ControllerParameters.of(ctrl, impl)
    if digital:
        omega_M = (b["theta_M"] - b["theta_M_prev"]) / Ts if observer else b.zero()
        omega_L = (b["theta_L"] - b["theta_L_prev"]) / Ts if "theta_L_prev" in states else b.zero()
    else:
        omega_M, omega_L = b["omega_M"], b["omega_L"]
    e_M = n * b["r"] - b["theta_M"]
    e_L = b["r"] - b["theta_L"]
    I_SRC = b["I_SRC"] if use_I else b.zero()
    if par.src:  # SRC error (eq. (12)) and SRC momentum θ̇_SRC (eq. (14))
        alpha, beta, gamma, delta = par.alpha, par.beta, par.gamma, par.delta
        e = alpha * e_M + gamma * e_L + I_SRC
        e_I = beta * e_M + delta * e_L
        p = alpha * omega_M + beta * b["theta_M"] + gamma * omega_L + delta * b["theta_L"]
        if not digital:
            de_M, de_L = n * b["r_dot"] - omega_M, b["r_dot"] - omega_L
            de = alpha * de_M + gamma * de_L + beta * e_M + delta * e_L
    else:  # PID on the motor error; conventional DOB momentum J_t ω_M
        e = e_M
        p = par.J * omega_M
        if not digital:
            de = n * b["r_dot"] - omega_M
    if digital:
        de = (e - b["e_prev"]) / Ts
    T_fb = par.kp * e + par.ki * b["I_e"] + par.kd * de
    updates: dict[str, np.ndarray] = {}
    if observer:
        omega_Q, a, w = par.observer_numbers()
        d_hat = b["z"] - w * p  # velocity form of eq. (16)
        T = T_fb + d_hat
        v = T + w * p
        if a is not None:  # digital
            updates["z"] = a * b["z"] + (1 - a) * v
        else:
            updates["z"] = omega_Q * (v - b["z"])
    else:
        T = T_fb

    def step(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """Forward Euler ``x[k+1] = x[k] + T_s dx[k]`` (digital) or ``ẋ = dx`` (ideal)."""
        return x + Ts * dx if digital else dx

    if use_I:
        updates["I_SRC"] = step(b["I_SRC"], e_I)
    updates["I_e"] = step(b["I_e"], e)
    if digital:
        updates["e_prev"] = e
        updates["theta_M_prev"] = b["theta_M"]
        updates["theta_L_prev"] = b["theta_L"]
    outputs = {"T_M": T}
    if extra_outputs:
        outputs["e_SRC"] = e
        if observer:
            outputs["d_hat"] = d_hat
    sys = b.build(updates, outputs, impl.sample_time if impl is not None else None)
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
    use_I, observer = _uses(ctrl)
    integrator = ([0.0, Ts], [1.0, -1.0])  # forward Euler: I[k] = I[k−1] + T_s e[k−1]
    difference = ([1.0 / Ts, -1.0 / Ts], [1.0])  # backward difference
    blocks: dict[str, Any] = {}
    if observer:
        blocks["omega_M_hat"] = _tf(*difference, "theta_M", "omega_M_hat")
        if isinstance(ctrl, SRCDOB):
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
