"""Matplotlib figures of the analysis and simulations (Figs. 4, 8–14); functions return Figures.

Figures are built on the object-oriented API with the Agg canvas (never shown) and saved with
fixed metadata so that reruns are byte-identical (:func:`figure_bytes`).  Colours follow the
curve's group (controller or plant); continuous-time responses are dashed, digital ones solid.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from srcdob.errors import InputError
from srcdob.io import StagedOutput

if TYPE_CHECKING:  # annotations only
    from srcdob.analysis import BodeSet, Curve
    from srcdob.arrays import FloatArray
    from srcdob.margins import Margins
    from srcdob.simulate import SimulationResult

__all__ = [
    "FORMATS",
    "bode_figure",
    "figure_bytes",
    "figure_files",
    "loop_figure",
    "sweep_figure",
    "time_response_figure",
    "tracking_error_figure",
    "tracking_figure",
]

FORMATS = ("png", "svg", "pdf")

_COLOURS = {
    "src+srcdob": "tab:red",
    "src+srcdob (conclusion)": "tab:orange",
    "pid+dob": "tab:blue",
    "src": "tab:purple",
    "pid": "tab:cyan",
    "nominal": "black",
    "plant": "tab:green",
    "true": "tab:green",
}
_FALLBACK = ("tab:brown", "tab:pink", "tab:olive", "tab:gray")
_METADATA: dict[str, dict[str, None]] = {
    "png": {"Software": None},
    "pdf": {"Creator": None, "Producer": None, "CreationDate": None},
    "svg": {"Date": None},
}


def _colour(group: str, seen: list[str]) -> str:
    if group in _COLOURS:
        return _COLOURS[group]
    if group not in seen:
        seen.append(group)
    return _FALLBACK[seen.index(group) % len(_FALLBACK)]


def _figure(rows: int, height: float) -> tuple[Figure, list[Axes]]:
    # fixed margins: a layout engine would re-measure every tick label on each save (slow)
    fig = Figure(figsize=(7.0, height))
    FigureCanvasAgg(fig)
    # margins in inches (title above, tick and axis labels below), whatever the height
    fig.subplots_adjust(
        left=0.12, right=0.97, top=1 - 0.36 / height, bottom=0.55 / height, hspace=0.25
    )
    axes = [fig.add_subplot(rows, 1, i + 1) for i in range(rows)]
    return fig, axes


def _phase(c: Curve) -> FloatArray:
    """Unwrapped phase, shifted by a turn when it starts above 135° so that a double
    integrator reads −180° (``angle`` returns +180° for a negative real)."""
    phase = c.phase_deg
    if phase.size and phase[0] > 135.0:
        phase = phase - 360.0
    return phase


def _plain_label(x: float, _pos: int | None = None) -> str:
    return f"{x:g}"


def _log_ticks(ax: Axes) -> None:
    # plain labels (0.01, 1, 100) and minor ticks at 2 and 5 only: mathtext labels such as
    # 10^{-2} and the eight minor ticks per decade are most of the cost of a save (a module
    # function, not a lambda: the figure must pickle to be rendered by the worker)
    ax.xaxis.set_major_formatter(FuncFormatter(_plain_label))
    ax.xaxis.set_minor_locator(LogLocator(base=10.0, subs=(2.0, 5.0)))
    ax.xaxis.set_minor_formatter(NullFormatter())


def bode_figure(data: BodeSet, hz: bool = True, xlim: tuple[float, float] | None = None) -> Figure:
    """Magnitude (dB) and phase (deg) of every curve of ``data`` against frequency.

    One line per curve on each axis; dashed for continuous, solid for digital.  The magnitude
    axis spans at most 200 dB below the largest value (or ``data.ylim_db``); ``xlim`` (in the
    x unit) zooms.
    """
    if not data.curves:
        raise InputError("curves", data.key, "nothing to plot")
    fig, (ax_mag, ax_ph) = _figure(2, 5.6)
    seen: list[str] = []
    shown: list[FloatArray] = []
    for c in data.curves:
        x = c.hz if hz else c.omega
        style = {
            "color": _colour(c.group, seen),
            "linestyle": "-" if c.discrete else "--",
            "linewidth": 1.4 if c.discrete else 1.1,
        }
        mag = c.magnitude_db
        ax_mag.semilogx(x, mag, label=c.label, **style)
        ax_ph.semilogx(x, _phase(c), label=c.label, **style)
        inside = (
            np.isfinite(mag) if xlim is None else np.isfinite(mag) & (x >= xlim[0]) & (x <= xlim[1])
        )
        shown.append(mag[inside])
    values = np.concatenate(shown)
    if data.ylim_db is not None:
        ax_mag.set_ylim(*data.ylim_db)
    elif values.size:
        top = float(values.max())
        ax_mag.set_ylim(max(float(values.min()), top - 200) - 5, top + 10)
    ax_mag.set_title(data.title)
    ax_mag.set_ylabel(f"|{data.quantity}| [dB]")
    ax_ph.set_ylabel("phase [deg]")
    ax_ph.set_xlabel("frequency [Hz]" if hz else "frequency [rad/s]")
    for ax in (ax_mag, ax_ph):
        _log_ticks(ax)
        if xlim is not None:
            ax.set_xlim(*xlim)
        ax.grid(True, which="major", alpha=0.35)
        ax.grid(True, which="minor", alpha=0.12)
    ax_mag.legend(fontsize=7, loc="best")
    return fig


def _loop_phase(c: Curve) -> FloatArray:
    """The unwrapped phase of ``L`` shifted by whole turns so that it lies in (−360°, 0°] at
    the gain crossover (|L| = 1; the first point without one), where the −180° line and the
    phase margin are read."""
    phase = c.phase_deg
    if not phase.size:
        return phase
    mag = np.abs(c.response)
    above = np.flatnonzero(np.isfinite(mag) & (mag >= 1.0))
    at = int(above[-1]) if above.size else 0
    turns = math.floor(phase[at] / 360.0)
    return np.asarray(phase - 360.0 * (turns + 1 if phase[at] - 360.0 * turns > 0 else turns))


def loop_figure(
    data: BodeSet, margins: Mapping[str, Margins] | None = None, hz: bool = True
) -> Figure:
    """The loop transfer ``L`` (:func:`srcdob.analysis.open_loop`) as a Bode plot and a Nyquist
    plot, with each curve's margins marked where ``margins`` (keyed by the curve's group, the
    controller label) gives them: the phase margin at the gain crossover, the gain margins at
    the phase crossovers, and on the Nyquist plot the critical point −1 and the circle of
    radius 1/Ms about it that the curve touches (the peak sensitivity)."""
    if not data.curves:
        raise InputError("curves", data.key, "nothing to plot")
    margins = margins or {}
    fig = Figure(figsize=(7.0, 9.0))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.12, right=0.97, top=0.95, bottom=0.06, hspace=0.32)
    grid = fig.add_gridspec(3, 1, height_ratios=(1.0, 1.0, 1.4))
    ax_mag, ax_ph, ax_ny = (fig.add_subplot(grid[i]) for i in range(3))
    seen: list[str] = []
    scale = 2 * np.pi if hz else 1.0
    for c in data.curves:
        x = c.hz if hz else c.omega
        colour = _colour(c.group, seen)
        style: dict[str, Any] = {"color": colour, "linestyle": "-" if c.discrete else "--"}
        ax_mag.semilogx(x, c.magnitude_db, label=c.label, linewidth=1.3, **style)
        phase = _loop_phase(c)
        ax_ph.semilogx(x, phase, linewidth=1.3, **style)
        ax_ny.plot(c.response.real, c.response.imag, linewidth=1.2, label=c.label, **style)
        m = margins.get(c.group)
        if m is None or not m.stable or not c.discrete:
            continue
        if math.isfinite(m.phase_margin_freq) and m.phase_margin_freq > 0:
            xc = m.phase_margin_freq / scale
            ax_ph.plot([xc, xc], [-180.0, -180.0 + m.phase_margin_deg], color=colour, lw=2.2)
            ax_ph.annotate(
                f"PM {m.phase_margin_deg:.1f}°", (xc, -180.0 + m.phase_margin_deg),
                textcoords="offset points", xytext=(4, 4), fontsize=7, color=colour,
            )  # fmt: skip
        for g, w in zip(m.gain_margins, m.gain_crossings, strict=False):
            if g > 0 and math.isfinite(g) and w > 0:
                xg = w / scale
                ax_mag.plot([xg, xg], [0.0, -20 * math.log10(g)], color=colour, lw=2.2)
                ax_mag.annotate(
                    f"GM {20 * math.log10(g):+.1f} dB", (xg, -20 * math.log10(g)),
                    textcoords="offset points", xytext=(4, -10), fontsize=7, color=colour,
                )  # fmt: skip
        if math.isfinite(m.Ms) and m.Ms > 0:
            t = np.linspace(0.0, 2 * np.pi, 181)
            r = 1.0 / m.Ms
            ax_ny.plot(-1 + r * np.cos(t), r * np.sin(t), color=colour, lw=0.8, linestyle=":")
    ax_mag.set_ylim(-60.0, 80.0)  # where the margins are: the crossovers of |L| = 1
    ax_mag.axhline(0.0, color="black", lw=0.7)
    ax_ph.axhline(-180.0, color="black", lw=0.7)
    ax_ny.plot([-1.0], [0.0], marker="+", color="black", markersize=9)
    ax_ny.set_xlim(-3.0, 1.5)
    ax_ny.set_ylim(-2.25, 2.25)
    ax_ny.set_aspect("equal", adjustable="box")
    ax_mag.set_title(data.title)
    ax_mag.set_ylabel(f"|{data.quantity}| [dB]")
    ax_ph.set_ylabel("phase [deg]")
    ax_ph.set_xlabel("frequency [Hz]" if hz else "frequency [rad/s]")
    ax_ny.set_xlabel(f"Re {data.quantity}")
    ax_ny.set_ylabel(f"Im {data.quantity}")
    ax_ny.set_title("Nyquist near −1 (dotted: the circle of radius 1/Ms)", fontsize=9)
    for ax in (ax_mag, ax_ph):
        _log_ticks(ax)
        ax.grid(True, which="major", alpha=0.35)
    ax_ny.grid(True, alpha=0.3)
    ax_mag.legend(fontsize=7, loc="best")
    return fig


def _results_style(results: Sequence[SimulationResult]) -> list[dict[str, Any]]:
    seen: list[str] = []
    styles: list[dict[str, Any]] = []
    for res in results:
        continuous = res.controller.endswith("(continuous)")
        group = res.controller.removesuffix(" (continuous)")
        styles.append(
            {
                "color": _colour(group, seen),
                "linestyle": "--" if continuous else "-",
                "linewidth": 1.1 if continuous else 1.4,
                "label": res.controller,
            }
        )
    return styles


def _check(results: Sequence[SimulationResult]) -> None:
    if not results:
        raise InputError("results", len(results), "nothing to plot")


def time_response_figure(results: Sequence[SimulationResult], title: str) -> Figure:
    """Figs. 11, 12: load angle θ_L (mrad) and applied motor torque T_M against time."""
    _check(results)
    fig, (ax_th, ax_T) = _figure(2, 5.2)
    for res, style in zip(results, _results_style(results), strict=True):
        ax_th.plot(res.t, 1e3 * res.theta_L, **style)
        ax_T.plot(res.t, res.T_M, **style)
    ax_th.set_title(title)
    ax_th.set_ylabel("load angle θ_L [mrad]")
    ax_T.set_ylabel("motor torque T_M [N·m]")
    ax_T.set_xlabel("time [s]")
    for ax in (ax_th, ax_T):
        ax.grid(True, alpha=0.3)
    ax_th.legend(fontsize=8, loc="best")
    return fig


def tracking_figure(results: Sequence[SimulationResult], title: str) -> Figure:
    """Fig. 13: the reference θ_L^ref and each controller's load angle θ_L (rad)."""
    _check(results)
    fig, (ax,) = _figure(1, 3.8)
    first = results[0]
    ax.plot(first.t, first.r, color="black", linewidth=2.4, alpha=0.35, label="reference θ_L^ref")
    for res, style in zip(results, _results_style(results), strict=True):
        ax.plot(res.t, res.theta_L, **style)
    ax.set_title(title)
    ax.set_ylabel("load angle [rad]")
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


