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
   a log's sampling is its ``t`` column). Weights: ``γ²/(1 − γ²)`` from the (equivalent)
   coherence when the data have it, else one weight for the magnitude and one for the phase
   from the noise the data imply, then from the residuals' spread; a second pass without
   outliers.
3. **The delay profile**: the criterion minimised over the plant at each delay of the scan's
   grid (warm-started from its neighbour); a delay whose profile falls below the optimum is
   refined once more, so that the reported delay is the profile's lowest point.
4. **Uncertainty**: the covariance ``s² (JᵀJ)⁻¹`` from the Jacobian of the weighted residuals
   and their variance, and the heteroscedasticity-consistent (sandwich) covariance; standard
   errors, the larger of the two, by the delta method; correlations. Parameters whose
   relative standard error exceeds :data:`POORLY_DETERMINED`, one the fit drives to a bound,
   and a resonance or anti-resonance outside the band give warnings naming the parameters.
5. **The self-check** (:mod:`srcdob.optimise.fit_check`): residuals within the noise the data
   imply, no structure left, a held-out quarter reproduced, J_M, J_L, K determined, the solver
   converged, the delay inside its search range, and for a log without an excitation column
   no feedback. :attr:`FitResult.check` says what failed and what to try.

Errors name the Python parameters (``n``, ``delay``, ``sample_time``, ``point_weight``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from srcdob import validate
from srcdob.errors import InputError
from srcdob.identify import FIT_KEYS, FrequencyData, model_response
from srcdob.optimise.fit_check import (
    RATIO_LIMIT,
    RUNS_Z,
    TOLERANCE_DB,
    TOLERANCE_DEG,
    TOLERANCE_LN,
    TOLERANCE_RAD,
    CheckOutcome,
    SelfCheck,
    data_noise,
    local_noise,
    rms,
    runs_z,
)
from srcdob.optimise.fit_problem import (
    CUBIC,
    DELAY,
    FRICTION,
    MAX_ITERATIONS,
    PROFILE_ITERATIONS,
    SEARCH_ITERATIONS,
    VARIABLES,
    FitProblem,
    Solution,
)
from srcdob.optimise.fit_start import (
    asymptote_starts,
    basins,
    delay_bound,
    delay_scan,
    scan_one,
)
from srcdob.params import TwoInertiaParams
from srcdob.plant import antiresonance, resonance, resonance_damping
from srcdob.spectral import FEEDBACK_DB, FEEDBACK_DEG, FeedbackTest, feedback_test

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
ComplexArray = NDArray[np.complex128]
Weights = tuple[FloatArray, FloatArray]

POORLY_DETERMINED = 0.3  # relative standard error above which a parameter counts as undetermined
MAX_GEAR_RATIO = 1e6  # the model squares n; beyond this no gear is physical
MIN_GEAR_RATIO = 1e-3  # ... nor below this (a gear that speeds the load up a thousandfold)
_MAX_WEIGHT = 100.0  # γ²/(1 − γ²) at most (γ² = 0.99): an estimated coherence near one says little
_SIGMA_FLOOR = 1e-7  # ln-magnitude / radian spread below which data count as noise-free
_OUTLIER = 6.0  # robust standard deviations beyond which a point is left out of the second pass
_OUTLIER_FLOOR = 0.05  # ... and its own error exceeds this (ln or rad: 0.43 dB, 2.9°)
_PROFILE_POINTS = 61  # at most this many delays in the reported profile
_HELD_OUT = 4  # every fourth point is held out by the self-check
_SEARCH_POINTS = 400  # the delay search and the profile run on at most this many points
MODE_BINS = 8  # a mode narrower than this many bins of a log's estimate asks for longer segments
LINEAR_LIMIT = 0.01  # a cubic distortion term beyond 0.01 (and 3 SE): the torque is not linear
NOISY_DB = 3.0  # data whose noise exceeds 3 dB or 20° at the median determine nothing
NOISY_DEG = 20.0


# ---------------------------------------------------------------------------------------------
# the result


@dataclass(frozen=True)
class ParameterValues:
    """A value per fitted quantity (SI units; ``delay`` in s, ``friction`` in N·m and the
    dimensionless ``cubic`` torque term, ``None`` when not estimated)."""

    J_M: float
    B_M: float
    J_L: float
    B_L: float
    K: float
    delay: float | None = None
    friction: float | None = None
    cubic: float | None = None

    def __getitem__(self, key: str) -> float:
        value = getattr(self, key)
        if value is None:
            raise KeyError(key)
        return float(value)

    def items(self) -> tuple[tuple[str, float], ...]:
        keys = (*FIT_KEYS, "delay", "friction", "cubic")
        return tuple((k, float(getattr(self, k))) for k in keys if getattr(self, k) is not None)

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str) and any(k == key for k, _ in self.items())


