"""The result of an identification fit assembled: standard errors, warnings, the self-check.

:func:`summarise` turns the refined solution into a :class:`srcdob.optimise.fit_result.FitResult`:
the covariance ``s² (JᵀJ)⁻¹`` from the Jacobian of the weighted residuals and their variance,
and the heteroscedasticity-consistent (sandwich) covariance; standard errors, the larger of the
two, by the delta method; correlations; the residuals' statistics; warnings naming the
parameters the data do not determine (relative standard error above
:data:`POORLY_DETERMINED`, a bound reached, a resonance or anti-resonance outside the band);
and the self-check, whose tests and statistics :mod:`srcdob.optimise.fit_check` describes.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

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
    local_noise,
    rms,
    runs_z,
)
from srcdob.optimise.fit_problem import (
    CUBIC,
    DELAY,
    FRICTION,
    SEARCH_ITERATIONS,
    VARIABLES,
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
    without_friction,
)
from srcdob.optimise.fit_weights import OUTLIER, FitState
from srcdob.params import TwoInertiaParams
from srcdob.plant import antiresonance, resonance
from srcdob.spectral import FEEDBACK_DB, FEEDBACK_DEG, FeedbackTest, feedback_test

__all__ = [
    "LINEAR_LIMIT",
    "NOISY_DB",
    "NOISY_DEG",
    "POORLY_DETERMINED",
    "cubic_needed",
    "summarise",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

POORLY_DETERMINED = 0.3  # relative standard error above which a parameter counts as undetermined
_HELD_OUT = 4  # every fourth point is held out by the self-check
LINEAR_LIMIT = 0.01  # a cubic distortion term beyond 0.01 (and 3 SE): the torque is not linear
NOISY_DB = 3.0  # data whose noise exceeds 3 dB or 20° at the median determine nothing
NOISY_DEG = 20.0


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


def summarise(
    fit: FitState, best: Solution, weights: Weights, *, first: StartPoint,
    profile: DelayProfile | None, iterations: int, settings: FitSettings, factor: FloatArray,
) -> FitResult:  # fmt: skip
    problem, data = fit.problem, fit.data
    free = list(range(5))
    if fit.delay is None:
        free.append(DELAY)
    if problem.has_friction:
        free.append(FRICTION)
    if data.cubic_gain is not None and not fit.linear:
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
    # the correlations of the Gauss–Newton covariance (unit diagonal); the standard errors
    # take the larger variance of the two estimates, parameter by parameter
    sd_cov = np.sqrt(np.maximum(np.diag(cov), 1e-300))
    corr = np.clip(cov / np.outer(sd_cov, sd_cov), -1.0, 1.0)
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
    corrected = without_friction(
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
            f"{OUTLIER:g} robust standard deviations), {_ranges(data.freq_Hz[~used])} Hz"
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
        cubic_free=fit.cubic_free,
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


def _significant(cubic: float, se: float) -> bool:
    """A cubic torque term the data show: beyond 3 standard errors and :data:`LINEAR_LIMIT`."""
    return abs(cubic) > 3 * se and abs(cubic) > LINEAR_LIMIT


def cubic_needed(result: FitResult) -> bool:
    """Whether ``result``'s cubic torque term is one the data show (a log's, fitted free):
    otherwise :func:`srcdob.optimise.fit.fit_frequency_response` fits the plant again without
    it."""
    se = result.standard_error.cubic
    return result.cubic is not None and se is not None and _significant(result.cubic, se)


def _self_check(  # noqa: PLR0917  (the pieces of one result, in one place)
    fit: FitState, best: Solution, weights: Weights, ratio: ComplexArray, factor: FloatArray,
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
    if fit.cubic_free is not None:  # tested and left out (fit.linear)
        free_value, free_se = fit.cubic_free
        outcomes.append(
            CheckOutcome(
                "linear torque", True,
                f"the torque's cubic distortion term, fitted, {free_value:.3g} ± {free_se:.2g} "
                f"(of u³ less its part along u; at most {LINEAR_LIMIT:g} or within 3 standard "
                "errors): a linear drive, the plant fitted again with a = 0",
            )
        )  # fmt: skip
    elif cubic is not None and se.cubic is not None:
        linear = not _significant(cubic, se.cubic)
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


def _check_points(fit: FitState, weights: Weights, factor: FloatArray) -> NDArray[np.intp]:
    """The points the self-check looks at: used, not down-weighted, every ``step``-th."""
    return np.flatnonzero((weights[0] > 0) & (factor >= 1.0))[:: fit.step]


def _roughness(ratio: ComplexArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """The residuals ``ln|ratio|``, ``arg ratio`` and their local noise (in order)."""
    lm, ph = np.log(np.abs(ratio)), np.angle(ratio)
    return lm, ph, local_noise(lm), local_noise(ph)


def _held_out(
    fit: FitState, best: Solution, weights: Weights, part: NDArray[np.intp]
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
    H = without_friction(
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