def tracking_error_figure(results: Sequence[SimulationResult], title: str) -> Figure:
    """Fig. 14: the load-angle error ``θ_L^ref − θ_L`` (mrad), RMS in the legend."""
    _check(results)
    fig, (ax,) = _figure(1, 3.8)
    for res, style in zip(results, _results_style(results), strict=True):
        label = f"{res.controller} (RMS {1e3 * res.rms_error:.3g} mrad)"
        ax.plot(res.t, 1e3 * res.e_L, **{**style, "label": label})
    ax.set_title(title)
    ax.set_ylabel("error θ_L^ref − θ_L [mrad]")
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


# metric key -> (axis label, log scale)
SWEEP_METRICS: dict[str, tuple[str, bool]] = {
    "Ms": ("peak sensitivity Ms", False),
    "disk_margin": ("disk margin α", False),
    "gain_margin_dB": ("gain margin [dB]", False),
    "phase_margin_deg": ("phase margin [deg]", False),
    "decay_rate": ("min decay rate [1/s]", True),
    "damping": ("min damping ratio ζ", False),
}


def sweep_figure(
    parameter: str,
    values: dict[str, FloatArray],
    metrics: dict[str, dict[str, FloatArray]],
    limits: dict[str, float] | None = None,
    title: str = "",
) -> Figure:
    """Robustness metrics of several controllers against one plant parameter (log axis).

    ``values[name]`` are the parameter samples of controller ``name`` and
    ``metrics[name][key]`` the metric there, for the keys of :data:`SWEEP_METRICS`;
    ``limits[key]`` draws a constraint as a dotted black line.  Unstable samples should carry
    NaN (they leave a gap).
    """
    if not values:
        raise InputError("values", values, "nothing to plot")
    fig = Figure(figsize=(7.0, 7.5))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.11, right=0.98, top=0.94, bottom=0.08, hspace=0.35, wspace=0.3)
    seen: list[str] = []
    lo = min(float(np.min(x)) for x in values.values())
    hi = max(float(np.max(x)) for x in values.values())
    for i, (key, (label, log)) in enumerate(SWEEP_METRICS.items()):
        ax = fig.add_subplot(3, 2, i + 1)
        for name, x in values.items():
            ax.plot(x, metrics[name][key], color=_colour(name, seen), label=name, marker=".")
        if limits and key in limits:
            ax.axhline(limits[key], color="black", linestyle=":", linewidth=1.0, label="limit")
        ax.set_xscale("log")
        shown = np.concatenate([np.ravel(metrics[name][key]) for name in values])
        shown = shown[np.isfinite(shown)]
        if log and shown.size and bool(np.all(shown > 0)):  # an unstable loop decays below 0
            ax.set_yscale("log")
        if not shown.size:  # every sample unstable (NaN): nothing sets the J_L axis's limits
            ax.set_xlim(lo / 1.1, hi * 1.1)
            ax.text(0.5, 0.3, "unstable at every sample", transform=ax.transAxes, ha="center")
        _log_ticks(ax)
        # a range of J_L is often less than a decade: label a few values inside it
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xticks([float(f"{v:.2g}") for v in np.geomspace(lo, hi, 5)])
        ax.set_ylabel(label, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        if i >= 4:
            ax.set_xlabel(parameter)
        if i == 0:
            ax.legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title, fontsize=11)
    return fig


def figure_bytes(fig: Figure, fmt: str) -> bytes:
    """The figure as PNG, SVG or PDF bytes, identical on every run (fixed metadata and salt)."""
    if fmt not in FORMATS:
        raise InputError("format", fmt, f"choose from {', '.join(FORMATS)}")
    buffer = io.BytesIO()
    # SVG element ids are hashed from a salt; fixing it makes reruns byte-identical
    with mpl.rc_context({"svg.hashsalt": "srcdob", "svg.fonttype": "path"}):
        fig.savefig(buffer, format=fmt, dpi=120, metadata=_METADATA[fmt])
    return buffer.getvalue()


def figure_files(stage: StagedOutput, stem: str, fig: Figure, formats: Sequence[str]) -> None:
    """Stage ``stem.<fmt>`` for each of ``formats`` (the bytes of :func:`figure_bytes`)."""
    wanted = list(dict.fromkeys(formats))
    for fmt in wanted:
        if fmt not in FORMATS:
            raise InputError("format", fmt, f"choose from {', '.join(FORMATS)}")
    for fmt in wanted:
        stage.write_bytes(f"{stem}.{fmt}", figure_bytes(fig, fmt))
