"""The digital loop in (ω_C, ω_Q) for the tuner: controller response, sampled plants, objectives.

The controller side is written once, :func:`controller_response`, from the block formulas of
:mod:`srcdob.digital` (backward-difference velocities, forward-Euler integrators, the exactly
discretised Q filter of eq. (21), the velocity-form observer of eq. (16) with the momentum of
eq. (14) or ``J_t ω̂_M``, ``delay_samples`` of computation delay) and the symbolic multiple-root
gains of :func:`srcdob.symbolic.placement.pid_multiple_root_gains`.  The same code runs on numpy
complex arrays (numeric checks) and on :class:`CasadiComplex` pairs of casadi expressions
(the NLP).  The plant side is numeric per parameter sample: the ZOH plant's frequency response
on a fixed grid (:func:`srcdob.loops.plant_response`), computed once.

Objective "disturbance" (:class:`optimise.config.TuningSpec`): ``J = T_s Σ_{k<N} θ_L[k]²`` after
a unit step of ``d_L`` (held by the ZOH), ``N = horizon/T_s``, plus ``motor_weight`` times the
same for ``d_M``.  :func:`exact_disturbance` computes it from the closed-loop state space by
simulating the step response in blocks (a closed form through a discrete Lyapunov equation lost
precision on these stiff loops); :class:`LoopModel` gives the
smooth surrogate the NLP uses: with ``h`` the final value of the step response and ``E(z)`` the
transform of its transient ``θ_L[k] − h``, ``Σ_{k<N} θ² ≈ N h² + 2 h E(1) + (1/π)∫_0^π |E|² dφ``
(Parseval; the tail beyond the horizon dropped), integrated by the trapezoid rule on the grid.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from srcdob.controllers import Controller
from srcdob.digital import controller_ss
from srcdob.loops import interconnect
from srcdob.params import Implementation, TwoInertiaParams
from srcdob.plant import StateSpace, frequency_grid
from srcdob.plant import sampled_plant as _sampled

__all__ = [
    "CasadiComplex",
    "LoopModel",
    "controller_response",
    "exact_disturbance",
    "placement_gains_casadi",
    "sampled_plant",
]

FloatArray = NDArray[np.float64]


class CasadiComplex:
    """A complex number as a pair of casadi (or numpy) real expressions ``re + j·im``."""

    __slots__ = ("im", "re")

    def __init__(self, re: Any, im: Any = 0.0) -> None:
        self.re, self.im = re, im

    @staticmethod
    def _of(x: Any) -> CasadiComplex:
        return x if isinstance(x, CasadiComplex) else CasadiComplex(x, 0.0)

    def __add__(self, other: Any) -> CasadiComplex:
        o = self._of(other)
        return CasadiComplex(self.re + o.re, self.im + o.im)

    __radd__ = __add__

    def __neg__(self) -> CasadiComplex:
        return CasadiComplex(-self.re, -self.im)

    def __sub__(self, other: Any) -> CasadiComplex:
        return self + (-self._of(other))

    def __rsub__(self, other: Any) -> CasadiComplex:
        return self._of(other) - self

    def __mul__(self, other: Any) -> CasadiComplex:
        o = self._of(other)
        return CasadiComplex(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> CasadiComplex:
        o = self._of(other)
        mag = o.re * o.re + o.im * o.im
        return CasadiComplex(
            (self.re * o.re + self.im * o.im) / mag, (self.im * o.re - self.re * o.im) / mag
        )

    def __rtruediv__(self, other: Any) -> CasadiComplex:
        return self._of(other) / self

    def abs2(self) -> Any:
        return self.re * self.re + self.im * self.im


@cache
def _placement() -> tuple[Any, Any, dict[str, Any]]:
    from srcdob.symbolic.placement import pid_multiple_root_gains, placement_symbols

    _, omega_C, J = placement_symbols()
    return omega_C, J, pid_multiple_root_gains()


def placement_gains_casadi(omega_C: Any, J: float) -> tuple[Any, Any, Any]:
    """``(k_p, k_i, k_d)`` of section IV as casadi expressions of ``ω_C`` (sympy → casadi)."""
    from srcdob.symbolic.compile import to_casadi

    sym_C, sym_J, gains = _placement()
    values = {sym_C: omega_C, sym_J: J}
    kp, ki, kd = (to_casadi(gains[k], values) for k in ("kp", "ki", "kd"))
    return kp, ki, kd


def controller_response(
    name: str,
    nominal: TwoInertiaParams,
    impl: Implementation,
    zi: Any,
    *,
    omega_Q: Any,
    gains: tuple[Any, Any, Any],
    exp: Callable[[Any], Any],
    b_mn_zero: bool = True,
) -> tuple[Any, Any]:
    """``(K_M, K_L)``: applied torque per sampled ``θ_M`` and ``θ_L`` (r = 0), delay included.

    ``zi = e^{−jωT_s}`` (complex array or :class:`CasadiComplex`), ``gains = (k_p, k_i, k_d)``
    (of ``ω_C``: :func:`placement_gains_casadi` or :func:`srcdob.controllers.pid_gains`),
    ``exp`` the exponential of the arithmetic in use.  The blocks are those of
    :func:`srcdob.digital.difference_equations`.
    """
    Ts = impl.sample_time
    kp, ki, kd = gains
    D = (1 - zi) / Ts  # backward difference ω̂[k] = (θ[k] − θ[k−1]) / T_s
    Iop = Ts * zi / (1 - zi)  # forward Euler I[k+1] = I[k] + T_s e[k]
    C_FB = kp + ki * Iop + kd * D
    if name in ("src", "src+srcdob"):  # eq. (11), (12), (14)
        alpha, beta = nominal.J_M, 0.0 if b_mn_zero else nominal.B_M
        gamma, delta = nominal.J_L / nominal.n, nominal.B_L / nominal.n
        e_M, e_L = -(alpha + beta * Iop), -(gamma + delta * Iop)  # e = e_M θ_M + e_L θ_L
        p_M, p_L = alpha * D + beta, gamma * D + delta
    else:  # PID on e_M = n r − θ_M; DOB momentum J_t ω̂_M
        e_M, e_L = -1.0 + 0 * zi, 0 * zi
        p_M, p_L = nominal.rigid_inertia * D, 0 * zi
    if name in ("src+srcdob", "pid+dob"):
        a = exp(-omega_Q * Ts)
        Q = (1 - a) * zi / (1 - a * zi)  # z[k+1] = a z[k] + (1 − a) v[k]
        # T = T_fb + Q(T + w p) − w p  ⇒  T = T_fb/(1 − Q) − w p   (eq. (16)); w = ω_Q, or
        # (1 − a)/T_s for the matched observer (srcdob.params.Implementation.observer)
        w = (1 - a) / Ts if impl.observer == "matched" else omega_Q
        K_M = C_FB * e_M / (1 - Q) - w * p_M
        K_L = C_FB * e_L / (1 - Q) - w * p_L
    else:
        K_M, K_L = C_FB * e_M, C_FB * e_L
    delay = (
        zi**impl.delay_samples
        if not isinstance(zi, CasadiComplex)
        else _power(zi, impl.delay_samples)
    )
    return K_M * delay, K_L * delay


def _power(z: CasadiComplex, k: int) -> CasadiComplex:
    out = CasadiComplex(1.0, 0.0)
    for _ in range(k):
        out = out * z
    return out


def sampled_plant(plant: TwoInertiaParams, impl: Implementation) -> StateSpace:
    """The ZOH plant at ``impl``'s sample time (:func:`srcdob.plant.sampled_plant`, cached)."""
    return _sampled(plant, impl.sample_time)


