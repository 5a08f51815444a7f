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
from matplotlib.ticker import FuncFormatter, NullFormatter, NullLocator

from srcdob.errors import InputError
from srcdob.io import StagedOutput
from srcdob.reports.fonts import use_shipped_fonts

if TYPE_CHECKING:  # annotations only
    from srcdob.analysis import BodeSet, Curve
    from srcdob.arrays import FloatArray
    from srcdob.simulate import SimulationResult

__all__ = [
    "FORMATS",
    "bode_figure",
    "figure_bytes",
    "figure_files",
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
    "tuned src+srcdob": "tab:purple",
    "tuned pid+dob": "tab:cyan",
    "src": "tab:purple",
    "pid": "tab:cyan",
    "nominal": "black",
    "plant": "tab:green",
    "true": "tab:green",
}
# the compared designs differ in style as well as colour (a grey print, a colour-blind reader):
# group -> (line style of a time response, marker of a frequency response, drawing order);
# the tuned design solid and on top
_DESIGN_STYLES: dict[str, tuple[Any, str, float]] = {
    "tuned src+srcdob": ("-", "o", 4.0),
    "src+srcdob": ((0, (5, 2)), "s", 3.0),
    "src+srcdob (conclusion)": ((0, (3, 1, 1, 1)), "D", 3.0),
    "pid+dob": ((0, (6, 2, 1, 2)), "^", 2.5),
    "tuned pid+dob": ((0, (1, 1.2)), "v", 2.5),
}
_MARKEVERY = 0.09  # a marker every 9 % of the axes' diagonal, whatever the grid's density