@dataclass(frozen=True, eq=False)
class Correlation:
    """The correlation matrix of the estimated quantities ``names``."""

    names: tuple[str, ...]
    matrix: FloatArray


@dataclass(frozen=True)
class StartPoint:
    """Where the refinement that won started: the plant, the delay, and how it was found
    (``"rational fit"`` or ``"asymptotes"``)."""

    plant: TwoInertiaParams
    delay: float
    origin: str


@dataclass(frozen=True)
class ResidualStats:
    """The final residuals (points used, outliers left out and where, rms and largest error in
    dB and degrees, the weighted sum of squares, its variance and degrees of freedom)."""

    points: int
    outliers: int
    outlier_freq_Hz: tuple[float, ...]
    parameters: int
    rms_mag_dB: float
    rms_phase_deg: float
    max_abs_mag_dB: float
    max_abs_phase_deg: float
    weighted_rss: float
    residual_variance: float
    degrees_of_freedom: int
    noise_mag_dB: float
    noise_phase_deg: float


@dataclass(frozen=True, eq=False)
class DelayProfile:
    """The criterion (½ weighted sum of squares, the final weights) minimised over the plant
    at each ``delay_s``; ``bound_s``: the end of the search."""

    delay_s: FloatArray
    criterion: FloatArray
    bound_s: float


@dataclass(frozen=True)
class FitSettings:
    """The options of a fit as the command line gave them (for ``fit.json``)."""

    data_kind: str = "frf"
    band_Hz: tuple[float, float] | None = None
    exclude_Hz: tuple[tuple[float, float], ...] = ()
    down_weight: tuple[tuple[float, float, float], ...] = ()
    min_coherence: float = 0.0
    delay_given_s: float | None = None
    sample_time_given_s: float | None = None
    points_read: int | None = None
    welch_averages: int | None = None
    segment: int | None = None