def _trapezoid_weights(w: FloatArray) -> FloatArray:
    weights = np.zeros_like(w)
    dw = np.diff(w)
    weights[:-1] += dw / 2
    weights[1:] += dw / 2
    weights[0] += w[0]  # [0, ω_0]: the integrand is flat there
    return weights


@dataclass(frozen=True, eq=False)
class LoopModel:
    """Plant samples with their frequency grids and responses, and the casadi loop in
    ``u = (ln ω_C, ln ω_Q)``.

    ``function(u)`` returns, per plant sample and grid frequency, ``|1 + L|²`` and
    ``|1 − L|²`` (so that ``|S| ≤ M`` is ``M²|1 + L|² ≥ 1`` and ``|S − ½| ≤ 1/α`` is
    ``α²|1 − L|² ≤ 4|1 + L|²``) and, per sample, the disturbance surrogate ``J_v``.
    """

    name: str
    nominal: TwoInertiaParams
    impl: Implementation
    plants: tuple[TwoInertiaParams, ...]
    omega: FloatArray  # all grids concatenated
    segments: tuple[int, ...]  # sample v uses omega[segments[v]:segments[v+1]]
    horizon: float
    motor_weight: float
    b_mn_zero: bool
    function: ca.Function

    @classmethod
    def build(
        cls,
        name: str,
        nominal: TwoInertiaParams,
        impl: Implementation,
        plants: Sequence[TwoInertiaParams],
        *,
        horizon: float,
        motor_weight: float,
        b_mn_zero: bool = True,
        points: int = 160,
    ) -> LoopModel:
        Ts = impl.sample_time
        grids, segments = [], [0]
        for p in plants:
            # the plant's own grid (dense around its resonance) from 0.01 rad/s to Nyquist
            base = frequency_grid(p, impl, points)
            low = np.geomspace(1e-2, base[0], 12, endpoint=False)
            grids.append(np.concatenate([low, base]))
            segments.append(segments[-1] + grids[-1].size)
        omega = np.concatenate(grids)
        P_T = np.zeros((2, omega.size), dtype=complex)
        P_dL = np.zeros((2, omega.size), dtype=complex)
        for v, p in enumerate(plants):
            part = slice(segments[v], segments[v + 1])
            # load-side torque held by the ZOH like T_M; d_M enters like −T_M
            H = (
                sampled_plant(p, impl)
                .select(["T_M", "d_L"], ["theta_M", "theta_L"])
                .freqresp(grids[v])
            )
            P_T[:, part], P_dL[:, part] = H[:, 0], H[:, 1]
        u = ca.MX.sym("u", 2)
        omega_C, omega_Q = ca.exp(u[0]), ca.exp(u[1])
        J = 1.0 if name in ("src", "src+srcdob") else nominal.rigid_inertia
        gains = placement_gains_casadi(omega_C, J)
        zi = CasadiComplex(ca.DM(np.cos(omega * Ts)), ca.DM(-np.sin(omega * Ts)))
        K_M, K_L = controller_response(
            name, nominal, impl, zi, omega_Q=omega_Q, gains=gains, exp=ca.exp, b_mn_zero=b_mn_zero
        )

        def dm(x: NDArray[Any]) -> CasadiComplex:
            return CasadiComplex(ca.DM(x.real), ca.DM(x.imag))

        PM, PL = dm(P_T[0]), dm(P_T[1])
        L = -(K_M * PM + K_L * PL)
        one_plus, one_minus = 1 + L, 1 - L
        N = round(horizon / Ts)
        costs = []
        for QM, QL in ((dm(P_dL[0]), dm(P_dL[1])), (-PM, -PL)):  # d_L step, then d_M step
            T_app = (K_M * QM + K_L * QL) / one_plus
            H = PL * T_app + QL  # θ_L per step height of the disturbance
            per_plant = []
            for v in range(len(plants)):
                a, b = segments[v], segments[v + 1]
                w = grids[v]
                h = H.re[a]  # final value (read at 0.01 rad/s)
                E = CasadiComplex(H.re[a:b] - h, H.im[a:b]) / (
                    1 - CasadiComplex(ca.DM(np.cos(w * Ts)), ca.DM(-np.sin(w * Ts)))
                )
                E1 = E.re[0]
                weights = ca.DM(_trapezoid_weights(w) * Ts / math.pi)
                transient = ca.dot(weights, E.abs2())
                per_plant.append(Ts * (N * h**2 + 2 * h * E1 + transient))
            costs.append(ca.vertcat(*per_plant))
        J_total = costs[0] + motor_weight * costs[1]
        function = ca.Function(
            "loop",
            [u],
            [one_plus.abs2(), one_minus.abs2(), J_total],
            ["u"],
            ["one_plus_L2", "one_minus_L2", "J"],
        )
        return cls(
            name,
            nominal,
            impl,
            tuple(plants),
            omega,
            tuple(segments),
            horizon,
            motor_weight,
            b_mn_zero,
            function,
        )


