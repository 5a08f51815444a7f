"""The fit's weighted least-squares problem in casadi, solved by IPOPT with a Gauss–Newton Hessian.

The residuals are the log-magnitude and phase errors of the model against the data,
``ln|ratio|`` and ``arg(ratio)`` with ``ratio = H_model (1 − T_C G e^(jωτ)) / H`` (``G``: the
data's friction regressor, zero for a frequency response; the friction acts at the motor
without the drive's delay ``τ``), weighted per point. The variables are
``x = (ln J_M, ln B_M, ln J_L, ln B_L, ln K, τ/τ_s, T_C/T_s, a)``: the five plant parameters in
logarithms (positive by construction), the delay and the Coulomb friction scaled to about one,
and a log's cubic torque term ``a`` (:mod:`srcdob.spectral`: ``ratio`` gains ``+ a G_c/H``);
a variable is held fixed by equal bounds (a given delay, no friction for a frequency response,
the delay profile's points). The weights are a parameter of the one compiled solver, so that
reweighting, leaving points out and the profile reuse it.

Why a Gauss–Newton Hessian: the exact Hessian of ``½‖r‖²`` adds ``Σ rᵢ ∇²rᵢ``, which is
indefinite where the data barely determine a combination of parameters (a band above the
resonance: J_M is fixed by the data, K and J_L trade along a ridge). IPOPT's inertia correction
then takes tiny steps and stops at its iteration limit far from the minimum (with casadi
3.8.2's IPOPT: 200 iterations, and J_M 95 % off on the knee's band 150–1000 Hz). ``JᵀJ`` is positive
semi-definite, the standard model of nonlinear least squares: the same fits converge in 20–40
iterations, and every solve's status is checked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from srcdob.identify import FIT_KEYS, FrequencyData
from srcdob.params import TwoInertiaParams

__all__ = [
    "CUBIC", "DELAY", "FRICTION", "MAX_ITERATIONS", "PROFILE_ITERATIONS", "SEARCH_ITERATIONS",
    "VARIABLES", "FitProblem", "Solution",
]  # fmt: skip

FloatArray = NDArray[np.float64]

VARIABLES = (*FIT_KEYS, "delay", "friction", "cubic")
DELAY, FRICTION, CUBIC = 5, 6, 7
_BOUND = 25.0  # ln(parameter) within ±25 of the start
_LIMIT = math.log(1e30)  # ... and every parameter within 1e-30 to 1e30 (SI)
_DAMPING_FLOOR = 1e-7  # of critical damping: the least damping the fit considers
_SQUARINGS = 30  # the sampled model's scaling and squaring (see _sampled)
_TAYLOR = 8
# IPOPT's statuses of a solution (a search direction below rounding: converged as far as the
# data's own rounding allows)
_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small")
PROFILE_ITERATIONS = 10  # a point of the delay profile (warm-started from its neighbour)
SEARCH_ITERATIONS = 60  # a start point's refinement
MAX_ITERATIONS = 150  # the final refinement


def _options(hess: Any, iterations: int) -> dict[str, Any]:
    return {
        "ipopt.print_level": 0,
        "print_time": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": iterations,
        "show_eval_warnings": False,  # IPOPT steps back from a NaN: no need to print it
        "ipopt.tol": 1e-12,
        # a point where the error has stayed below 1e-6 for ten iterations is as good as the
        # data's rounding allows (IPOPT otherwise cycles there to its iteration limit)
        "ipopt.acceptable_tol": 1e-6,
        "ipopt.acceptable_iter": 10,
        "hess_lag": hess,
        "calc_lam_p": False,  # no multipliers of the weights (and no derivative of √w at 0)
    }


@dataclass(frozen=True)
class Solution:
    """One IPOPT solve: the variables, ``½‖r‖²``, IPOPT's status and iteration count."""

    x: FloatArray
    cost: float
    status: str
    iterations: int

    @property
    def converged(self) -> bool:
        return self.status in _CONVERGED