@dataclass(frozen=True, eq=False)
class FitResult:
    """What :func:`fit_frequency_response` found.

    ``estimate``: the fitted plant (``n`` as given); ``friction``: the Coulomb friction at the
    motor in N·m (``None``: not estimated, a frequency response); ``standard_error``;
    ``cubic``: a log's cubic torque term (:mod:`srcdob.spectral`; 0 for a linear drive); the
    ``correlation`` of the estimated quantities; ``delay`` (s), fitted or given;
    ``first``: the start of the winning refinement; ``residuals``; ``settings``; ``warnings``:
    the parameters the data do not determine and other remarks; ``check``: the self-check;
    ``delay_profile`` (``None`` with the delay given); ``freq_Hz``, ``H``, ``friction_gain``:
    the data fitted; ``weights``: per point, magnitude and phase (zero: left out);
    ``solver``: IPOPT's status and iterations; ``estimator``: how the data's response was
    estimated; ``weighting``: ``"coherence"`` or ``"residual spread"``; ``feedback``: the
    feedback test of a log (``None``: not run).
    """

    estimate: TwoInertiaParams
    friction: float | None
    standard_error: ParameterValues
    cubic: float | None
    correlation: Correlation
    delay: float
    delay_estimated: bool
    sample_time: float | None
    first: StartPoint
    residuals: ResidualStats
    settings: FitSettings
    warnings: tuple[str, ...]
    check: SelfCheck
    delay_profile: DelayProfile | None
    freq_Hz: FloatArray
    H: ComplexArray
    weights: Weights
    solver: Solution
    estimator: str = "frequency response"
    weighting: str = "residual spread"
    friction_gain: ComplexArray | None = None
    cubic_gain: ComplexArray | None = None
    feedback: FeedbackTest | None = None
    start: FloatArray = field(default_factory=lambda: np.zeros(len(VARIABLES)))
    delay_scale: float = 1.0
    friction_scale: float = 1.0
    iterations: int = 0

    @property
    def names(self) -> tuple[str, ...]:
        return self.correlation.names

    def model(self, freq_Hz: FloatArray | None = None) -> ComplexArray:
        """The fitted model's response at ``freq_Hz`` (default: the data's frequencies)."""
        f = self.freq_Hz if freq_Hz is None else freq_Hz
        return model_response(self.estimate, 2 * np.pi * f, self.delay, self.sample_time)

    def data_response(self) -> ComplexArray:
        """The data's response with the fitted friction and cubic term taken out
        (``H/(1 − T_C G e^(jωτ) + a G_c)``: the friction acts without the drive's delay)."""
        return _without_friction(
            self.H, self.friction_gain, self.friction, self.freq_Hz, self.delay,
            self.cubic_gain, self.cubic,
        )  # fmt: skip

    def relative_error(self, key: str) -> float:
        return self.standard_error[key] / float(getattr(self.estimate, key))


# ---------------------------------------------------------------------------------------------
# weights


def _coherence_weight(data: FrequencyData) -> FloatArray | None:
    if data.coherence is None:
        return None
    g = np.clip(data.coherence, 0.0, 1.0)
    w = np.minimum(g / np.maximum(1.0 - g, 1e-300), _MAX_WEIGHT)
    return np.asarray(w / max(float(np.mean(w)), 1e-300), dtype=float)


def _pair(base: FloatArray, sm: float, sp: float) -> Weights:
    """Weights ``base/σ²`` for each part, normalised so that the larger is about one (the
    objective is then on the scale of the residuals: noise-free data give a tiny one)."""
    sm, sp = max(sm, _SIGMA_FLOOR), max(sp, _SIGMA_FLOOR)
    top = max(1 / sm**2, 1 / sp**2)
    return base / (sm**2 * top), base / (sp**2 * top)


def _spread(problem: FitProblem, x: FloatArray, base: FloatArray) -> Weights:
    """One weight for the magnitude and one for the phase: the inverse residual variances."""
    ones = (np.ones(base.size), np.ones(base.size))
    r = problem.residuals(x, ones)
    m = base.size
    used = base > 0
    sm = float(np.sqrt(np.mean(r[:m][used] ** 2)))
    sp = float(np.sqrt(np.mean(r[m:][used] ** 2)))
    return _pair(base, sm, sp)


def _outliers(problem: FitProblem, x: FloatArray, weights: Weights) -> NDArray[np.bool_]:
    """Points whose weighted residual (magnitude or phase) exceeds :data:`_OUTLIER` robust
    standard deviations and whose own error exceeds :data:`_OUTLIER_FLOOR`; none when more
    than a fifth of the points would be."""
    r = problem.residuals(x, weights)
    m = r.size // 2
    flagged = np.zeros(m, dtype=bool)
    for part, w in zip((r[:m], r[m:]), weights, strict=True):
        used = w > 0
        sigma = 1.4826 * float(np.median(np.abs(part[used]))) if used.any() else 0.0
        raw = np.abs(part) / np.sqrt(np.maximum(w, 1e-300))
        flagged |= used & (np.abs(part) > _OUTLIER * sigma) & (raw > _OUTLIER_FLOOR)
    if flagged.sum() > m / 5:
        return np.zeros(m, dtype=bool)
    return flagged


# ---------------------------------------------------------------------------------------------
# the whole fit