def _closed(
    ctrl: Controller,
    plant: TwoInertiaParams,
    impl: Implementation,
    plant_d: StateSpace | None = None,
) -> StateSpace:
    """The closed digital loop (the interconnection of :mod:`srcdob.loops`), reusing a ZOH
    plant when one is given (the matrix exponential dominates the cost)."""
    sampled = plant_d if plant_d is not None else sampled_plant(plant, impl)
    return interconnect(
        sampled, controller_ss(ctrl, impl, extra_outputs=True), plant, impl.delay_samples, True
    )


def _step_energy(
    A: FloatArray, B: FloatArray, C: FloatArray, N: int, block: int = 100
) -> FloatArray:
    """``Σ_{k<N} y_i[k]²`` per column ``B_i``: ``x[k+1] = A x + B_i``, ``y = C x``, ``x[0] = 0``.

    Simulated in blocks of ``block`` samples (``y[k0+m] = C A^m x[k0] + Σ_{i<m} C A^i B``);
    closed forms through a discrete Lyapunov equation lose everything to cancellation on these
    badly scaled loop states (angles ~1e-4 rad beside torque integrals).
    """
    n, m_in = B.shape
    CA = np.empty((block, n))
    row = C.astype(float).copy()
    for i in range(block):
        CA[i] = row
        row = row @ A

    s = np.vstack([np.zeros((1, m_in)), np.cumsum(CA @ B, axis=0)[:-1]])  # Σ_{i<m} C A^i B

    AM = np.linalg.matrix_power(A, block)
    SB = np.zeros((n, m_in))
    power = np.eye(n)
    for _ in range(block):
        SB += power @ B
        power = power @ A
    x = np.zeros((n, m_in))
    total = np.zeros(m_in)
    done = 0
    while done < N:
        take = min(block, N - done)
        y = CA[:take] @ x + s[:take]
        total += np.sum(y * y, axis=0)
        x = AM @ x + SB
        done += take
    return total