def _sampled(  # noqa: PLR0917  (the plant's parameters, as in _residuals)
    J_M: Any, B_M: Any, JL: Any, BL: Any, K: Any, T: float, omega: FloatArray
) -> tuple[Any, Any]:
    """Real and imaginary parts of the exact zero-order-hold response ``θ_M/T_M`` at
    ``omega``, symbolically in the parameters (load quantities referred to the motor).

    ``E = expm([[A, B], [0, 0]] T)`` holds ``Φ`` and ``Γ`` of the sampled plant; it is computed
    as ``Ẽ = E − I`` by scaling and squaring (a Taylor series of ``Ẽ`` for ``T/2³⁰``, then
    ``Ẽ ← Ẽ (2I + Ẽ)`` thirty times: no ``1 + small`` is ever formed, and a mode up to 10⁴
    times the sample rate keeps the series' argument below one). In the delta operator
    ``δ = (z − 1)/T`` the response is ``C (δI − F)⁻¹ G`` with ``F = (Φ − I)/T``, ``G = Γ/T``,
    whose characteristic polynomial and adjugate come from the Faddeev–LeVerrier recursion;
    near ``z = 1`` (the low band of a fast drive) the delta form keeps the accuracy that
    polynomials in ``z`` lose. In the motor's states ``θ_M, ω_M`` and the load's referred to
    the motor (``θ_L' = n θ_L``), ``P_MM`` is that of :mod:`srcdob.plant`."""
    A = ca.MX.zeros(5, 5)
    A[0, 1] = 1.0
    A[1, 0], A[1, 1], A[1, 2], A[1, 4] = -K / J_M, -B_M / J_M, K / J_M, 1.0 / J_M
    A[2, 3] = 1.0
    A[3, 0], A[3, 2], A[3, 3] = K / JL, -K / JL, -BL / JL
    h = T / 2.0**_SQUARINGS
    M = A * h
    term, E = M, M
    for k in range(2, _TAYLOR + 1):
        term = term @ M / k
        E = E + term
    eye = ca.DM.eye(5)
    for _ in range(_SQUARINGS):
        E = E @ (2 * eye + E)
    F, G = E[:4, :4] / T, E[:4, 4] / T
    # Faddeev–LeVerrier: adj(δI − F) = Σ N_k δ^(4−k), det(δI − F) = δ⁴ + Σ c_j δ^j
    eye4 = ca.DM.eye(4)
    N = eye4
    c: list[Any] = [0.0] * 4
    numerator = [N[0, :] @ G]
    for k in range(1, 5):
        FN = F @ N
        c[4 - k] = -ca.trace(FN) / k
        if k < 4:
            N = FN + c[4 - k] * eye4
            numerator.append(N[0, :] @ G)
    zr, zi = np.cos(omega * T) - 1.0, np.sin(omega * T)
    dr, di = ca.DM(zr / T), ca.DM(zi / T)

    def horner(coefs: list[Any]) -> tuple[Any, Any]:
        pr, pi = coefs[0], 0 * dr
        for coef in coefs[1:]:
            pr, pi = pr * dr - pi * di + coef, pr * di + pi * dr
        return pr, pi

    nr, ni = horner(numerator)  # δ³ … δ⁰
    qr, qi = horner([1.0, c[3], c[2], c[1], c[0]])
    mag = qr**2 + qi**2
    return (nr * qr + ni * qi) / mag, (ni * qr - nr * qi) / mag