@dataclass
class _Fit:
    """The state of one fit while it runs (not part of the result): the problem on all points
    and on the subset ``idx`` of at most :data:`_SEARCH_POINTS`, spread in log-frequency, that
    the delay search and the profile use."""

    data: FrequencyData
    problem: FitProblem
    sub: FitProblem
    idx: NDArray[np.intp]
    base: FloatArray
    coherence: FloatArray | None
    noise: tuple[float, float]
    step: int
    delay: float | None
    bound: float
    reference: FloatArray | None = None  # the start of the winning refinement (the bounds)

    def delay_range(self) -> tuple[float, float]:
        if self.delay is not None:
            return self.delay, self.delay
        return -self.bound, self.bound

    def bounds(
        self, x0: FloatArray, delay: tuple[float, float] | None = None
    ) -> tuple[FloatArray, FloatArray]:
        ref = x0 if self.reference is None else self.reference
        return self.problem.bounds(ref, delay=delay or self.delay_range(), fixed_friction=None)

    def search_weights(self) -> Weights:
        if self.coherence is not None:
            return self.base, self.base
        return _pair(self.base, *self.noise)

    def on_sub(self, weights: Weights) -> Weights:
        return weights[0][self.idx], weights[1][self.idx]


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
    coherence = _coherence_weight(data)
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
    fit = _Fit(data, problem, sub, idx, base, coherence, noise, step, delay, bound)
    first, best = _search(fit, n, T)
    x = best.x
    iterations = best.iterations
    # once more without the outliers, and with the spread of the refined residuals
    weights = (base, base) if coherence is not None else _spread(problem, x, base)
    outliers = _outliers(problem, x, weights)
    if outliers.any() or coherence is None:
        keep = np.where(outliers, 0.0, base)
        weights = (keep, keep) if coherence is not None else _spread(problem, x, keep)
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
    return _result(
        fit, best, weights, first=first, profile=profile, iterations=iterations,
        settings=settings or FitSettings(), factor=factor,
    )  # fmt: skip


def _search(fit: _Fit, n: float, T: float | None) -> tuple[StartPoint, Solution]:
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
    fit: _Fit, x: FloatArray, weights: Weights, w_top: float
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


# ---------------------------------------------------------------------------------------------
# the result, its warnings and its self-check


def _covariance(J: FloatArray, s2: float) -> FloatArray:
    JtJ = J.T @ J
    scale = np.sqrt(np.maximum(np.diag(JtJ), 1e-300))
    normalised = JtJ / np.outer(scale, scale)
    return np.asarray(
        s2 * np.linalg.pinv(normalised, rcond=1e-13, hermitian=True) / np.outer(scale, scale),
        dtype=float,
    )


def _sandwich(J: FloatArray, r: FloatArray, dof: int) -> FloatArray:
    """The heteroscedasticity-consistent covariance ``(JᵀJ)⁻¹ Jᵀ diag(r²) J (JᵀJ)⁻¹`` (HC1,
    scaled by ``m/dof``): right when the weights are not the inverse variances (a coherence
    estimated from a few averages, capped at 0.99)."""
    m = r.size
    JtJ = J.T @ J
    scale = np.sqrt(np.maximum(np.diag(JtJ), 1e-300))
    inv = np.linalg.pinv(JtJ / np.outer(scale, scale), rcond=1e-13, hermitian=True)
    inv = inv / np.outer(scale, scale)
    Jr = J * r[:, None]
    meat = Jr.T @ Jr
    return np.asarray(inv @ meat @ inv * (m / max(dof, 1)), dtype=float)


