"""Identification of a joint's two-inertia parameters from its frequency response.

Method (:func:`fit_frequency_response`):

1. **Delay search and start points** (:mod:`srcdob.optimise.fit_start`). With the delay
   unknown, every candidate delay from 0 to a bound read from the data's phase (steps of a
   quarter radian at the top frequency) gets a convex rational fit of the two-inertia
   structure to the data compensated for it, scored by the final criterion of step 2; the
   three best local minima of that profile are refined, and the best refinement wins. A
   given delay is used as it is.
2. **Refinement** (:mod:`srcdob.optimise.fit_problem`, casadi, IPOPT with a Gauss–Newton
   Hessian): weighted nonlinear least squares on ``ln|H_model/H|`` and ``arg(H_model/H)``
   over ``ln(J_M, B_M, J_L, B_L, K)``, the delay and, for a log, a Coulomb friction ``T_C``
   (the data's response for a friction is ``H/(1 − T_C G)``, :mod:`srcdob.spectral`); the
   model includes the zero-order hold of sampled data (:func:`srcdob.identify.model_response`;
   a log's sampling is its ``t`` column). Weights (:mod:`srcdob.optimise.fit_weights`):
   ``γ²/(1 − γ²)`` from the (equivalent) coherence when the data have it (after the first
   refinement with the model's ``|H|²`` in place of the data's, which the coherence holds
   and which would otherwise weigh the points the noise raised more), else one weight for
   the magnitude and one for the phase from the noise the data imply, then from the residuals'
   spread; a second pass without outliers.
3. **The delay profile**: the criterion minimised over the plant at each delay of the scan's
   grid (warm-started from its neighbour); a delay whose profile falls below the optimum is
   refined once more, so that the reported delay is the profile's lowest point.
4. **Uncertainty** (:mod:`srcdob.optimise.fit_summary`): the covariance ``s² (JᵀJ)⁻¹`` from
   the Jacobian of the weighted residuals and their variance, and the
   heteroscedasticity-consistent (sandwich) covariance; standard errors, the larger of the
   two, by the delta method; correlations. Parameters whose relative standard error exceeds
   :data:`POORLY_DETERMINED`, one the fit drives to a bound, and a resonance or
   anti-resonance outside the band give warnings naming the parameters.
5. **The self-check** (:mod:`srcdob.optimise.fit_check`, run by
   :mod:`srcdob.optimise.fit_summary`): residuals within the noise the data
   imply, no structure left, a held-out quarter reproduced, J_M, J_L, K determined, the solver
   converged, the delay inside its search range, and for a log without an excitation column
   no feedback. :attr:`FitResult.check` says what failed and what to try.

The result and its parts are the types of :mod:`srcdob.optimise.fit_result`, re-exported here.

Errors name the Python parameters (``n``, ``delay``, ``sample_time``, ``point_weight``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from srcdob import validate
from srcdob.errors import InputError
from srcdob.identify import FrequencyData
from srcdob.optimise.fit_check import data_noise
from srcdob.optimise.fit_problem import (
    CUBIC,
    DELAY,
    MAX_ITERATIONS,
    PROFILE_ITERATIONS,
    SEARCH_ITERATIONS,
    FitProblem,
    Solution,
)
from srcdob.optimise.fit_result import (
    Correlation,
    DelayProfile,
    FitResult,
    FitSettings,
    ParameterValues,
    ResidualStats,
    StartPoint,
    Weights,
)
from srcdob.optimise.fit_start import (
    asymptote_starts,
    basins,
    delay_bound,
    delay_scan,
    scan_one,
)
from srcdob.optimise.fit_summary import POORLY_DETERMINED, cubic_needed, summarise
from srcdob.optimise.fit_weights import (
    FitState,
    coherence_weight,
    find_outliers,
    model_coherence_weight,
    spread_weights,
)
from srcdob.plant import antiresonance, resonance, resonance_damping

__all__ = [
    "MAX_GEAR_RATIO",
    "MIN_GEAR_RATIO",
    "MODE_BINS",
    "POORLY_DETERMINED",
    "Correlation",
    "DelayProfile",
    "FitResult",
    "FitSettings",
    "ParameterValues",
    "ResidualStats",
    "StartPoint",
    "finer_segment",
    "fit_frequency_response",
]

FloatArray = NDArray[np.float64]

MAX_GEAR_RATIO = 1e6  # the model squares n; beyond this no gear is physical
MIN_GEAR_RATIO = 1e-3  # ... nor below this (a gear that speeds the load up a thousandfold)
_PROFILE_POINTS = 61  # at most this many delays in the reported profile
_SEARCH_POINTS = 400  # the delay search and the profile run on at most this many points
MODE_BINS = 8  # a mode narrower than this many bins of a log's estimate asks for longer segments


def _spread_indices(freq_Hz: FloatArray, count: int) -> NDArray[np.intp]:
    """At most ``count`` indices spread evenly in log-frequency (all of them when there are
    fewer): linear bins keep the low band, where the modes often are."""
    m = freq_Hz.size
    if m <= count:
        return np.arange(m)
    targets = np.geomspace(freq_Hz[0], freq_Hz[-1], count)
    idx = np.clip(np.searchsorted(freq_Hz, targets), 0, m - 1)
    return np.unique(np.concatenate([idx, [0, m - 1]])).astype(np.intp)


def _validated(
    data: FrequencyData, n: float, delay: float | None, sample_time: float | None
) -> tuple[float, float | None, float | None]:
    n = validate.within(
        "n", n, MIN_GEAR_RATIO, MAX_GEAR_RATIO,
        reason=f"must be a finite number in [{MIN_GEAR_RATIO:g}, {MAX_GEAR_RATIO:g}]",
    )  # fmt: skip
    if delay is not None:
        delay = validate.nonnegative("delay", delay, reason="must be a finite number >= 0 (s)")
        if delay > 1.0:
            raise InputError("delay", delay, "must be at most 1 s")
    T = sample_time if sample_time is not None else data.sample_time
    # a log's own sampling is its t column
    field = "sample_time" if sample_time is not None or data.kind != "log" else "t"
    if T is not None:
        T = validate.within(
            field, T, 1e-9, 0.1,
            reason="must be a finite number in [1e-09, 0.1] s (the sample times a study takes)",
        )  # fmt: skip
        if data.freq_Hz[-1] >= 0.5 / T:
            raise InputError(
                field, T, f"the data reach {data.freq_Hz[-1]:g} Hz, at or beyond "
                f"Nyquist {0.5 / T:g} Hz",
            )  # fmt: skip
    return n, delay, T


def fit_frequency_response(
    data: FrequencyData,
    n: float,
    *,
    delay: float | None = None,
    sample_time: float | None = None,
    settings: FitSettings | None = None,
    point_weight: FloatArray | None = None,
) -> FitResult:
    """Fit J_M, B_M, J_L, B_L, K (and the delay unless given; a log's Coulomb friction) to
    ``data`` with the gear ratio ``n`` known (see the module docstring). ``sample_time``: the
    data's sampling, for the hold (default: the data's own, a log's; ``None``: continuous);
    ``point_weight``: a factor in (0, 1] per point on top of the weights (a band
    down-weighted; such points take no part in the self-check)."""
    n, delay, T = _validated(data, n, delay, sample_time)
    coherence = coherence_weight(data)
    base = coherence if coherence is not None else np.ones(data.freq_Hz.size)
    factor = np.ones(data.freq_Hz.size)
    if point_weight is not None:
        factor = validate.array("point_weight", point_weight, shape=(data.freq_Hz.size,))
        if np.any((factor <= 0) | (factor > 1)):
            raise InputError("point_weight", float(np.min(factor)), "must be in (0, 1]")
        base = base * factor
        if coherence is not None:
            coherence = base
    if not np.any(base > 0):
        raise InputError("coherence", 0.0, f"zero at every point of {data.source}: no information")
    step = 3 if data.kind == "log" else 1
    noise = data_noise(data.H, None if coherence is None else base, step)
    bound = delay_bound(data, T) if delay is None else max(delay, 1e-12)
    w_top = float(data.omega[-1])
    delay_scale = T if T is not None else 0.1 * bound
    gain = data.friction_gain
    friction_scale = 1.0 / float(np.median(np.abs(gain))) if gain is not None else 1.0
    if not (math.isfinite(friction_scale) and friction_scale > 0):
        friction_scale = 1.0
    problem = FitProblem(
        data, n=n, sample_time=T, delay_scale=delay_scale, friction_scale=friction_scale
    )
    m = data.freq_Hz.size
    idx = _spread_indices(data.freq_Hz, _SEARCH_POINTS)
    sub = problem
    if idx.size < m:
        sub = FitProblem(
            data.subset(np.isin(np.arange(m), idx)), n=n, sample_time=T,
            delay_scale=delay_scale, friction_scale=friction_scale,
        )  # fmt: skip
    fit = FitState(data, problem, sub, idx, base, coherence, noise, step, delay, bound)
    first, best = _search(fit, n, T)
    x = best.x
    iterations = best.iterations
    if coherence is not None and not data.coherence_apart:  # the model's |H|², not the data's
        assert data.coherence is not None
        base = model_coherence_weight(problem, x, data.coherence) * factor
        fit.base = fit.coherence = coherence = base
    # once more without the outliers, with those weights or the spread of the residuals
    weights = (base, base) if coherence is not None else spread_weights(problem, x, base)
    outliers = find_outliers(problem, x, weights)
    keep = np.where(outliers, 0.0, base)
    weights = (keep, keep) if coherence is not None else spread_weights(problem, x, keep)
    best = problem.solve(x, weights, fit.bounds(x))
    x, iterations = best.x, iterations + best.iterations
    profile = None
    if delay is None:
        profile, better = _profile(fit, x, weights, w_top)
        if better is not None:
            again = problem.solve(better, weights, fit.bounds(better))
            if again.cost < best.cost:
                best, x = again, again.x
                iterations += again.iterations
                profile, _ = _profile(fit, x, weights, w_top)
    result = summarise(
        fit, best, weights, first=first, profile=profile, iterations=iterations,
        settings=settings or FitSettings(), factor=factor,
    )  # fmt: skip
    error = result.standard_error.cubic
    if result.cubic is None or error is None or cubic_needed(result):
        return result
    # a cubic torque term the data do not show: the plant fitted again without it
    fit.cubic_free = (result.cubic, error)  # from here on, fit.bounds fix the term at 0
    linear = _linear_refit(fit, best, weights)
    if delay is None:  # the criterion against the delay, of the model reported
        profile, _ = _profile(fit, linear.x, weights, w_top)
    return summarise(
        fit, linear, weights, first=first, profile=profile,
        iterations=iterations + linear.iterations, settings=settings or FitSettings(),
        factor=factor,
    )  # fmt: skip


def _linear_refit(fit: FitState, best: Solution, weights: Weights) -> Solution:
    """The fit again from ``best`` with a log's cubic torque term fixed at 0 (``fit.linear``)."""
    x0 = best.x.copy()
    x0[CUBIC] = 0.0
    return fit.problem.solve(x0, weights, fit.bounds(x0))


def _search(fit: FitState, n: float, T: float | None) -> tuple[StartPoint, Solution]:
    """The start points (the delay scan's best basins, or the given delay, and the shape's
    guesses), each refined on the subset; the best one refined on all points."""
    weights = fit.on_sub(fit.search_weights())
    data = fit.sub.data
    if fit.delay is not None:
        candidates = [scan_one(data, n, weights, fit.delay, T)]
    else:
        candidates = basins(delay_scan(data, n, weights, T, fit.bound))
        if not candidates:
            candidates = [scan_one(data, n, weights, 0.0, T)]
    starts = [StartPoint(c.plant, c.delay, "rational fit") for c in candidates if c.plant]
    starts += [StartPoint(p, candidates[0].delay, "asymptotes") for p in asymptote_starts(data, n)]
    best: tuple[Solution, StartPoint] | None = None
    for start in starts:
        x0 = fit.sub.start(start.plant, start.delay)
        sol = fit.sub.solve(x0, weights, fit.bounds(x0), SEARCH_ITERATIONS)
        if best is None or sol.cost < best[0].cost:
            best = (sol, start)
    assert best is not None  # at least the shape's starts
    fit.reference = fit.sub.start(best[1].plant, best[1].delay)
    x = best[0].x
    sol = fit.problem.solve(x, fit.search_weights(), fit.bounds(x), MAX_ITERATIONS)
    return best[1], Solution(sol.x, sol.cost, sol.status, sol.iterations + best[0].iterations)


def _profile(
    fit: FitState, x: FloatArray, weights: Weights, w_top: float
) -> tuple[DelayProfile, FloatArray | None]:
    """The criterion at each delay of a grid over ``[0, bound]`` (the delay fixed, the plant
    refitted on the subset, warm-started outward from the optimum; scaled to all points), and
    the variables of a grid point below the optimum (``None``: none)."""
    problem = fit.sub
    sub_weights = fit.on_sub(weights)
    count = min(max(math.ceil(fit.bound * w_top / 0.25), 8) + 1, _PROFILE_POINTS)
    grid = np.linspace(0.0, fit.bound, count)
    values = np.full(count, math.inf)
    tau_opt = x[DELAY] * problem.delay_scale
    centre = int(np.argmin(np.abs(grid - tau_opt)))
    xs: list[FloatArray | None] = [None] * count
    for order in (range(centre, count), range(centre - 1, -1, -1)):
        warm = x.copy()
        for i in order:
            trial = warm.copy()
            trial[DELAY] = grid[i] / problem.delay_scale
            bounds = fit.bounds(trial, (grid[i], grid[i]))
            sol = problem.solve(trial, sub_weights, bounds, PROFILE_ITERATIONS)
            values[i] = sol.cost
            xs[i] = sol.x
            if math.isfinite(sol.cost):
                warm = sol.x
    current = problem.cost(x, sub_weights)
    i_min = int(np.argmin(values))
    better = None
    if values[i_min] < current * (1 - 1e-6) - 1e-300:
        better = xs[i_min]
    scale = fit.data.freq_Hz.size / fit.idx.size
    # with the optimum itself among the points (the grid's neighbours bracket it)
    at = int(np.searchsorted(grid, tau_opt))
    delays = np.insert(grid, at, tau_opt)
    criteria = np.insert(values, at, current) * scale
    return DelayProfile(delays, criteria, fit.bound), better


def finer_segment(result: FitResult, samples: int, segment: int) -> int | None:
    """A longer Welch segment for a log whose fitted modes are narrow for its bins: the
    Hann window smooths a peak over a few bins and the fit then reads the smoothing as
    damping (B_L 5 % high, 3–5 standard errors, on a 20 Hz mode with 0.6 Hz bins). When the
    half-power bandwidth of the resonance or the anti-resonance spans fewer than
    :data:`MODE_BINS` bins of ``segment`` samples, a quarter of the log's ``samples`` (seven
    half-overlapping averages), if that is longer; else ``None``."""
    p, T = result.estimate, result.sample_time
    if T is None:
        return None
    f_r = resonance(p) / (2 * math.pi)
    f_a = antiresonance(p) / (2 * math.pi)
    JL = p.J_L / p.n**2
    zeta_a = (p.B_L / p.n**2) / (2 * math.sqrt(p.K * JL))
    width = min(2 * resonance_damping(p) * f_r, 2 * zeta_a * f_a)
    longer = samples // 4
    if width * segment * T >= MODE_BINS or longer <= segment:
        return None
    return longer