class FitProblem:
    """The weighted residuals of ``data`` (gear ratio ``n``; ``sample_time``: the hold in the
    model, ``None`` for continuous data) and their solver."""

    def __init__(
        self,
        data: FrequencyData,
        *,
        n: float,
        sample_time: float | None,
        delay_scale: float,
        friction_scale: float,
    ) -> None:
        self.data, self.n, self.sample_time = data, n, sample_time
        self.delay_scale, self.friction_scale = delay_scale, friction_scale
        self.has_friction = data.friction_gain is not None
        m = data.freq_Hz.size
        x = ca.MX.sym("x", len(VARIABLES))
        w = ca.MX.sym("w", 2 * m)  # the square roots of the weights
        r = self._residuals(x, w)
        J = ca.jacobian(r, x)
        self.residual = ca.Function("r", [x, w], [r])
        self.jacobian = ca.Function("J", [x, w], [J])
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", 0)
        hess = ca.Function("nlp_hess_l", [x, w, lam_f, lam_g], [ca.triu(lam_f * (J.T @ J))])
        nlp = {"x": x, "p": w, "f": 0.5 * ca.sumsqr(r)}
        self.solvers = {
            iterations: ca.nlpsol("fit", "ipopt", nlp, _options(hess, iterations))
            for iterations in (PROFILE_ITERATIONS, SEARCH_ITERATIONS, MAX_ITERATIONS)
        }

    def _residuals(self, x: Any, w: Any) -> Any:
        """The weighted residuals; the plant's response continuous or, sampled, the exact
        zero-order hold (:func:`_sampled`)."""
        J_M, B_M, J_L, B_L, K = (ca.exp(x[i]) for i in range(5))
        n2 = self.n**2
        JL, BL = J_L / n2, B_L / n2
        den1, den2 = K * (B_M + BL), J_M * K + B_M * BL + K * JL
        den3, den4 = J_M * BL + B_M * JL, J_M * JL
        omega = self.data.omega
        T = self.sample_time

        def plant(wv: FloatArray) -> tuple[Any, Any]:
            wd, w2 = ca.DM(wv), ca.DM(wv**2)
            nr, ni = K - JL * w2, BL * wd
            dr = den4 * ca.DM(wv**4) - den2 * w2
            di = den1 * wd - den3 * ca.DM(wv**3)
            mag = dr**2 + di**2
            return (nr * dr + ni * di) / mag, (ni * dr - nr * di) / mag

        if T is None:
            re, im = plant(omega)
        else:
            re, im = _sampled(J_M, B_M, JL, BL, K, T, omega)
        phi = ca.DM(omega) * (x[DELAY] * self.delay_scale)
        c, s = ca.cos(phi), ca.sin(phi)
        re, im = re * c + im * s, im * c - re * s
        inv = 1.0 / self.data.H
        ar, ai = ca.DM(inv.real), ca.DM(inv.imag)
        if self.data.friction_gain is not None:
            # the friction acts at the motor without the drive's delay: its term is the
            # torque's advanced by the delay, G e^(jωτ)
            g = self.data.friction_gain * inv
            gr, gi = ca.DM(g.real), ca.DM(g.imag)
            tc = x[FRICTION] * self.friction_scale
            ar, ai = ar - tc * (gr * c - gi * s), ai - tc * (gr * s + gi * c)
        if self.data.cubic_gain is not None:
            # the cube of the commanded torque, delayed with it
            g3 = self.data.cubic_gain * inv
            ar, ai = ar + x[CUBIC] * ca.DM(g3.real), ai + x[CUBIC] * ca.DM(g3.imag)
        rr, ri = re * ar - im * ai, re * ai + im * ar
        m = omega.size
        r_mag = 0.5 * ca.log(rr**2 + ri**2)
        r_phase = ca.atan2(ri, rr)
        return ca.vertcat(w[:m] * r_mag, w[m:] * r_phase)

    # -- conversions -----------------------------------------------------------------------

    def start(self, params: TwoInertiaParams, tau: float, friction: float = 0.0) -> FloatArray:
        z = [min(max(math.log(float(getattr(params, k))), -_LIMIT), _LIMIT) for k in FIT_KEYS]
        return np.array([*z, tau / self.delay_scale, friction / self.friction_scale, 0.0])

    def values(self, x: FloatArray) -> tuple[TwoInertiaParams, float, float]:
        """The plant, the delay (s) and the friction (N·m) of ``x``."""
        p = TwoInertiaParams(n=self.n, **{k: math.exp(x[i]) for i, k in enumerate(FIT_KEYS)})
        return p, float(x[DELAY] * self.delay_scale), float(x[FRICTION] * self.friction_scale)

    # -- evaluation and solving ------------------------------------------------------------

    @staticmethod
    def pack(weights: tuple[FloatArray, FloatArray]) -> FloatArray:
        return np.asarray(np.sqrt(np.concatenate([weights[0], weights[1]])), dtype=float)

    def residuals(self, x: FloatArray, weights: tuple[FloatArray, FloatArray]) -> FloatArray:
        return np.asarray(self.residual(x, self.pack(weights)), dtype=float).ravel()

    def cost(self, x: FloatArray, weights: tuple[FloatArray, FloatArray]) -> float:
        r = self.residuals(x, weights)
        value = 0.5 * float(r @ r)
        return value if math.isfinite(value) else math.inf

    def jacobian_at(self, x: FloatArray, weights: tuple[FloatArray, FloatArray]) -> FloatArray:
        return np.asarray(self.jacobian(x, self.pack(weights)), dtype=float)

    def bounds(
        self,
        x0: FloatArray,
        *,
        delay: tuple[float, float],
        fixed_friction: float | None,
        linear: bool = False,
    ) -> tuple[FloatArray, FloatArray]:
        """±:data:`_BOUND` around the reference ``x0`` for the plant, the dampings at least
        :data:`_DAMPING_FLOOR` of critical (of ``x0``'s plant: a damping that small shows in no
        data, and a bound keeps IPOPT from walking down a flat logarithm); ``delay`` (s) as
        given (equal ends: fixed); the friction free, or fixed at ``fixed_friction`` (always 0
        without a friction regressor); a log's cubic torque term in [−1, 1], or fixed at 0
        with ``linear``."""
        x0 = x0.copy()
        x0[:5] = np.clip(x0[:5], -_LIMIT + _BOUND, _LIMIT - _BOUND)
        lo, hi = x0 - _BOUND, x0 + _BOUND
        J_M, _, J_L, _, K = np.exp(x0[:5])
        n2 = self.n**2
        critical_M = 2 * math.sqrt(K * J_M)
        critical_L = 2 * n2 * math.sqrt(K * J_L / n2)
        lo[1] = max(math.log(_DAMPING_FLOOR * critical_M), -_LIMIT)
        lo[3] = max(math.log(_DAMPING_FLOOR * critical_L), -_LIMIT)
        hi[1], hi[3] = max(hi[1], lo[1] + 1.0), max(hi[3], lo[3] + 1.0)
        lo[DELAY], hi[DELAY] = delay[0] / self.delay_scale, delay[1] / self.delay_scale
        if self.data.cubic_gain is None or linear:
            lo[CUBIC] = hi[CUBIC] = 0.0
        else:
            lo[CUBIC], hi[CUBIC] = -1.0, 1.0
        if not self.has_friction:
            fixed_friction = 0.0
        if fixed_friction is None:
            lo[FRICTION], hi[FRICTION] = -math.inf, math.inf
        else:
            lo[FRICTION] = hi[FRICTION] = fixed_friction / self.friction_scale
        return lo, hi

    def polish(
        self,
        x: FloatArray,
        weights: tuple[FloatArray, FloatArray],
        free: list[int],
        bounds: tuple[FloatArray, FloatArray],
        steps: int = 3,
    ) -> FloatArray:
        """Up to ``steps`` Gauss–Newton steps over the ``free`` variables, each kept only if
        it stays within ``bounds`` and lowers the cost: IPOPT stops at a gradient of 1e-12,
        and on noise-free data a Gauss–Newton step from there reaches the rounding of the
        residuals."""
        cost = self.cost(x, weights)
        for _ in range(steps):
            r = self.residuals(x, weights)
            J = self.jacobian_at(x, weights)[:, free]
            step, *_ = np.linalg.lstsq(J, -r, rcond=None)
            trial = x.copy()
            trial[free] += step
            if np.any(trial < bounds[0]) or np.any(trial > bounds[1]):
                break
            new = self.cost(trial, weights)
            if not new < cost:
                break
            x, cost = trial, new
        return x

    def solve(
        self,
        x0: FloatArray,
        weights: tuple[FloatArray, FloatArray],
        bounds: tuple[FloatArray, FloatArray],
        iterations: int = MAX_ITERATIONS,
    ) -> Solution:
        """IPOPT on ``½‖r‖²`` from ``x0`` within ``bounds``, at most ``iterations``
        (:data:`PROFILE_ITERATIONS`, :data:`SEARCH_ITERATIONS` or :data:`MAX_ITERATIONS`)."""
        lo, hi = bounds
        start = np.clip(x0, lo, hi)
        solver = self.solvers[iterations]
        sol = solver(x0=start, lbx=lo, ubx=hi, p=self.pack(weights))
        stats = solver.stats()
        x = np.asarray(sol["x"], dtype=float).ravel()
        return Solution(
            x, self.cost(x, weights), str(stats.get("return_status", "unknown")),
            int(stats.get("iter_count", 0)),
        )  # fmt: skip