def _result(
    fit: _Fit, best: Solution, weights: Weights, *, first: StartPoint,
    profile: DelayProfile | None, iterations: int, settings: FitSettings, factor: FloatArray,
) -> FitResult:  # fmt: skip
    problem, data = fit.problem, fit.data
    free = list(range(5))
    if fit.delay is None:
        free.append(DELAY)
    if problem.has_friction:
        free.append(FRICTION)
    if data.cubic_gain is not None:
        free.append(CUBIC)
    lo, hi = fit.bounds(best.x)
    inside = [i for i in free if min(best.x[i] - lo[i], hi[i] - best.x[i]) > 1e-6]
    x = problem.polish(best.x, weights, inside, (lo, hi)) if best.converged else best.x
    best = Solution(x, problem.cost(x, weights), best.status, best.iterations)
    p, tau, friction = problem.values(x)
    names = tuple(VARIABLES[i] for i in free)
    cubic = float(x[CUBIC]) if data.cubic_gain is not None else None
    r = problem.residuals(x, weights)
    J = problem.jacobian_at(x, weights)[:, free]
    m, k = int(np.count_nonzero(r)), len(free)
    dof = max(m - k, 1)
    s2 = float(r @ r) / dof
    cov = _covariance(J, s2)
    sandwich = _sandwich(J, r, dof)
    sd = np.sqrt(np.maximum(np.maximum(np.diag(cov), np.diag(sandwich)), 0.0))
    corr = cov / np.outer(np.maximum(sd, 1e-300), np.maximum(sd, 1e-300))
    se_of = dict(zip(names, sd, strict=True))
    se = ParameterValues(
        **{key: float(getattr(p, key)) * float(se_of[key]) for key in FIT_KEYS},
        delay=float(se_of["delay"] * problem.delay_scale) if "delay" in se_of else None,
        friction=(
            float(se_of["friction"] * problem.friction_scale) if "friction" in se_of else None
        ),
        cubic=float(se_of["cubic"]) if "cubic" in se_of else None,
    )  # fmt: skip
    used = (weights[0] > 0) | (weights[1] > 0)
    corrected = _without_friction(
        data.H, data.friction_gain, friction, data.freq_Hz, tau, data.cubic_gain, cubic
    )
    ratio = model_response(p, data.omega, tau, problem.sample_time) / corrected
    noise = _roughness(ratio[_check_points(fit, weights, factor)])
    mag_db = 20 * np.log10(np.abs(ratio[used]))
    phase_deg = np.rad2deg(np.angle(ratio[used]))
    residuals = ResidualStats(
        points=int(used.sum()),
        outliers=int((~used).sum()),
        outlier_freq_Hz=tuple(float(f) for f in data.freq_Hz[~used]),
        parameters=k,
        rms_mag_dB=float(np.sqrt(np.mean(mag_db**2))),
        rms_phase_deg=float(np.sqrt(np.mean(phase_deg**2))),
        max_abs_mag_dB=float(np.max(np.abs(mag_db))),
        max_abs_phase_deg=float(np.max(np.abs(phase_deg))),
        weighted_rss=float(r @ r),
        residual_variance=s2,
        degrees_of_freedom=int(dof),
        noise_mag_dB=float(20 / math.log(10) * np.median(noise[2])),
        noise_phase_deg=float(math.degrees(np.median(noise[3]))),
    )
    at_bound = [FIT_KEYS[i] for i in range(5) if min(x[i] - lo[i], hi[i] - x[i]) < 1e-6]
    undetermined = _undetermined(p, se, data, at_bound)
    notes = _warnings(undetermined)
    if not used.all():
        notes.append(
            f"{int((~used).sum())} of {used.size} points left out as outliers (residual beyond "
            f"{_OUTLIER:g} robust standard deviations), {_ranges(data.freq_Hz[~used])} Hz"
        )
    feedback = None
    if data.whole is not None:
        w = data.whole
        model = model_response(p, w.omega, tau, problem.sample_time)
        feedback = feedback_test(w, model, float(data.freq_Hz[-1]))
    check = _self_check(
        fit,
        best,
        weights,
        ratio,
        factor,
        undetermined,
        tau,
        feedback,
        has_excitation=data.estimator != "H1",
        se=se,
    )
    if feedback is not None and feedback.detected and data.estimator == "H1":
        notes.append(
            "the log looks like closed-loop data: above the fitted band "
            f"({feedback.band_Hz[0]:.4g}–{feedback.band_Hz[1]:.4g} Hz) the torque follows the "
            "angle (its H1 estimate is off the plant's by "
            f"{feedback.median_mag_dB:.3g} dB, {feedback.median_phase_deg:.3g}° at the median): "
            "under feedback H1 is biased toward the inverse of the controller wherever the "
            "loop's noise is not small beside the excitation, inside the band too; add the "
            "excitation signal as a column 'excitation' for an unbiased estimate"
        )
    if problem.has_friction and se.friction is not None and friction > 3 * se.friction:
        notes.append(
            f"Coulomb friction {friction:.3g} N·m ± {se.friction:.2g} at the motor, estimated "
            "beside the plant (B_M is the viscous part alone)"
        )
    elif problem.has_friction and se.friction is not None and friction < -3 * se.friction:
        notes.append(
            f"the friction comes out negative ({friction:.3g} N·m ± {se.friction:.2g}): the "
            "model does not explain the log's nonlinearity"
        )
    return FitResult(
        estimate=p,
        friction=friction if problem.has_friction else None,
        standard_error=se,
        cubic=cubic,
        correlation=Correlation(names, np.asarray(corr, dtype=float)),
        delay=tau,
        delay_estimated=fit.delay is None,
        sample_time=problem.sample_time,
        first=first,
        residuals=residuals,
        settings=settings,
        warnings=tuple(notes),
        check=check,
        delay_profile=profile,
        freq_Hz=data.freq_Hz,
        H=data.H,
        weights=weights,
        solver=best,
        estimator=data.estimator,
        weighting="coherence" if fit.coherence is not None else "residual spread",
        friction_gain=data.friction_gain,
        cubic_gain=data.cubic_gain,
        feedback=feedback,
        start=problem.start(first.plant, first.delay),
        delay_scale=problem.delay_scale,
        friction_scale=problem.friction_scale,
        iterations=iterations,
    )