def _design_style(group: str, discrete: bool = True) -> dict[str, Any]:
    """Marker (every few centimetres) and drawing order of a frequency response of a design."""
    if group not in _DESIGN_STYLES:
        return {}
    _, marker, order = _DESIGN_STYLES[group]
    return {
        "marker": marker,
        "markevery": _MARKEVERY,
        "markersize": 3.6 if discrete else 3.0,
        "markerfacecolor": "white" if not discrete else None,
        "zorder": order,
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


def _phase(c: Curve, partner: Curve | None = None) -> FloatArray:
    """Unwrapped phase, shifted by whole turns so that it starts in (−225°, 135°] (a double
    integrator reads −180°; ``angle`` returns +180° for a negative real); a digital curve
    with a continuous ``partner`` (the same loop, ideal) is shifted instead to the turn
    nearest to the partner's phase at its first frequency, so that the two are read on the
    same branch and differ only by what sampling changes."""
    phase = c.phase_deg
    if not phase.size:
        return phase
    if partner is not None and partner.omega.size:
        ref = float(np.interp(c.omega[0], partner.omega, _phase(partner)))
        turns = round((ref - float(phase[0])) / 360.0)
        return np.asarray(phase + 360.0 * turns)
    turns = math.floor((135.0 - float(phase[0])) / 360.0)
    return np.asarray(phase + 360.0 * turns)


def _partners(curves: Sequence[Curve]) -> dict[int, Curve]:
    """For each digital curve (by index), the continuous curve of the same group."""
    out: dict[int, Curve] = {}
    for k, c in enumerate(curves):
        if c.discrete:
            match = next((d for d in curves if d.group == c.group and not d.discrete), None)
            if match is not None:
                out[k] = match
    return out


def _plain_label(x: float, _pos: int | None = None) -> str:
    return f"{x:g}"


def _log_ticks(ax: Axes) -> None:
    # plain labels (0.01, 1, 100) and no minor ticks: mathtext labels such as 10^{-2} and the
    # minor ticks (each a Tick object, drawn as paths) are most of the cost of a save; the
    # major grid marks the decades (a module function, not a lambda: figures pickle)
    ax.xaxis.set_major_formatter(FuncFormatter(_plain_label))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_minor_formatter(NullFormatter())


def bode_figure(
    data: BodeSet,
    hz: bool = True,
    xlim: tuple[float, float] | None = None,
    bound: tuple[float, str] | None = None,
) -> Figure:
    """Magnitude (dB) and phase (deg) of every curve of ``data`` against frequency.

    One line per curve on each axis; dashed for continuous, solid for digital.  The magnitude
    axis spans at most 200 dB below the largest value (or ``data.ylim_db``); ``xlim`` (in the
    x unit) zooms; ``bound`` = (dB, legend text) draws a goal's bound on the magnitude, dotted
    (the Ms limit on |S|).
    """
    if not data.curves:
        raise InputError("curves", data.key, "nothing to plot")
    fig, (ax_mag, ax_ph) = _figure(2, 5.6)
    seen: list[str] = []
    shown: list[FloatArray] = []
    partners = _partners(data.curves)
    for k, c in enumerate(data.curves):
        x = c.hz if hz else c.omega
        style = {
            "color": _colour(c.group, seen),
            "linestyle": "-" if c.discrete else "--",
            "linewidth": 1.4 if c.discrete else 1.1,
            **_design_style(c.group, c.discrete),
        }
        mag = c.magnitude_db
        ax_mag.semilogx(x, mag, label=c.label, **style)
        ax_ph.semilogx(x, _phase(c, partners.get(k)), label=c.label, **style)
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
    if bound is not None:
        ax_mag.axhline(bound[0], color="black", linestyle=":", linewidth=1.0, label=bound[1])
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


def _results_style(
    results: Sequence[SimulationResult], names: Mapping[str, str] | None = None
) -> list[dict[str, Any]]:
    """Colour, line style and label of each run: the ideal continuous loop dashed beside its
    digital run; otherwise each compared design its own line style (tuned solid, on top)."""
    seen: list[str] = []
    styles: list[dict[str, Any]] = []
    names = names or {}
    with_continuous = any(res.controller.endswith("(continuous)") for res in results)
    for res in results:
        continuous = res.controller.endswith("(continuous)")
        group = res.controller.removesuffix(" (continuous)")
        dash, _, order = _DESIGN_STYLES.get(group, ("-", "", 2.0))
        if with_continuous:
            dash = "--" if continuous else "-"
        label = names.get(group, group) + (" (continuous)" if continuous else "")
        styles.append(
            {
                "color": _colour(group, seen),
                "linestyle": dash,
                "linewidth": 1.1 if continuous else (1.8 if order >= 4 else 1.3),
                "label": label,
                "zorder": order,
            }
        )
    return styles


_POINTS = 1200  # buckets of a time signal as drawn (each keeps its minimum and maximum)


def _drawn(
    t: FloatArray, y: FloatArray, window: tuple[float, float] | None = None
) -> tuple[FloatArray, FloatArray]:
    """A time signal as drawn: the samples inside ``window``, then at most 2·:data:`_POINTS`
    of them, each bucket's minimum and maximum in time order, so that every peak a reader
    could see at the figure's resolution is kept (and the vector file stays small)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if window is not None:
        lo, hi = window
        step = float(t[1] - t[0]) if t.size > 1 else 0.0
        inside = (t >= lo - step) & (t <= hi + step)
        t, y = t[inside], y[inside]
    if t.size <= 2 * _POINTS:
        return t, y
    size = -(-t.size // _POINTS)  # samples per bucket
    count = t.size // size
    blocks = y[: count * size].reshape(count, size)
    start = np.arange(count) * size
    lo, hi = start + np.argmin(blocks, axis=1), start + np.argmax(blocks, axis=1)
    index = np.unique(np.concatenate([lo, hi, np.arange(count * size, t.size), [0]]))
    return t[index], y[index]


def _num(x: float) -> str:
    """3 significant digits, a power of ten in mathtext (``$1.31\\times10^{3}$``)."""
    text = f"{x:.3g}"
    if "e" not in text:
        return text
    mantissa, exponent = text.split("e")
    return rf"${mantissa}\times10^{{{int(exponent)}}}$"


def _check(results: Sequence[SimulationResult]) -> None:
    if not results:
        raise InputError("results", len(results), "nothing to plot")


def _zoomed(
    ax: Axes, results: Sequence[SimulationResult], signal: Any, window: tuple[float, float]
) -> None:
    """Limit ``ax`` to the time ``window`` and to the range the signals take inside it."""
    lo, hi = window
    values = []
    for res in results:
        inside = (res.t >= lo) & (res.t <= hi)
        values.append(np.asarray(signal(res))[inside])
    data = np.concatenate(values) if values else np.array([])
    data = data[np.isfinite(data)]
    ax.set_xlim(lo, hi)
    if data.size:
        top, bottom = float(data.max()), float(data.min())
        pad = 0.06 * (top - bottom) if top > bottom else max(abs(top), 1e-12) * 0.1
        ax.set_ylim(bottom - pad, top + pad)


def time_response_figure(
    results: Sequence[SimulationResult],
    title: str,
    *,
    zoom: tuple[float, float] | None = None,
    names: Mapping[str, str] | None = None,
) -> Figure:
    """Figs. 11, 12: load angle θ_L (mrad) and applied motor torque T_M against time; with
    ``zoom`` (a time window in s) a second column shows that window at full scale.
    ``names`` maps a controller label to the name shown in the legend."""
    _check(results)
    if zoom is None:
        fig, axes = _figure(2, 5.2)
        columns = [(axes[0], axes[1])]
    else:
        fig = Figure(figsize=(7.0, 5.4))
        FigureCanvasAgg(fig)
        fig.subplots_adjust(left=0.1, right=0.98, top=0.9, bottom=0.1, hspace=0.28, wspace=0.26)
        grid = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.25))
        columns = [
            (fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[1, 0])),
            (fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, 1])),
        ]
    styles = _results_style(results, names)
    for k, (ax_th, ax_T) in enumerate(columns):
        window = zoom if k else None
        for res, style in zip(results, styles, strict=True):
            ax_th.plot(*_drawn(res.t, 1e3 * res.theta_L, window), **style)
            ax_T.plot(*_drawn(res.t, res.T_M, window), **style)
        ax_T.set_xlabel("time [s]")
        for ax in (ax_th, ax_T):
            ax.grid(True, alpha=0.3)
    (ax_th, ax_T) = columns[0]
    ax_th.set_ylabel(r"load angle $\theta_L$ [mrad]")
    ax_T.set_ylabel(r"motor torque $T_M$ [N·m]")
    if zoom is None:
        ax_th.set_title(title)
        ax_th.legend(fontsize=8, loc="best")
    else:
        fig.suptitle(title, fontsize=11)
        z_th, z_T = columns[1]
        _zoomed(z_th, results, lambda res: 1e3 * res.theta_L, zoom)
        _zoomed(z_T, results, lambda res: res.T_M, zoom)
        z_th.set_title(f"zoom: {zoom[0]:.3g}–{zoom[1]:.3g} s", fontsize=9)
        ax_th.set_title("whole run", fontsize=9)
        z_th.legend(fontsize=7, loc="best")
    return fig


def tracking_figure(
    results: Sequence[SimulationResult],
    title: str,
    *,
    zoom: tuple[float, float] | None = None,
    torque_limit: float | None = None,
    torque: bool = False,
    names: Mapping[str, str] | None = None,
) -> Figure:
    """Fig. 13: the reference θ_L^ref and each controller's load angle θ_L (rad); with
    ``zoom`` (a time window) a second panel shows it at full scale; with ``torque`` (or a
    ``torque_limit``, N·m, drawn as ±limit) a panel of the applied motor torque T_M."""
    _check(results)
    panels = 1 + (zoom is not None) + (torque or torque_limit is not None)
    fig, axes = _figure(panels, 3.4 + 2.4 * (panels - 1))
    first = results[0]
    styles = _results_style(results, names)
    angle_axes = axes[: 1 + (zoom is not None)]
    for k, ax in enumerate(angle_axes):
        window = zoom if k else None
        ax.plot(*_drawn(first.t, first.r, window), color="black", linewidth=2.4, alpha=0.35,
                label=r"reference $\theta_L^{\mathrm{ref}}$")  # fmt: skip
        for res, style in zip(results, styles, strict=True):
            ax.plot(*_drawn(res.t, res.theta_L, window), **style)
        ax.set_ylabel("load angle [rad]")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(title)
    axes[0].legend(fontsize=8, loc="best")
    if zoom is not None:
        _zoomed(
            axes[1], [first, *results], lambda res: res.theta_L if res is not first else res.r, zoom
        )
        axes[1].set_title(f"zoom: {zoom[0]:.3g}–{zoom[1]:.3g} s", fontsize=9)
    if torque or torque_limit is not None:
        ax_T = axes[-1]
        for res, style in zip(results, styles, strict=True):
            ax_T.plot(*_drawn(res.t, res.T_M), **style)
        if torque_limit is not None:
            for sign in (1, -1):
                ax_T.axhline(sign * torque_limit, color="black", linestyle=":", linewidth=1.0,
                             label="torque limit" if sign > 0 else None)  # fmt: skip
            ax_T.legend(fontsize=7, loc="best")
        ax_T.set_ylabel(r"motor torque $T_M$ [N·m]")
        ax_T.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    return fig


def tracking_error_figure(
    results: Sequence[SimulationResult], title: str, *, names: Mapping[str, str] | None = None
) -> Figure:
    """Fig. 14: the load-angle error ``θ_L^ref − θ_L`` (mrad), RMS in the legend."""
    _check(results)
    fig, (ax,) = _figure(1, 3.8)
    for res, style in zip(results, _results_style(results, names), strict=True):
        label = f"{style['label']} (RMS {_num(1e3 * res.rms_error)} mrad)"
        ax.plot(*_drawn(res.t, 1e3 * res.e_L), **{**style, "label": label})
    ax.set_title(title)
    ax.set_ylabel(r"error $\theta_L^{\mathrm{ref}} - \theta_L$ [mrad]")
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
    *,
    names: Mapping[str, str] | None = None,
) -> Figure:
    """Robustness metrics of several controllers against one plant parameter (log axis).

    ``values[name]`` are the parameter samples of controller ``name`` and
    ``metrics[name][key]`` the metric there, for the keys of :data:`SWEEP_METRICS`;
    ``limits[key]`` draws a constraint as a dotted black line.  Unstable samples should carry
    NaN (they leave a gap).
    """
    if not values:
        raise InputError("values", values, "nothing to plot")
    fig = Figure(figsize=(7.0, 6.2))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.11, right=0.98, top=0.93, bottom=0.09, hspace=0.38, wspace=0.3)
    seen: list[str] = []
    lo = min(float(np.min(x)) for x in values.values())
    hi = max(float(np.max(x)) for x in values.values())
    for i, (key, (label, log)) in enumerate(SWEEP_METRICS.items()):
        ax = fig.add_subplot(3, 2, i + 1)
        for name, x in values.items():
            dash, marker, order = _DESIGN_STYLES.get(name, ("-", ".", 2.0))
            ax.plot(x, metrics[name][key], color=_colour(name, seen),
                    label=(names or {}).get(name, name), marker=marker, markersize=3.5,
                    linestyle=dash, zorder=order)  # fmt: skip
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
    use_shipped_fonts()  # the same glyphs whatever the machine's fonts and font cache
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
