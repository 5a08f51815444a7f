"""The digital loop in (ω_C, ω_Q) for the tuner: controller response, sampled plants, objectives.

The controller side is the one frequency-domain model of the controller,
:func:`srcdob.frequency.controller_response`, on :class:`srcdob.frequency.CasadiComplex` pairs of
casadi expressions: its parameters are :meth:`srcdob.digital.ControllerParameters.retuned` with
``ω_C`` and ``ω_Q`` symbolic (the multiple-root gains of
:func:`srcdob.symbolic.placement.pid_multiple_root_gains`, the Q pole and the observer gain as
casadi expressions).  The plant side is numeric per parameter sample: the ZOH plant's frequency
response on a fixed grid (the state-space response of :func:`srcdob.plant.sampled_plant`),
computed once.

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
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from srcdob.arrays import FloatArray
from srcdob.controllers import Controller, make_controller
from srcdob.digital import ControllerParameters, controller_ss
from srcdob.frequency import (
    CasadiComplex,
    controller_response,
    frequency_variable,
    reference_response,
)
from srcdob.loops import interconnect
from srcdob.params import Implementation, TwoInertiaParams
from srcdob.plant import StateSpace, frequency_grid
from srcdob.plant import sampled_plant as _sampled

__all__ = [
    "GoalInputs",
    "LoopModel",
    "exact_disturbance",
    "sampled_plant",
    "tunable_parameters",
]


def tunable_parameters(
    name: str,
    nominal: TwoInertiaParams,
    impl: Implementation,
    omega_C: Any,
    omega_Q: Any | None,
    *,
    b_mn_zero: bool = True,
) -> ControllerParameters:
    """The parameters of controller ``name`` designed on ``nominal`` with ``ω_C``, ``ω_Q``
    given as numbers or casadi expressions (:meth:`ControllerParameters.retuned`)."""
    observer = name in ("src+srcdob", "pid+dob")
    template = make_controller(name, nominal, 1.0, 1.0 if observer else None, b_mn_zero)
    return ControllerParameters.of(template, impl).retuned(omega_C, omega_Q if observer else None)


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
    # with ``goals``: per sample the surrogates of the soft goals (SI; see GoalSurrogates),
    # and ``combined``: ``function``'s outputs and then those, from one controller response
    goals: ca.Function | None = None
    combined: ca.Function | None = None

    def __post_init__(self) -> None:
        # a model is reused for equal arguments (optimise.tune.loop_model): read-only
        self.omega.setflags(write=False)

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
        goals: GoalInputs | None = None,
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
        par = tunable_parameters(name, nominal, impl, omega_C, omega_Q, b_mn_zero=b_mn_zero)
        K_M, K_L = controller_response(par, frequency_variable(omega, Ts, casadi=True))

        def dm(x: NDArray[Any]) -> CasadiComplex:
            return CasadiComplex(ca.DM(x.real), ca.DM(x.imag))

        PM, PL = dm(P_T[0]), dm(P_T[1])
        L = -(K_M * PM + K_L * PL)
        one_plus, one_minus = 1 + L, 1 - L
        N = round(horizon / Ts)
        costs = []
        responses = []
        for QM, QL in ((dm(P_dL[0]), dm(P_dL[1])), (-PM, -PL)):  # d_L step, then d_M step
            T_app = (K_M * QM + K_L * QL) / one_plus
            H = PL * T_app + QL  # θ_L per step height of the disturbance
            responses.append(H)
            per_plant = []
            for v in range(len(plants)):
                a, b = segments[v], segments[v + 1]
                w = grids[v]
                h = H.re[a]  # final value (read at 0.01 rad/s)
                E = CasadiComplex(H.re[a:b] - h, H.im[a:b]) / (
                    1 - frequency_variable(w, Ts, casadi=True)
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
        goal_function = combined = None
        if goals is not None:
            noise = []
            for v in range(len(plants)):
                a, b = segments[v], segments[v + 1]
                weights = ca.DM(_trapezoid_weights(grids[v]) * Ts / math.pi)
                S2 = 1 / one_plus.abs2()[a:b]
                KM2 = (K_M.re[a:b] ** 2 + K_M.im[a:b] ** 2) * S2
                KL2 = (K_L.re[a:b] ** 2 + K_L.im[a:b] ** 2) * S2
                noise.append(
                    goals.noise_variance[0] * ca.dot(weights, KM2)
                    + goals.noise_variance[1] * ca.dot(weights, KL2)
                )
            x_grid = frequency_variable(omega, Ts, casadi=True)
            K_r = reference_response(par, x_grid)
            G_r = (1 - PL * K_r / one_plus) / (1 - x_grid)  # error per reference increment
            H_d = responses[0]  # θ_L per unit d_L
            track = []
            for v in range(len(plants)):
                a, b = segments[v], segments[v + 1]
                W_rr, W_rd, W_dd = goals.weights(grids[v])
                Gr = CasadiComplex(G_r.re[a:b], G_r.im[a:b])
                Hd = CasadiComplex(H_d.re[a:b], H_d.im[a:b])
                cross = Gr * CasadiComplex(Hd.re, -Hd.im)  # G_r conj(H_d)
                track.append(
                    ca.dot(ca.DM(W_rr), Gr.abs2())
                    + ca.dot(ca.DM(W_dd), Hd.abs2())
                    - 2 * (ca.dot(ca.DM(W_rd.real), cross.re) - ca.dot(ca.DM(W_rd.imag), cross.im))
                )
            surrogates = [costs[0], costs[1], ca.vertcat(*track), ca.vertcat(*noise)]
            names = ["ise_load", "ise_motor", "track_energy", "noise_variance"]
            goal_function = ca.Function("goals", [u], surrogates, ["u"], names)
            combined = ca.Function(
                "loop_goals",
                [u],
                [one_plus.abs2(), one_minus.abs2(), J_total, *surrogates],
                ["u"],
                ["one_plus_L2", "one_minus_L2", "J", *names],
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
            goal_function,
            combined,
        )


# the share of the cycle's spectral energy the tracking surrogate may leave out (relative
# error of the goal about 1e-5 on the knee: the loops attenuate what is left out)
TRACKING_TAIL = 1e-7


@dataclass(frozen=True, eq=False)
class GoalInputs:
    """What the soft goals' surrogates need besides the loop: the cycle of the tracking goal,
    as the spectra of the reference's increments ``Δr`` and of the load torque ``d_L`` at the
    bins ``omega`` (rad/s) of an FFT of length ``M`` (those that carry all but
    :data:`TRACKING_TAIL` of both
    signals' energy; the zero bin evaluated at ``omega[0]``, a hair above 0), and the
    variances of the measurement noise on ``θ_M`` and ``θ_L`` (rad²)."""

    omega: FloatArray
    dr: NDArray[np.complex128]
    d_L: NDArray[np.complex128]
    M: int
    noise_variance: tuple[float, float]

    def __post_init__(self) -> None:
        # the same inputs are shared by every loop model built on them: read-only
        for array in (self.omega, self.dr, self.d_L):
            array.setflags(write=False)

    def weights(self, grid: FloatArray) -> tuple[FloatArray, NDArray[np.complex128], FloatArray]:
        """The cycle's spectra on a loop grid: each FFT bin's ``|ΔR|²``, ``ΔR conj(D)`` and
        ``|D|²`` (Parseval's factors included) shared between the two grid frequencies around
        it, linearly in ``ln ω`` (below the grid: all to its first point). Summed against a
        smooth response on the grid, that is the response interpolated to every bin:
        ``Σ_b |E_b|²`` with ``E = G_r ΔR − H_d D``."""
        factor = np.where(self.omega <= self.omega[0], 1.0, 2.0) / self.M
        rr = factor * np.abs(self.dr) ** 2
        rd = factor * self.dr * np.conj(self.d_L)
        dd = factor * np.abs(self.d_L) ** 2
        log_grid = np.log(grid)
        position = np.interp(np.log(self.omega), log_grid, np.arange(grid.size))
        low = np.minimum(np.floor(position).astype(int), grid.size - 2)
        share = position - low
        out_rr, out_dd = np.zeros(grid.size), np.zeros(grid.size)
        out_rd = np.zeros(grid.size, dtype=complex)
        for out, value in ((out_rr, rr), (out_rd, rd), (out_dd, dd)):
            np.add.at(out, low, (1 - share) * value)
            np.add.at(out, low + 1, share * value)
        return out_rr, out_rd, out_dd

    @classmethod
    def of(
        cls,
        r: FloatArray,
        d_L: FloatArray,
        sample_time: float,
        settle: float,
        noise_variance: tuple[float, float],
    ) -> GoalInputs:
        """From the cycle's samples (``settle`` s of zeros appended before the FFT, so that
        the loop settles inside the window: Parseval on the padded window is then the sum of
        the squared error of the cycle and of its settling)."""
        r = np.asarray(r, dtype=float)
        d = np.asarray(d_L, dtype=float)
        dr = np.diff(np.concatenate([[0.0], r]))
        M = 1 << math.ceil(math.log2(r.size + max(settle / sample_time, 1.0)))
        DR, DL = np.fft.rfft(dr, M), np.fft.rfft(d, M)
        keep = np.zeros(DR.size, dtype=bool)
        for spectrum in (DR, DL):
            energy = np.abs(spectrum) ** 2
            total = float(energy.sum())
            if total > 0:
                cumulative = np.cumsum(energy) / total
                last = int(np.searchsorted(cumulative, 1 - TRACKING_TAIL)) + 1
                keep[: min(last + 1, keep.size)] = True
        index = np.flatnonzero(keep)
        omega = np.asarray(2 * math.pi * index / (M * sample_time), dtype=float)
        omega[index == 0] = 1e-3 * 2 * math.pi / (M * sample_time)  # the limit at 0
        return cls(omega, DR[index], DL[index], M, noise_variance)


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