def _without_friction(  # noqa: PLR0917
    H: ComplexArray, gain: ComplexArray | None, friction: float | None, freq_Hz: FloatArray,
    delay: float, cubic_gain: ComplexArray | None = None, cubic: float | None = None,
) -> ComplexArray:  # fmt: skip
    """``H/(1 − T_C G e^(jωτ) + a G_c)``: the data's response with a friction ``T_C`` and a
    cubic torque term ``a`` taken out."""
    factor = np.ones(H.size, dtype=complex)
    if gain is not None and friction:
        factor -= friction * gain * np.exp(2j * np.pi * freq_Hz * delay)
    if cubic_gain is not None and cubic:
        factor += cubic * cubic_gain
    return np.asarray(H / factor, dtype=complex)


def _self_check(  # noqa: PLR0917  (the pieces of one result, in one place)
    fit: _Fit, best: Solution, weights: Weights, ratio: ComplexArray, factor: FloatArray,
    undetermined: dict[str, list[str]], tau: float, feedback: FeedbackTest | None, *,
    has_excitation: bool, se: ParameterValues,
) -> SelfCheck:  # fmt: skip
    data, problem = fit.data, fit.problem
    outcomes: list[CheckOutcome] = []
    advice: list[str] = []
    part = _check_points(fit, weights, factor)
    lm, ph, sm, sp = _roughness(ratio[part])
    noise_db = 20 / math.log(10) * float(np.median(sm))
    noise_deg = math.degrees(float(np.median(sp)))
    rm, rp = rms(lm / sm), rms(ph / sp)
    close_m, close_p = rms(lm) <= TOLERANCE_LN, rms(ph) <= TOLERANCE_RAD
    outcomes.append(
        CheckOutcome(
            "residuals", (rm <= RATIO_LIMIT or close_m) and (rp <= RATIO_LIMIT or close_p),
            f"residuals {rm:.3g}× (magnitude) and {rp:.3g}× (phase) the noise the data imply "
            f"({noise_db:.3g} dB, {noise_deg:.3g}° at the median); at most {RATIO_LIMIT:g}, "
            f"or within {TOLERANCE_DB:g} dB and {TOLERANCE_DEG:g}° rms",
        )
    )  # fmt: skip
    usable = noise_db <= NOISY_DB and noise_deg <= NOISY_DEG
    outcomes.append(
        CheckOutcome(
            "noise", usable,
            f"the data's noise {noise_db:.3g} dB, {noise_deg:.3g}° at the median (at most "
            f"{NOISY_DB:g} dB and {NOISY_DEG:g}°: beyond, the data are mostly noise)",
        )
    )  # fmt: skip
    if part.size >= 20 and not (close_m and close_p):
        z_runs = min(runs_z(lm) if not close_m else 0.0, runs_z(ph) if not close_p else 0.0)
        outcomes.append(
            CheckOutcome(
                "structure", z_runs >= RUNS_Z,
                f"runs test on the residuals' signs: z = {z_runs:.3g} (at least {RUNS_Z:g})",
            )
        )  # fmt: skip
    held = _held_out(fit, best, weights, part)
    if held is not None:
        hm, hp = held[0], held[1]
        hm_ok = hm <= RATIO_LIMIT or held[2] <= TOLERANCE_LN
        hp_ok = hp <= RATIO_LIMIT or held[3] <= TOLERANCE_RAD
        outcomes.append(
            CheckOutcome(
                "held out", hm_ok and hp_ok,
                f"a quarter of the points, held out and predicted: {hm:.3g}× and {hp:.3g}× the "
                f"noise (at most {RATIO_LIMIT:g})",
            )
        )  # fmt: skip
    cubic = float(best.x[CUBIC]) if data.cubic_gain is not None else None
    if cubic is not None and se.cubic is not None:
        linear = not (abs(cubic) > 3 * se.cubic and abs(cubic) > LINEAR_LIMIT)
        outcomes.append(
            CheckOutcome(
                "linear torque", linear,
                f"the torque's cubic distortion term {cubic:.3g} ± {se.cubic:.2g} (of u³ less "
                f"its part along u; at most {LINEAR_LIMIT:g} or within 3 standard errors): "
                + ("a linear drive" if linear else "a saturating or clipped torque?"),
            )
        )  # fmt: skip
    loose = [k for k in ("J_M", "J_L", "K") if k in undetermined]
    outcomes.append(
        CheckOutcome(
            "determined", not loose,
            "J_M, J_L and K determined" if not loose else
            f"the data do not determine {', '.join(loose)}: {undetermined[loose[0]][0]}",
        )
    )  # fmt: skip
    outcomes.append(
        CheckOutcome(
            "converged", best.converged, f"IPOPT: {best.status}, {best.iterations} iterations"
        )
    )
    if fit.delay is None:
        inside = tau < 0.98 * fit.bound
        outcomes.append(
            CheckOutcome(
                "delay", inside,
                f"delay {tau:.4g} s, search range 0–{fit.bound:.4g} s",
            )
        )  # fmt: skip
    if feedback is not None and not has_excitation:
        outcomes.append(
            CheckOutcome(
                "open loop", not feedback.detected,
                f"feedback test above the band ({feedback.points} bins): H1 off the model by "
                f"{feedback.median_mag_dB:.3g} dB, {feedback.median_phase_deg:.3g}° at the median "
                f"(at most {FEEDBACK_DB:g} dB, {FEEDBACK_DEG:g}°)",
            )
        )  # fmt: skip
    failed = {o.name for o in outcomes if not o.passed}
    if failed:
        if fit.delay is None:
            advice.append("give the drive's delay (--delay S) if it is known")
        advice.append("restrict the fit to the band the excitation covers (--band LO HI)")
        if "linear torque" in failed:
            advice.append("keep the excitation below the drive's torque limit")
        if "determined" in failed:
            advice.append("measure a band that holds the resonance and the anti-resonance")
        if data.kind == "frf" and problem.sample_time is None:
            advice.append(
                "if a digital drive measured this response, give its sample time "
                "(--sample-time S): the continuous model cannot fit data near the drive's "
                "Nyquist frequency"
            )
        if "open loop" in failed or (data.kind == "log" and not has_excitation):
            advice.append(
                "if the log was measured under feedback, add the excitation signal to it as a "
                "column 'excitation'"
            )
        advice.append("excite more (a larger amplitude, a longer log or more averages)")
    return SelfCheck(tuple(outcomes), tuple(advice))


