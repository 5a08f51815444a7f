"""Identification of a joint's two-inertia parameters from its frequency response.

Method (:func:`fit_frequency_response`):

1. **Convex first fit** (cvxpy). The rational model ``P = N(s̃)/(s̃ D(s̃))``, ``s̃ = s/ω₀``,
   ``N = 1 + a1 s̃ + a2 s̃²``, ``D = d0 + d1 s̃ + d2 s̃² + d3 s̃³`` (the two-inertia structure:
   a free integrator, two zeros, relative degree two, normalised by the stiffness) is fitted
   by Sanathanan–Koerner iterations: each minimises the linearised error
   ``Σ w |H s̃ D − N|² / |N_prev|²`` (a relative error, like the log fit that follows) over
   coefficients constrained non-negative — the signs every physical two-inertia plant has.
   The physical parameters follow from the coefficients
   (:func:`srcdob.identify.physical_from_coefficients`). When the delay is not given, the
   slope of the remaining phase gives it, the data are compensated and the fit repeated.
2. **Refinement** (casadi, IPOPT): weighted nonlinear least squares on ``ln|H_model/H|`` and
   ``arg(H_model/H)`` over ``z = ln(J_M, B_M, J_L, B_L, K)`` (positive by construction) and the
   delay ``τ ≥ 0`` (estimated, or fixed when given); the model includes the zero-order hold
   of sampled data (:func:`srcdob.identify.model_response`). Weights: ``γ²/(1 − γ²)`` from
   the coherence when the data have it, else one weight for the magnitude and one for the
   phase from the spread of the residuals of the previous step (the fit is then repeated with
   the residuals' own spread).
3. **Uncertainty**: the covariance ``s² (JᵀJ)⁻¹`` of ``z`` from the Jacobian ``J`` of the
   weighted residuals at the optimum and their variance ``s²``; standard errors of the
   parameters by the delta method (``SE = value · SE(ln value)``); correlations. A parameter
   whose relative standard error exceeds :data:`POORLY_DETERMINED`, one the fit drives to a
   bound, and a resonance or anti-resonance outside the data's band give warnings that name
   the parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from srcdob import validate
from srcdob.errors import InputError
from srcdob.identify import (
    ALIAS_TERMS,
    FIT_KEYS,
    FrequencyData,
    model_response,
    physical_from_coefficients,
)
from srcdob.params import TwoInertiaParams
from srcdob.plant import antiresonance, resonance

__all__ = [
    "POORLY_DETERMINED",
    "FitProblem",
    "FitResult",
    "first_fit",
    "fit_frequency_response",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

POORLY_DETERMINED = 0.3  # relative standard error above which a parameter counts as undetermined
_SK_ITERATIONS = 12
_DELAY_GRID = 9
_BOUND = 25.0  # the refinement keeps ln(parameter) within ±25 of its first-fit value
_MAX_WEIGHT = 100.0  # γ²/(1 − γ²) at most (γ² = 0.99): an estimated coherence near one says little
_SIGMA_FLOOR = 1e-7  # ln-magnitude / radian spread below which data count as noise-free
_OUTLIER = 6.0  # robust standard deviations beyond which a point is left out of the second pass
_OUTLIER_FLOOR = 0.05  # ... and its own error exceeds this (ln or rad: 0.43 dB, 2.9°)


@dataclass(frozen=True)
class FitResult:
    """What :func:`fit_frequency_response` found.

    ``estimate``: the fitted plant (``n`` as given); ``standard_error``: per fitted key (and
    ``"delay"`` when estimated), in the parameter's unit; ``correlation``: the correlation
    matrix over ``names``; ``delay``: the fitted (or given) delay in s; ``first``: the convex
    first fit's parameters; ``residuals``: statistics of the final residuals; ``settings``:
    the options used; ``warnings``: the parameters the data do not determine, and why;
    ``freq_Hz``, ``H``: the data fitted; ``weights``: per point, for magnitude and phase (zero:
    left out); ``extra``: the refinement's start point ``z`` and delay scale.
    """

    estimate: TwoInertiaParams
    standard_error: dict[str, float]
    correlation: list[list[float]]
    names: tuple[str, ...]
    delay: float
    delay_estimated: bool
    sample_time: float | None
    first: dict[str, float]
    residuals: dict[str, Any]
    settings: dict[str, Any]
    warnings: tuple[str, ...]
    freq_Hz: FloatArray
    H: ComplexArray
    weights: tuple[FloatArray, FloatArray]
    iterations: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def model(self, freq_Hz: FloatArray | None = None) -> ComplexArray:
        """The fitted model's response at ``freq_Hz`` (default: the data's frequencies)."""
        f = self.freq_Hz if freq_Hz is None else freq_Hz
        return model_response(self.estimate, 2 * np.pi * f, self.delay, self.sample_time)

    def relative_error(self, key: str) -> float:
        return self.standard_error[key] / float(getattr(self.estimate, key))


# ---------------------------------------------------------------------------------------------
# 1. the convex first fit


def _sk_fit(
    omega: FloatArray, H: ComplexArray, weight: FloatArray, omega0: float,
    iterations: int = _SK_ITERATIONS,
) -> tuple[FloatArray, FloatArray] | None:  # fmt: skip
    """Sanathanan–Koerner iterations with cvxpy: ``(a, d)`` of the scaled rational model."""
    import cvxpy

    cp: Any = cvxpy  # untyped in parts (sum_squares, solve)
    s = 1j * omega / omega0
    # the columns of the linearised error H s D − N for x = (a1, a2, d0, d1, d2, d3); b = 1
    cols = np.stack([-s, -(s**2), H * s, H * s**2, H * s**3, H * s**4], axis=1)
    sqrt_w = np.sqrt(weight)
    x_var = cp.Variable(6, nonneg=True)
    R_par = cp.Parameter((6, 6))
    q_par = cp.Parameter(6)
    problem = cp.Problem(cp.Minimize(cp.sum_squares(R_par @ x_var - q_par)))
    n_prev = 1.0 + np.abs(s) ** 2  # the first weighting: a zero pair at ω₀, undamped
    x = None
    for _ in range(iterations):
        c = sqrt_w / np.abs(n_prev)
        A = cols * c[:, None]
        A_real = np.concatenate([A.real, A.imag])
        b_real = np.concatenate([c, np.zeros_like(c)])
        scale = np.linalg.norm(A_real, axis=0)
        scale[scale == 0] = 1.0
        Q, R = np.linalg.qr(A_real / scale)
        R_par.value, q_par.value = R, Q.T @ b_real
        try:
            problem.solve(solver=cp.CLARABEL)
        except cp.SolverError:
            return None
        if x_var.value is None:
            return None
        x_new = np.asarray(x_var.value, dtype=float) / scale
        n_new = 1.0 + x_new[0] * s + x_new[1] * s**2
        if np.any(np.abs(n_new) == 0):
            return None
        done = (
            x is not None and np.max(np.abs(x_new - x) / np.maximum(np.abs(x_new), 1e-300)) < 1e-9
        )
        x, n_prev = x_new, n_new
        if done:
            break
    if x is None:
        return None
    return x[:2], x[2:]


def _score(
    p: TwoInertiaParams, data: FrequencyData, weight: FloatArray, tau: float,
    sample_time: float | None,
) -> float:  # fmt: skip
    """The weighted sum of squared log-magnitude and phase errors (the refinement's measure)."""
    ratio = model_response(p, data.omega, tau, sample_time) / data.H
    return float(np.sum(weight * (np.log(np.abs(ratio)) ** 2 + np.angle(ratio) ** 2)))


def _physical(
    data: FrequencyData, n: float, weight: FloatArray, *, tau: float,
    sample_time: float | None, omega0: float, iterations: int = _SK_ITERATIONS,
) -> dict[str, float] | None:  # fmt: skip
    """The rational fit to the data compensated for ``tau`` (and half a sample for the hold)."""
    hold = 0.0 if sample_time is None else sample_time / 2
    compensated = data.H * np.exp(1j * data.omega * (tau + hold))
    coeffs = _sk_fit(data.omega, compensated, weight, omega0, iterations)
    return None if coeffs is None else physical_from_coefficients(*coeffs, n, omega0)


def first_fit(
    data: FrequencyData,
    *,
    n: float,
    weight: FloatArray,
    delay: float | None,
    sample_time: float | None,
) -> tuple[dict[str, float], float]:
    """The convex first fit: physical parameters and the delay (given, or searched).

    The data are compensated for the delay (and half a sample for the hold) before the
    rational fit. With the delay unknown, rational fits for :data:`_DELAY_GRID` delays from 0
    to ``1/(2 f_max)`` (half a turn of phase at the top frequency) are scored by the
    refinement's measure, and the best one's neighbourhood is searched once more on a grid
    eight times finer."""
    omega = data.omega
    omega0 = float(np.sqrt(omega[0] * omega[-1]))
    found: dict[str, float] | None = None
    tau = 0.0 if delay is None else delay
    if delay is None:
        tau_max = 0.5 / float(data.freq_Hz[-1])
        best = (math.inf, 0.0)
        step = tau_max / (_DELAY_GRID - 1)
        candidates = list(np.linspace(0.0, tau_max, _DELAY_GRID))
        for _round in range(2):
            for cand in candidates:
                est = _physical(
                    data, n, weight, tau=float(cand), sample_time=sample_time, omega0=omega0,
                    iterations=4,
                )  # fmt: skip
                if est is None:
                    continue
                score = _score(TwoInertiaParams(n=n, **est), data, weight, cand, sample_time)
                best = min(best, (score, float(cand)))
            centre, step = best[1], step / 8
            candidates = [max(centre + k * step, 0.0) for k in range(-7, 8) if k != 0]
        tau = best[1]
    found = _physical(data, n, weight, tau=tau, sample_time=sample_time, omega0=omega0)
    if found is None:
        raise InputError(
            "data",
            data.source,
            f"no two-inertia resonance found in {data.freq_Hz[0]:g}–{data.freq_Hz[-1]:g} Hz "
            "(the rational first fit has no positive inertia or stiffness); the band must "
            "contain the resonance and the anti-resonance",
        )
    return found, tau


# ---------------------------------------------------------------------------------------------
# 2. the refinement


class FitProblem:
    """The weighted least-squares problem in casadi: residuals ``r(z)`` of the log-magnitude
    and phase, with ``z = (ln J_M, ln B_M, ln J_L, ln B_L, ln K[, τ/τ_s])``."""

    def __init__(
        self,
        data: FrequencyData,
        *,
        n: float,
        weights: tuple[FloatArray, FloatArray],
        sample_time: float | None,
        delay: float | None,
        delay_scale: float,
    ) -> None:
        self.data, self.n, self.sample_time = data, n, sample_time
        self.fixed_delay, self.delay_scale = delay, delay_scale
        self.weights = weights
        self.estimate_delay = delay is None
        size = 6 if self.estimate_delay else 5
        z = ca.MX.sym("z", size)
        self.z = z
        self.residual = ca.Function("r", [z], [self._residuals(z)])
        self.jacobian = ca.Function("J", [z], [ca.jacobian(self._residuals(z), z)])

    def tau(self, z: Any) -> Any:
        return z[5] * self.delay_scale if self.estimate_delay else float(self.fixed_delay or 0.0)

    def _residuals(self, z: Any) -> Any:
        J_M, B_M, J_L, B_L, K = (ca.exp(z[i]) for i in range(5))
        n2 = self.n**2
        JL, BL = J_L / n2, B_L / n2
        den1, den2 = K * (B_M + BL), J_M * K + B_M * BL + K * JL
        den3, den4 = J_M * BL + B_M * JL, J_M * JL
        omega = self.data.omega
        T = self.sample_time

        def plant(w: FloatArray) -> tuple[Any, Any]:
            wd = ca.DM(w)
            w2 = ca.DM(w**2)
            nr, ni = K - JL * w2, BL * wd
            dr = den4 * ca.DM(w**4) - den2 * w2
            di = den1 * wd - den3 * ca.DM(w**3)
            mag = dr**2 + di**2
            return (nr * dr + ni * di) / mag, (ni * dr - nr * di) / mag

        if T is None:
            re, im = plant(omega)
        else:
            ws = 2 * np.pi / T
            re, im = 0, 0
            for k in range(-ALIAS_TERMS, ALIAS_TERMS + 1):
                wk = omega + k * ws
                pr, pi = plant(wk)
                re, im = re + pr / ca.DM(wk), im + pi / ca.DM(wk)
            # times (1 − e^(−jωT))/(jT) = (sin ωT − j(1 − cos ωT))/T
            hr, hi = np.sin(omega * T) / T, -(1 - np.cos(omega * T)) / T
            re, im = re * ca.DM(hr) - im * ca.DM(hi), re * ca.DM(hi) + im * ca.DM(hr)
        phi = ca.DM(omega) * self.tau(z)
        c, s = ca.cos(phi), ca.sin(phi)
        re, im = re * c + im * s, im * c - re * s
        inv = 1.0 / self.data.H
        gr, gi = ca.DM(inv.real), ca.DM(inv.imag)
        rr, ri = re * gr - im * gi, re * gi + im * gr
        r_mag = 0.5 * ca.log(rr**2 + ri**2)
        r_phase = ca.atan2(ri, rr)
        wm, wp = (ca.DM(np.sqrt(w)) for w in self.weights)
        return ca.vertcat(wm * r_mag, wp * r_phase)

    def start(self, params: dict[str, float], tau: float) -> FloatArray:
        z = [math.log(params[k]) for k in FIT_KEYS]
        if self.estimate_delay:
            z.append(tau / self.delay_scale)
        return np.array(z)

    def values(self, z: FloatArray) -> tuple[TwoInertiaParams, float]:
        p = TwoInertiaParams(n=self.n, **{k: math.exp(z[i]) for i, k in enumerate(FIT_KEYS)})
        tau = (
            float(z[5] * self.delay_scale) if self.estimate_delay else float(self.fixed_delay or 0)
        )
        return p, tau

    def residuals(self, z: FloatArray) -> FloatArray:
        return np.asarray(self.residual(z), dtype=float).ravel()

    def bounds(self, z0: FloatArray, tau_max: float) -> tuple[FloatArray, FloatArray]:
        lo, hi = z0 - _BOUND, z0 + _BOUND
        if self.estimate_delay:
            # no bound at zero: a solution on a bound is slow for the interior-point method,
            # and a delay of about zero (continuous data) must come out as such
            lo[5], hi[5] = -tau_max / self.delay_scale, tau_max / self.delay_scale
        return lo, hi

    def solve(self, z0: FloatArray, tau_max: float) -> tuple[FloatArray, int]:
        """IPOPT on ``½‖r‖²`` from ``z0`` (exact Hessian by casadi)."""
        r = self._residuals(self.z)
        nlp = {"x": self.z, "f": 0.5 * ca.sumsqr(r)}
        opts: dict[str, Any] = {
            "ipopt.print_level": 0,
            "print_time": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": 200,
            "ipopt.tol": 1e-12,
            "ipopt.acceptable_tol": 1e-9,
        }
        solver = ca.nlpsol("fit", "ipopt", nlp, opts)
        lo, hi = self.bounds(z0, tau_max)
        sol = solver(x0=z0, lbx=lo, ubx=hi)
        iterations = int(solver.stats().get("iter_count", 0))
        return np.asarray(sol["x"], dtype=float).ravel(), iterations


def _coherence_weight(data: FrequencyData) -> FloatArray | None:
    if data.coherence is None:
        return None
    g = np.clip(data.coherence, 0.0, 1.0)
    w = np.minimum(g / np.maximum(1.0 - g, 1e-300), _MAX_WEIGHT)
    return np.asarray(w / max(float(np.mean(w)), 1e-300), dtype=float)


def _spread_weights(
    p: TwoInertiaParams, tau: float, data: FrequencyData, sample_time: float | None,
    base: FloatArray,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """One weight for the magnitude and one for the phase: the inverse residual variances."""
    ratio = model_response(p, data.omega, tau, sample_time) / data.H
    used = base > 0
    sm = max(float(np.sqrt(np.mean(np.log(np.abs(ratio[used])) ** 2))), _SIGMA_FLOOR)
    sp = max(float(np.sqrt(np.mean(np.angle(ratio[used]) ** 2))), _SIGMA_FLOOR)
    # normalised so that the larger weight is about one: the objective is then on the scale of
    # the residuals themselves (noise-free data give a tiny one, and IPOPT's tolerance holds)
    top = max(1 / sm**2, 1 / sp**2)
    return base / (sm**2 * top), base / (sp**2 * top)


def _outliers(problem: FitProblem, z: FloatArray) -> NDArray[np.bool_]:
    """Points whose weighted residual (magnitude or phase) exceeds :data:`_OUTLIER` robust
    standard deviations (1.4826 × the median absolute residual) and whose own error exceeds
    :data:`_OUTLIER_FLOOR` (so that noise-free data have none); none when more than a fifth
    of the points would be."""
    r = problem.residuals(z)
    m = r.size // 2
    flagged = np.zeros(m, dtype=bool)
    for part, w in zip((r[:m], r[m:]), problem.weights, strict=True):
        used = w > 0
        sigma = 1.4826 * float(np.median(np.abs(part[used]))) if used.any() else 0.0
        raw = np.abs(part) / np.sqrt(np.maximum(w, 1e-300))
        flagged |= used & (np.abs(part) > _OUTLIER * sigma) & (raw > _OUTLIER_FLOOR)
    if flagged.sum() > m / 5:
        return np.zeros(m, dtype=bool)
    return flagged


# ---------------------------------------------------------------------------------------------
# 3. the whole fit


def fit_frequency_response(
    data: FrequencyData,
    n: float,
    *,
    delay: float | None = None,
    sample_time: float | None = None,
    settings: dict[str, Any] | None = None,
    point_weight: FloatArray | None = None,
) -> FitResult:
    """Fit J_M, B_M, J_L, B_L, K (and the delay unless given) to ``data`` with the gear ratio
    ``n`` known (see the module docstring). ``sample_time``: the data's sampling, for the
    hold (default: the data's own, e.g. a log's; ``None``: continuous data);
    ``point_weight``: a factor in (0, 1] per point on top of the weights (a band
    down-weighted)."""
    n = validate.positive("--gear-ratio", n, reason="must be a finite number > 0")
    if delay is not None:
        delay = validate.nonnegative("--delay", delay, reason="must be a finite number >= 0 (s)")
    T = sample_time if sample_time is not None else data.sample_time
    if T is not None:
        T = validate.positive("--sample-time", T, reason="must be a finite number > 0 (s)")
        if data.freq_Hz[-1] >= 0.5 / T:
            raise InputError(
                "--sample-time", T, f"the data reach {data.freq_Hz[-1]:g} Hz, beyond Nyquist "
                f"{0.5 / T:g} Hz",
            )  # fmt: skip
    coherence_weight = _coherence_weight(data)
    base = coherence_weight if coherence_weight is not None else np.ones(data.freq_Hz.size)
    if point_weight is not None:
        factor = validate.array("point_weight", point_weight, shape=(data.freq_Hz.size,))
        if np.any((factor <= 0) | (factor > 1)):
            raise InputError("point_weight", float(np.min(factor)), "must be in (0, 1]")
        base = base * factor
        if coherence_weight is not None:
            coherence_weight = base
    first, tau0 = first_fit(data, n=n, weight=base, delay=delay, sample_time=T)
    p0 = TwoInertiaParams(n=n, **first)
    tau_max = 0.5 / float(data.freq_Hz[-1])
    delay_scale = T if T is not None else 0.1 * tau_max
    tau0 = min(tau0, tau_max)

    def weights_for(
        p: TwoInertiaParams, tau: float, keep: NDArray[np.bool_] | None = None
    ) -> tuple[FloatArray, FloatArray]:
        used = base if keep is None else np.where(keep, base, 0.0)
        if coherence_weight is not None:
            return used, used
        return _spread_weights(p, tau, data, T, used)

    weights = weights_for(p0, tau0)
    problem = FitProblem(
        data, n=n, weights=weights, sample_time=T, delay=delay, delay_scale=delay_scale
    )
    z_first = problem.start(first, tau0)
    z, iterations = problem.solve(z_first, tau_max)
    outliers = _outliers(problem, z)
    if outliers.any() or coherence_weight is None:
        # once more without the outliers, and with the spread of the refined residuals
        p1, tau1 = problem.values(z)
        weights = weights_for(p1, tau1, ~outliers)
        problem = FitProblem(
            data, n=n, weights=weights, sample_time=T, delay=delay, delay_scale=delay_scale
        )
        z, more = problem.solve(z, tau_max)
        iterations += more
    return _result(
        problem, z, z_first=z_first, first=first, iterations=iterations, settings=settings or {}
    )


def _result(
    problem: FitProblem,
    z: FloatArray,
    *,
    z_first: FloatArray,
    first: dict[str, float],
    iterations: int,
    settings: dict[str, Any],
) -> FitResult:
    data, T, delay = problem.data, problem.sample_time, problem.fixed_delay
    p, tau = problem.values(z)
    r = problem.residuals(z)
    J = np.asarray(problem.jacobian(z), dtype=float)
    m, k = int(np.count_nonzero(r)), z.size
    dof = max(m - k, 1)
    s2 = float(r @ r) / dof
    lo, hi = problem.bounds(z_first, 0.5 / float(data.freq_Hz[-1]))
    at_bound = [i for i in range(k) if min(z[i] - lo[i], hi[i] - z[i]) < 1e-6]
    names = FIT_KEYS + (("delay",) if problem.estimate_delay else ())
    JtJ = J.T @ J
    scale = np.sqrt(np.maximum(np.diag(JtJ), 1e-300))
    normalised = JtJ / np.outer(scale, scale)
    cov = s2 * np.linalg.pinv(normalised, rcond=1e-13, hermitian=True) / np.outer(scale, scale)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    corr = cov / np.outer(np.maximum(sd, 1e-300), np.maximum(sd, 1e-300))
    se: dict[str, float] = {}
    for i, key in enumerate(FIT_KEYS):
        se[key] = float(getattr(p, key)) * float(sd[i])
    if problem.estimate_delay:
        se["delay"] = float(sd[5] * problem.delay_scale)
    used = (problem.weights[0] > 0) | (problem.weights[1] > 0)
    ratio = model_response(p, data.omega[used], tau, T) / data.H[used]
    mag_db = 20 * np.log10(np.abs(ratio))
    phase_deg = np.rad2deg(np.angle(ratio))
    residuals: dict[str, Any] = {
        "points": int(used.sum()),
        "outliers": int((~used).sum()),
        "outlier_freq_Hz": [float(f) for f in data.freq_Hz[~used]],
        "parameters": int(k),
        "rms_mag_dB": float(np.sqrt(np.mean(mag_db**2))),
        "rms_phase_deg": float(np.sqrt(np.mean(phase_deg**2))),
        "max_abs_mag_dB": float(np.max(np.abs(mag_db))),
        "max_abs_phase_deg": float(np.max(np.abs(phase_deg))),
        "weighted_rss": float(r @ r),
        "residual_variance": s2,
        "degrees_of_freedom": int(dof),
    }
    notes = _warnings(p, se, data, [names[i] for i in at_bound])
    if not used.all():
        notes.append(
            f"{int((~used).sum())} of {used.size} points left out as outliers (residual beyond "
            f"{_OUTLIER:g} robust standard deviations), {_ranges(data.freq_Hz[~used])} Hz"
        )
    return FitResult(
        estimate=p,
        standard_error=se,
        correlation=[[float(c) for c in row] for row in corr],
        names=names,
        delay=tau,
        delay_estimated=delay is None,
        sample_time=T,
        first=first,
        residuals=residuals,
        settings=settings,
        warnings=tuple(notes),
        freq_Hz=data.freq_Hz,
        H=data.H,
        weights=problem.weights,
        iterations=iterations,
        extra={"start": [float(x) for x in z_first], "delay_scale": problem.delay_scale},
    )


def _ranges(freqs: FloatArray) -> str:
    """The frequencies (sorted), or their count and span when there are more than three."""
    if freqs.size > 3:
        return f"{freqs.size} points in {freqs[0]:.4g}–{freqs[-1]:.4g}"
    return ", ".join(f"{f:.4g}" for f in freqs)


def _warnings(
    p: TwoInertiaParams, se: dict[str, float], data: FrequencyData, at_bound: list[str]
) -> list[str]:
    notes = []
    f_lo, f_hi = float(data.freq_Hz[0]), float(data.freq_Hz[-1])
    f_a, f_r = antiresonance(p) / (2 * np.pi), resonance(p) / (2 * np.pi)
    if not f_lo <= f_a <= f_hi:
        notes.append(
            f"no anti-resonance in the band {f_lo:g}–{f_hi:g} Hz (the fit puts it at "
            f"{f_a:.4g} Hz): the data do not determine J_L, B_L and K"
        )
    if not f_lo <= f_r <= f_hi:
        notes.append(
            f"no resonance in the band {f_lo:g}–{f_hi:g} Hz (the fit puts it at {f_r:.4g} Hz):"
            " the data do not determine J_M and K"
        )
    for key in at_bound:
        notes.append(f"{key} is not determined by the data (the fit drives it to a bound)")
    for key in FIT_KEYS:
        if key in at_bound:
            continue
        rel = se[key] / float(getattr(p, key))
        if not rel <= POORLY_DETERMINED:
            notes.append(
                f"{key} is not determined by the data: standard error {100 * rel:.3g} % of "
                "the estimate"
            )
    return notes
