"""What ``srcdob fit`` writes: the study file, ``fit.json`` and the Fig. 4-style fit figure."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from srcdob.identify import FIT_KEYS
from srcdob.io import StagedOutput
from srcdob.optimise.fit import FitResult
from srcdob.plant import antiresonance, resonance
from srcdob.reports.figures import _figure, _log_ticks, figure_files

__all__ = ["fit_figure", "fit_json", "fit_text", "study_toml", "uncertainty_range", "write_fit"]

_UNITS = {"J_M": "kg·m²", "B_M": "N·m·s/rad", "J_L": "kg·m²", "B_L": "N·m·s/rad", "K": "N·m/rad"}
_MAX_FACTOR = math.log(10.0)  # a proposed range spans at most a factor 10 either side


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
    the implementation when the data's sampling is known, and the ``[source]`` table that the
    report shows."""
    p = result.estimate
    poorly = {k for k in FIT_KEYS if any(w.startswith(f"{k} ") for w in result.warnings)}
    lines = [
        f"# Fitted by `srcdob fit` from {data_name} (estimates, standard errors, correlations",
        "# and the settings used are in fit.json).",
        f"name = {_quote(name)}",
        "",
        "[plant]              # the fitted values (SI units; n as given)",
    ]
    for key in FIT_KEYS:
        note = "  # not determined by the data (see the warnings)" if key in poorly else ""
        lines.append(f"{key} = {_g(getattr(p, key))}{note}")
    lines.append(f"n = {_g(p.n)}")
    lo, hi = uncertainty_range(result, "J_L")
    lines += [
        "",
        "# the fitted J_L ± 3 standard errors; widen it to the payloads the joint will carry",
        "[uncertainty]",
        f"J_L = [{_g(lo)}, {_g(hi)}]",
        "# the other fitted ranges (±3 standard errors), for a study that varies them too:",
    ]
    for key in ("J_M", "B_M", "B_L", "K"):
        a, b = uncertainty_range(result, key)
        lines.append(f"# {key} = [{_g(a)}, {_g(b)}]")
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
        f"data = {_quote(data_name)}",
        'fit = "fit.json"',
        f"points = {res['points']}",
        f"band_Hz = [{_g(result.freq_Hz[0])}, {_g(result.freq_Hz[-1])}]",
        f"rms_mag_dB = {_g(res['rms_mag_dB'])}",
        f"rms_phase_deg = {_g(res['rms_phase_deg'])}",
        "relative_standard_error = { "
        + ", ".join(f"{k} = {_g(result.relative_error(k))}" for k in FIT_KEYS)
        + " }",
        "warnings = [" + ", ".join(_quote(w) for w in result.warnings) + "]",
    ]
    return "\n".join(lines) + "\n"


def _quote(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    return f'"{escaped}"'


def fit_json(result: FitResult, data_name: str) -> dict[str, Any]:
    """The fit's record: estimates, standard errors, correlation, residuals, settings."""
    p = result.estimate
    out: dict[str, Any] = {
        "format": "srcdob-fit-1",
        "data": data_name,
        "estimate": {k: float(getattr(p, k)) for k in (*FIT_KEYS, "n")},
        "standard_error": {k: float(v) for k, v in result.standard_error.items()},
        "relative_standard_error": {k: result.relative_error(k) for k in FIT_KEYS},
        "correlation": {"names": list(result.names), "matrix": result.correlation},
        "delay_s": float(result.delay),
        "delay_estimated": result.delay_estimated,
        "sample_time_s": result.sample_time,
        "first_fit": dict(result.first),
        "modes_Hz": {
            "antiresonance": antiresonance(p) / (2 * math.pi),
            "resonance": resonance(p) / (2 * math.pi),
        },
        "residuals": dict(result.residuals),
        "iterations": result.iterations,
        "settings": dict(result.settings),
        "warnings": list(result.warnings),
    }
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
    delay = f"{result.delay:.4g} s" + (
        f" ± {result.standard_error['delay']:.2g}" if "delay" in result.standard_error else
        " (given)"
    )  # fmt: skip
    res = result.residuals
    return "\n".join(
        [
            f"fit of {res['points']} points, {result.freq_Hz[0]:g}–{result.freq_Hz[-1]:g} Hz "
            f"(n = {result.estimate.n:g}):",
            *rows,
            f"  delay = {delay}",
            f"  residuals: {res['rms_mag_dB']:.3g} dB, {res['rms_phase_deg']:.3g}° rms",
        ]
    )


def fit_figure(result: FitResult) -> Figure:
    """Data against the fitted model: magnitude, phase, and both residuals (Fig. 4 style)."""
    f = result.freq_Hz
    used = (result.weights[0] > 0) | (result.weights[1] > 0)
    dense = np.geomspace(f[0], f[-1], 1000)
    model = result.model(dense)
    at_data = result.model(f)
    fig, axes = _figure(4, 9.0)
    mag_data = 20 * np.log10(np.abs(result.H))
    ph_model = np.rad2deg(np.unwrap(np.angle(model)))
    # the data's phase on the model's branch (within ±180° of the model at each point)
    ph_at = np.interp(np.log(f), np.log(dense), ph_model)
    ph_data = ph_at + np.rad2deg(np.angle(result.H / at_data))
    ratio = at_data / result.H
    res_mag = -20 * np.log10(np.abs(ratio))
    res_ph = -np.rad2deg(np.angle(ratio))
    style: dict[str, Any] = {"s": 6, "color": "tab:blue", "label": "data", "zorder": 2}
    out: dict[str, Any] = {
        "s": 10,
        "color": "tab:red",
        "marker": "x",
        "label": "left out (outlier)",
    }
    for ax, y, line, label in (
        (axes[0], mag_data, 20 * np.log10(np.abs(model)), "magnitude (dB)"),
        (axes[1], ph_data, ph_model, "phase (deg)"),
    ):
        ax.scatter(f[used], y[used], **style)
        if not used.all():
            ax.scatter(f[~used], y[~used], **out)
        ax.plot(dense, line, color="black", lw=1.2, label="fitted model", zorder=3)
        ax.set_ylabel(label)
    for ax, y, label in ((axes[2], res_mag, "residual (dB)"), (axes[3], res_ph, "residual (deg)")):
        ax.axhline(0.0, color="black", lw=0.8)
        ax.scatter(f[used], y[used], s=4, color="tab:blue")
        if not used.all():
            ax.scatter(f[~used], y[~used], s=8, color="tab:red", marker="x")
        finite = y[used]
        span = float(np.max(np.abs(finite))) if finite.size else 1.0
        ax.set_ylim(-1.1 * span - 1e-12, 1.1 * span + 1e-12)
        ax.set_ylabel(label)
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlim(f[0], f[-1])
        ax.grid(True, which="both", alpha=0.3)
        _log_ticks(ax)
    axes[0].legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("frequency (Hz)")
    p = result.estimate
    fig.suptitle(
        f"Fit of T_M → θ_M: J_M = {p.J_M:.4g}, J_L = {p.J_L:.4g}, K = {p.K:.4g} (n = {p.n:g})",
        fontsize=10,
    )
    return fig


def write_fit(
    stage: StagedOutput, result: FitResult, data_name: str, formats: Sequence[str],
    name: str = "fit",
) -> None:  # fmt: skip
    """Stage ``study.toml``, ``fit.json`` and ``fit.<fmt>``."""
    stage.write_text("study.toml", study_toml(result, data_name, name))
    stage.write_json("fit.json", fit_json(result, data_name))
    figure_files(stage, "fit", fit_figure(result), formats)