def _check_points(fit: _Fit, weights: Weights, factor: FloatArray) -> NDArray[np.intp]:
    """The points the self-check looks at: used, not down-weighted, every ``step``-th."""
    return np.flatnonzero((weights[0] > 0) & (factor >= 1.0))[:: fit.step]


def _roughness(ratio: ComplexArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The residuals ``ln|ratio|``, ``arg ratio`` and their local noise (in order)."""
    lm, ph = np.log(np.abs(ratio)), np.angle(ratio)
    return lm, ph, local_noise(lm), local_noise(ph)


def _held_out(
    fit: _Fit, best: Solution, weights: Weights, part: NDArray[np.intp]
) -> tuple[float, float, float, float] | None:
    """Every fourth of the check's points left out, the model refitted on the others, and the
    held-out points' residuals in units of the local noise and as they are (``None``: too few
    points)."""
    held = np.arange(_HELD_OUT // 2, part.size, _HELD_OUT)
    if held.size < 5:
        return None
    keep = (weights[0].copy(), weights[1].copy())
    keep[0][part[held]] = 0.0
    keep[1][part[held]] = 0.0
    sol = fit.problem.solve(best.x, keep, fit.bounds(best.x), SEARCH_ITERATIONS)
    p, tau, friction = fit.problem.values(sol.x)
    data = fit.data
    cubic = float(sol.x[CUBIC]) if data.cubic_gain is not None else None
    H = _without_friction(
        data.H, data.friction_gain, friction, data.freq_Hz, tau, data.cubic_gain, cubic
    )
    ratio = model_response(p, data.omega[part], tau, fit.problem.sample_time) / H[part]
    lm, ph, sm, sp = _roughness(ratio)
    return rms((lm / sm)[held]), rms((ph / sp)[held]), rms(lm[held]), rms(ph[held])


def _ranges(freqs: FloatArray) -> str:
    """The frequencies (sorted), or their count and span when there are more than three."""
    if freqs.size > 3:
        return f"{freqs.size} points in {freqs[0]:.4g}–{freqs[-1]:.4g}"
    return ", ".join(f"{f:.4g}" for f in freqs)


def _undetermined(
    p: TwoInertiaParams, se: ParameterValues, data: FrequencyData, at_bound: list[str]
) -> dict[str, list[str]]:
    """The parameters the data do not determine, each with its reasons: an anti-resonance
    outside the band (J_L, B_L, K), a resonance above it (J_M, K: below the resonance the
    joint moves as one body), a bound reached, a relative standard error above
    :data:`POORLY_DETERMINED`."""
    reasons: dict[str, list[str]] = {}
    f_lo, f_hi = float(data.freq_Hz[0]), float(data.freq_Hz[-1])
    f_a, f_r = antiresonance(p) / (2 * np.pi), resonance(p) / (2 * np.pi)
    if not f_lo <= f_a <= f_hi:
        why = (
            f"no anti-resonance in the band {f_lo:g}–{f_hi:g} Hz (the fit puts it at {f_a:.4g} Hz)"
        )
        for key in ("J_L", "B_L", "K"):
            reasons.setdefault(key, []).append(why)
    if f_r > f_hi:
        why = f"no resonance in the band {f_lo:g}–{f_hi:g} Hz (the fit puts it at {f_r:.4g} Hz)"
        for key in ("J_M", "K"):
            reasons.setdefault(key, []).append(why)
    for key in at_bound:
        reasons.setdefault(key, []).append("the fit drives it to a bound")
    for key in FIT_KEYS:
        rel = se[key] / float(getattr(p, key))
        if key not in at_bound and not rel <= POORLY_DETERMINED:
            reasons.setdefault(key, []).append(f"standard error {100 * rel:.3g} % of the estimate")
    return {key: reasons[key] for key in FIT_KEYS if key in reasons}


def _warnings(reasons: dict[str, list[str]]) -> list[str]:
    return [
        f"{key} is not determined by the data: {'; '.join(why)}" for key, why in reasons.items()
    ]
