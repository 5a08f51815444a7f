"""What ``srcdob fit`` writes: the study file, ``fit.json`` and the Fig. 4-style fit figure.

The study file is written only for a fit that passed its self-check; it is parsed back
(:func:`srcdob.params.parse_study`) before it is staged, so that every study file srcdob writes
loads. Text from the user (the study's name, the data file's name) reaches it only through
:func:`toml_string` (a TOML basic string with every control character escaped).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from srcdob.identify import FIT_KEYS
from srcdob.io import StagedOutput
from srcdob.optimise.fit import FitResult
from srcdob.params import parse_study
from srcdob.plant import antiresonance, resonance
from srcdob.reports.figures import _figure, _log_ticks, figure_files

__all__ = [
    "fit_figure",
    "fit_json",
    "fit_text",
    "study_toml",
    "toml_string",
    "uncertainty_range",
    "write_fit",
]

_UNITS = {"J_M": "kg·m²", "B_M": "N·m·s/rad", "J_L": "kg·m²", "B_L": "N·m·s/rad", "K": "N·m/rad"}
_MAX_FACTOR = math.log(10.0)  # a proposed range spans at most a factor 10 either side
_ESCAPES = {
    '"': '\\"',
    "\\": "\\\\",
    "\b": "\\b",
    "\t": "\\t",
    "\n": "\\n",
    "\f": "\\f",
    "\r": "\\r",
}


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string: quotes and backslashes escaped, every control
    character (C0, DEL, C1) and line or paragraph separator as an escape.

    >>> print(toml_string('a "b"\\nc\\x7f'))
    "a \\"b\\"\\nc\\u007F"
    """
    out = []
    for ch in text:
        code = ord(ch)
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif code < 0x20 or 0x7F <= code <= 0x9F or code in (0x2028, 0x2029):
            out.append(f"\\u{code:04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _comment(text: str) -> str:
    """``text`` for a TOML comment: the escaped string's inside (no line break can end it)."""
    return toml_string(text)[1:-1]


def uncertainty_range(result: FitResult, key: str) -> tuple[float, float]:
    """The estimate times ``exp(±3 SE(ln value))`` (the ±3 standard errors of the fit's own
    log-parameter; at most a factor 10 either side)."""
    value = float(getattr(result.estimate, key))
    spread = min(3 * result.relative_error(key), _MAX_FACTOR)
    return value * math.exp(-spread), value * math.exp(spread)


def _g(x: float) -> str:
    return repr(float(f"{x:.6g}"))


def study_toml(result: FitResult, data_name: str, name: str = "fit") -> str:
    """The study file of a fit: nominal values, the J_L range proposed as ``[uncertainty]``,
    the implementation when the data's sampling is known, the fitted friction (a comment: the
    simulations have no friction model), and the ``[source]`` table that the report shows.
    Parsed back before it is returned (a ``ValueError`` if it would not load)."""
    p = result.estimate
    poorly = {k for k in FIT_KEYS if any(w.startswith(f"{k} ") for w in result.warnings)}
    lines = [
        f"# Fitted by `srcdob fit` from {_comment(data_name)} (estimates, standard errors,",
        "# correlations, the self-check and the settings used are in fit.json).",
        f"name = {toml_string(name)}",
        "",
        "[plant]              # the fitted values (SI units; n as given)",
    ]
    for key in FIT_KEYS:
        note = "  # not determined by the data (see the warnings)" if key in poorly else ""
        lines.append(f"{key} = {_g(getattr(p, key))}{note}")
    lines.append(f"n = {_g(p.n)}")
    if result.friction is not None and result.standard_error.friction is not None:
        lines += [
            "# Coulomb friction at the motor, fitted beside the plant (N·m; the simulations do",
            "# not model friction, so it is not a plant key):",
            f"# coulomb_friction = {_g(result.friction)}  # ± {_g(result.standard_error.friction)}",
        ]
    lo, hi = uncertainty_range(result, "J_L")
    lines += [
        "",
        "# the fitted J_L ± 3 standard errors; widen it to the payloads the joint will carry",
        "[uncertainty]",
        f"J_L = [{_g(lo)}, {_g(hi)}]",
        "# the other fitted ranges (±3 standard errors, in ratio), for a study that varies them",
    ]
    for key in ("J_M", "B_M", "B_L", "K"):
        a, b = uncertainty_range(result, key)
        capped = 3 * result.relative_error(key) > _MAX_FACTOR
        note = "  # capped at ×/÷ 10: the data do not bound it" if capped else ""
        lines.append(f"# {key} = [{_g(a)}, {_g(b)}]{note}")
    if result.sample_time is not None:
        samples = max(round(result.delay / result.sample_time), 0)
        lines += [
            "",
            "[implementation]     # the data's sampling; the delay the fit found, in samples",
            f"sample_time = {_g(result.sample_time)}",
            f"delay_samples = {samples}",
        ]
    res = result.residuals
    lines += [
        "",
        "[source]             # where the values come from (shown by the report)",
        'kind = "fit"',
        f"data = {toml_string(data_name)}",
        'fit = "fit.json"',
        f"points = {res.points}",
        f"band_Hz = [{_g(result.freq_Hz[0])}, {_g(result.freq_Hz[-1])}]",
        f"rms_mag_dB = {_g(res.rms_mag_dB)}",
        f"rms_phase_deg = {_g(res.rms_phase_deg)}",
        "relative_standard_error = { "
        + ", ".join(f"{k} = {_g(result.relative_error(k))}" for k in FIT_KEYS)
        + " }",
        "warnings = [" + ", ".join(toml_string(w) for w in result.warnings) + "]",
    ]
    text = "\n".join(lines) + "\n"
    parse_study(tomllib.loads(text))  # every study file written must load
    return text


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def fit_json(result: FitResult, data_name: str) -> dict[str, Any]:
    """The fit's record: estimates, standard errors, correlation, residuals, the delay
    profile, the self-check, settings."""
    p = result.estimate
    res = result.residuals
    profile = result.delay_profile
    feedback = result.feedback
    settings = result.settings
    out: dict[str, Any] = {
        "format": "srcdob-fit-1",
        "data": data_name,
        "verdict": "fitted" if result.check.passed else "rejected by the self-check",
        "estimate": {k: float(getattr(p, k)) for k in (*FIT_KEYS, "n")},
        "standard_error": dict(result.standard_error.items()),
        "relative_standard_error": {k: result.relative_error(k) for k in FIT_KEYS},
        "correlation": {
            "names": list(result.correlation.names),
            "matrix": [[float(c) for c in row] for row in result.correlation.matrix],
        },
        "delay_s": float(result.delay),
        "delay_estimated": result.delay_estimated,
        "sample_time_s": result.sample_time,
        "friction_Nm": result.friction,
        "cubic_torque": result.cubic,
        "cubic_torque_free": (
            None
            if result.cubic_free is None
            else {"value": result.cubic_free[0], "standard_error": result.cubic_free[1]}
        ),
        "estimator": result.estimator,
        "first_fit": {
            **{k: float(getattr(result.first.plant, k)) for k in FIT_KEYS},
            "delay_s": float(result.first.delay),
            "origin": result.first.origin,
        },
        "modes_Hz": {
            "antiresonance": antiresonance(p) / (2 * math.pi),
            "resonance": resonance(p) / (2 * math.pi),
        },
        "residuals": {
            "points": res.points,
            "outliers": res.outliers,
            "outlier_freq_Hz": list(res.outlier_freq_Hz),
            "parameters": res.parameters,
            "rms_mag_dB": res.rms_mag_dB,
            "rms_phase_deg": res.rms_phase_deg,
            "max_abs_mag_dB": res.max_abs_mag_dB,
            "max_abs_phase_deg": res.max_abs_phase_deg,
            "weighted_rss": res.weighted_rss,
            "residual_variance": res.residual_variance,
            "degrees_of_freedom": res.degrees_of_freedom,
            "data_noise_mag_dB": res.noise_mag_dB,
            "data_noise_phase_deg": res.noise_phase_deg,
        },
        "delay_profile": None
        if profile is None
        else {
            "delay_s": [float(t) for t in profile.delay_s],
            "criterion": [_finite(float(c)) for c in profile.criterion],
            "bound_s": profile.bound_s,
        },
        "check": {
            "passed": result.check.passed,
            "tests": [
                {"name": o.name, "passed": o.passed, "detail": o.detail}
                for o in result.check.outcomes
            ],
            "advice": list(result.check.advice),
        },
        "feedback_test": None
        if feedback is None
        else {
            "points": feedback.points,
            "band_Hz": list(feedback.band_Hz),
            "median_mag_dB": feedback.median_mag_dB,
            "median_phase_deg": feedback.median_phase_deg,
            "detected": feedback.detected,
        },
        "solver": {
            "status": result.solver.status,
            "converged": result.solver.converged,
            "iterations": result.iterations,
        },
        "iterations": result.iterations,
        "settings": {
            "data_kind": settings.data_kind,
            "gear_ratio": float(p.n),
            "band_Hz": None if settings.band_Hz is None else list(settings.band_Hz),
            "exclude_Hz": [list(b) for b in settings.exclude_Hz],
            "down_weight": [list(b) for b in settings.down_weight],
            "min_coherence": settings.min_coherence,
            "coherence_apart": settings.coherence_apart,
            "delay_given_s": settings.delay_given_s,
            "sample_time_given_s": settings.sample_time_given_s,
            "points_read": settings.points_read,
            "welch_averages": settings.welch_averages,
            "segment": settings.segment,
            "weights": result.weighting,
        },
        "warnings": list(result.warnings),
    }  # fmt: skip
    return out


def fit_text(result: FitResult) -> str:
    """The fit in a few lines for the terminal."""
    rows = []
    for key in FIT_KEYS:
        value = float(getattr(result.estimate, key))
        rows.append(
            f"  {key:<4} = {value:.6g} {_UNITS[key]}  ± {result.standard_error[key]:.3g} "
            f"({100 * result.relative_error(key):.3g} %)"
        )
    se = result.standard_error
    delay = f"{result.delay:.4g} s" + (f" ± {se.delay:.2g}" if se.delay is not None else " (given)")
    if result.friction is not None and se.friction is not None:
        rows.append(f"  T_C  = {result.friction:.4g} N·m  ± {se.friction:.2g} (Coulomb friction)")
    if result.cubic is not None and se.cubic is not None:
        rows.append(f"  a    = {result.cubic:.3g}  ± {se.cubic:.2g} (cubic torque term; 0: linear)")
    elif result.cubic is not None and result.cubic_free is not None:
        value, error = result.cubic_free
        rows.append(
            f"  a    = 0 (cubic torque term; fitted {value:.3g} ± {error:.2g}, not significant: "
            "the plant fitted again without it)"
        )
    res = result.residuals
    verdict = (
        "self-check passed"
        if result.check.passed
        else "self-check FAILED: " + "; ".join(o.detail for o in result.check.failures)
    )
    return "\n".join(
        [
            f"fit of {res.points} points, {result.freq_Hz[0]:g}–{result.freq_Hz[-1]:g} Hz "
            f"(n = {result.estimate.n:g}; {result.estimator}):",
            *rows,
            f"  delay = {delay}",
            f"  residuals: {res.rms_mag_dB:.3g} dB, {res.rms_phase_deg:.3g}° rms "
            f"(the data's noise: {res.noise_mag_dB:.3g} dB, {res.noise_phase_deg:.3g}°)",
            f"  {verdict}",
        ]
    )


def fit_figure(result: FitResult) -> Figure:
    """Data against the fitted model: magnitude, phase, both residuals (Fig. 4 style) and,
    with the delay estimated, the criterion against the delay."""
    f = result.freq_Hz
    used = (result.weights[0] > 0) | (result.weights[1] > 0)
    dense = np.geomspace(f[0], f[-1], 1000)
    model = result.model(dense)
    at_data = result.model(f)
    profile = result.delay_profile
    rows = 4 if profile is None else 5
    fig, axes = _figure(rows, 9.0 if profile is None else 11.0)
    if profile is not None:
        fig.subplots_adjust(hspace=0.35)
    H = result.data_response()
    mag_data = 20 * np.log10(np.abs(H))
    ph_model = np.rad2deg(np.unwrap(np.angle(model)))
    # the data's phase on the model's branch (within ±180° of the model at each point)
    ph_at = np.interp(np.log(f), np.log(dense), ph_model)
    ph_data = ph_at + np.rad2deg(np.angle(H / at_data))
    ratio = at_data / H
    res_mag = -20 * np.log10(np.abs(ratio))
    res_ph = -np.rad2deg(np.angle(ratio))
    label = "data"
    if result.friction is not None:
        label = (
            "data (friction and distortion taken out)"
            if result.cubic is not None
            else ("data (friction taken out)")
        )
    style: dict[str, Any] = {"s": 6, "color": "tab:blue", "label": label, "zorder": 2}
    out: dict[str, Any] = {
        "s": 10,
        "color": "tab:red",
        "marker": "x",
        "label": "left out (outlier)",
    }
    for ax, y, line, ylabel in (
        (axes[0], mag_data, 20 * np.log10(np.abs(model)), "magnitude (dB)"),
        (axes[1], ph_data, ph_model, "phase (deg)"),
    ):
        ax.scatter(f[used], y[used], **style)
        if not used.all():
            ax.scatter(f[~used], y[~used], **out)
        ax.plot(dense, line, color="black", lw=1.2, label="fitted model", zorder=3)
        ax.set_ylabel(ylabel)
    for ax, y, ylabel in (
        (axes[2], res_mag, "residual (dB)"),
        (axes[3], res_ph, "residual (deg)"),
    ):
        ax.axhline(0.0, color="black", lw=0.8)
        ax.scatter(f[used], y[used], s=4, color="tab:blue")
        if not used.all():
            ax.scatter(f[~used], y[~used], s=8, color="tab:red", marker="x")
        finite = y[used]
        span = float(np.max(np.abs(finite))) if finite.size else 1.0
        ax.set_ylim(-1.1 * span - 1e-12, 1.1 * span + 1e-12)
        ax.set_ylabel(ylabel)
    for ax in axes[:4]:
        ax.set_xscale("log")
        ax.set_xlim(f[0], f[-1])
        ax.grid(True, which="both", alpha=0.3)
        _log_ticks(ax)
    axes[0].legend(fontsize=7, loc="best")
    axes[3].set_xlabel("frequency (Hz)")
    if profile is not None:
        ax = axes[4]
        finite = np.isfinite(profile.criterion)
        ax.semilogy(
            1e3 * profile.delay_s[finite], profile.criterion[finite], ".-", color="tab:blue",
            lw=1.0, label="criterion at a fixed delay",
        )  # fmt: skip
        ax.axvline(1e3 * result.delay, color="black", lw=0.8, label="fitted delay")
        ax.set_xlabel("delay (ms)")
        ax.set_ylabel("criterion")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    p = result.estimate
    verdict = "" if result.check.passed else " — rejected by the self-check"
    fig.suptitle(
        f"Fit of T_M → θ_M: J_M = {p.J_M:.4g}, J_L = {p.J_L:.4g}, K = {p.K:.4g} (n = {p.n:g})"
        + verdict,
        fontsize=10,
    )
    return fig


def write_fit(
    stage: StagedOutput, result: FitResult, data_name: str, formats: Sequence[str],
    study: str | None,
) -> None:  # fmt: skip
    """Stage ``fit.json``, ``fit.<fmt>`` and, when given (the self-check passed and the
    fitted plant makes a study: :func:`study_toml`), ``study.toml``."""
    if study is not None:
        stage.write_text("study.toml", study)
    stage.write_json("fit.json", fit_json(result, data_name))
    figure_files(stage, "fit", fit_figure(result), formats)