def exact_disturbance(
    ctrl: Controller,
    plant: TwoInertiaParams,
    impl: Implementation,
    horizon: float,
    motor_weight: float,
    *,
    plant_d: StateSpace | None = None,
) -> tuple[float, float, float]:
    """``(J, J_L_part, steady_state_error)`` of the disturbance objective on one plant:
    ``T_s Σ_{k<N} θ_L²`` after unit steps of ``d_L`` (and, weighted, ``d_M``), from the closed
    loop's matrices; ``inf`` for an unstable loop.  ``steady_state_error``: final ``θ_L`` per
    unit ``d_L`` (0 for SRC types; ``−1/(n² K)`` for PID + DOB, which regulates ``θ_M`` only)."""
    sys = _closed(ctrl, plant, impl, plant_d)
    if not sys.is_stable():
        return math.inf, math.inf, math.nan
    N = round(horizon / impl.sample_time)
    C = sys.C[sys.outputs.index("theta_L")]
    B = sys.B[:, [sys.inputs.index("d_L"), sys.inputs.index("d_M")]]
    parts = impl.sample_time * _step_energy(sys.A, B, C, N)
    B = sys.B[:, sys.inputs.index("d_L")]
    steady = float(C @ np.linalg.solve(np.eye(sys.A.shape[0]) - sys.A, B))
    return float(parts[0] + motor_weight * parts[1]), float(parts[0]), steady
