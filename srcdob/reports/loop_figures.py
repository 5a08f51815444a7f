"""Matplotlib figures of a loop (:class:`srcdob.pipeline.ComparedLoops`): the open loop ``L`` as
Bode and Nyquist plots with the margins marked, the disk margin against frequency, ``T`` and
``K S``, and the closed-loop poles over the J_L range; drawn as :mod:`srcdob.reports.figures`
draws (the same styles, canvas and fixed metadata)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import matplotlib as mpl
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, NullFormatter

from srcdob.errors import InputError
from srcdob.reports.figures import (
    _DESIGN_STYLES,
    _colour,
    _design_style,
    _figure,
    _log_ticks,
    _plain_label,
)

if TYPE_CHECKING:  # annotations only
    from srcdob.analysis import BodeSet, Curve, PoleSweep
    from srcdob.arrays import FloatArray
    from srcdob.margins import Margins

__all__ = ["disk_margin_figure", "loop_figure", "loop_views_figure", "poles_figure"]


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
    fig = Figure(figsize=(7.0, 5.4))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.11, right=0.98, top=0.91, bottom=0.1, hspace=0.3, wspace=0.3)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.35, 1.0))
    ax_mag, ax_ph = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[1, 0])
    ax_ny = fig.add_subplot(grid[:, 1])
    seen: list[str] = []
    scale = 2 * np.pi if hz else 1.0
    for c in data.curves:
        x = c.hz if hz else c.omega
        colour = _colour(c.group, seen)
        style: dict[str, Any] = {"color": colour, "linestyle": "-" if c.discrete else "--"}
        marks = _design_style(c.group, c.discrete)
        ax_mag.semilogx(x, c.magnitude_db, label=c.label, linewidth=1.3, **style, **marks)
        phase = _loop_phase(c)
        ax_ph.semilogx(x, phase, linewidth=1.3, **style, **marks)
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
        # the two that bound the stable gains: GM+ (the smallest above 1), GM− (the largest
        # below 1)
        above = [(g, w) for g, w in zip(m.gain_margins, m.gain_crossings, strict=False) if g > 1]
        below = [(g, w) for g, w in zip(m.gain_margins, m.gain_crossings, strict=False) if g < 1]
        bounding = [min(above, default=None), max(below, default=None)]
        for g, w in [b for b in bounding if b is not None]:
            if g > 0 and math.isfinite(g) and math.isfinite(w) and w > 0:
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
    ax_ny.set_title("Nyquist near −1 (dotted: radius 1/Ms)", fontsize=9)
    for ax in (ax_mag, ax_ph):
        _log_ticks(ax)
        ax.grid(True, which="major", alpha=0.35)
    ax_ny.grid(True, alpha=0.3)
    ax_mag.legend(fontsize=7, loc="best")
    return fig


def loop_views_figure(
    views: Sequence[BodeSet], ylim_db: tuple[float, float] | None = None, hz: bool = True
) -> Figure:
    """Magnitudes only, one panel per set of ``views`` (e.g. ``T`` and ``K S`` of
    :func:`srcdob.analysis.loop_views`), each curve styled by its group; ``ylim_db`` limits
    the first panel (dB)."""
    if not views or not all(v.curves for v in views):
        raise InputError("views", len(views), "nothing to plot")
    fig, axes = _figure(len(views), 2.3 + 2.2 * len(views))
    seen: list[str] = []
    for k, (ax, data) in enumerate(zip(axes, views, strict=True)):
        for c in data.curves:
            if not np.any(np.isfinite(c.magnitude_db)):
                continue  # e.g. the load encoder of a loop that reads only the motor angle
            x = c.hz if hz else c.omega
            dashed = "load encoder" in c.label or not c.discrete
            ax.semilogx(x, c.magnitude_db, label=c.label, color=_colour(c.group, seen),
                        linestyle="--" if dashed else "-", linewidth=1.3,
                        **_design_style(c.group, not dashed))  # fmt: skip
        ax.set_ylabel(f"|{data.quantity}| [dB]")
        ax.set_title(data.title, fontsize=10)
        if k == 0 and ylim_db is not None:
            ax.set_ylim(*ylim_db)
        _log_ticks(ax)
        ax.grid(True, which="major", alpha=0.35)
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("frequency [Hz]" if hz else "frequency [rad/s]")
    return fig


def disk_margin_figure(data: BodeSet, limit: float | None = None, hz: bool = True) -> Figure:
    """The disk margin against frequency, ``α(ω) = 1/|S − ½|`` (the magnitude of each curve
    of ``data``, :func:`srcdob.analysis.loop_views`), linear axis from 0 to 2.5 (α ≥ 2 is
    every gain from 0 to ∞), its minimum — the disk margin — marked; ``limit`` dotted."""
    if not data.curves:
        raise InputError("curves", data.key, "nothing to plot")
    fig, (ax,) = _figure(1, 3.9)
    seen: list[str] = []
    for c in data.curves:
        x = c.hz if hz else c.omega
        alpha = np.abs(c.response)
        colour = _colour(c.group, seen)
        ax.semilogx(x, alpha, label=c.label, color=colour, linewidth=1.3,
                    **_design_style(c.group, c.discrete))  # fmt: skip
        k = int(np.argmin(alpha))
        ax.plot([x[k]], [alpha[k]], marker="o", color=colour, markersize=6, zorder=5)
        ax.annotate(f"{alpha[k]:.2f}", (x[k], alpha[k]), textcoords="offset points",
                    xytext=(4, -11), fontsize=7, color=colour)  # fmt: skip
    if limit is not None:
        ax.axhline(limit, color="black", linestyle=":", linewidth=1.0, label="limit")
    ax.set_ylim(0.0, 2.5)
    ax.set_title(data.title)
    ax.set_ylabel(r"disk margin $\alpha(\omega) = 1/|S - 1/2|$")
    ax.set_xlabel("frequency [Hz]" if hz else "frequency [rad/s]")
    _log_ticks(ax)
    ax.grid(True, which="major", alpha=0.35)
    ax.legend(fontsize=7, loc="best")
    return fig


def poles_figure(
    sweeps: Sequence[PoleSweep],
    titles: Sequence[str],
    radius: float,
    *,
    decay: float | None = None,
    damping: float | None = None,
) -> Figure:
    """The closed-loop poles of each :class:`srcdob.analysis.PoleSweep` over its J_L samples
    in the upper half s-plane (rad/s; digital poles mapped by ``log(z)/T_s``), one panel per
    design, coloured by J_L; zoomed to ``|s| ≤ radius``. ``decay`` draws the decay-rate limit
    (Re s = −σ), ``damping`` the damping-ratio limit (a ray from 0)."""
    from matplotlib.colors import LogNorm

    if not sweeps or len(titles) != len(sweeps):
        raise InputError("sweeps", len(sweeps), "one title per design, at least one design")
    rows = (len(sweeps) + 1) // 2
    fig = Figure(figsize=(7.0, 0.9 + 2.9 * rows))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.1, right=0.86, top=1 - 0.35 / (0.9 + 2.9 * rows),
                        bottom=0.5 / (0.9 + 2.9 * rows), hspace=0.42, wspace=0.3)  # fmt: skip
    lo = min(float(np.min(sw.J_L)) for sw in sweeps)
    hi = max(float(np.max(sw.J_L)) for sw in sweeps)
    norm = LogNorm(vmin=lo, vmax=hi if hi > lo else lo * 1.0001)
    cmap = mpl.colormaps["viridis"]
    for k, (sw, title) in enumerate(zip(sweeps, titles, strict=True)):
        ax = fig.add_subplot(rows, 2, k + 1)
        J = np.repeat(sw.J_L[:, None], sw.poles.shape[1], axis=1).ravel()
        p = sw.poles.ravel()
        keep = np.isfinite(p) & (p.imag >= -1e-9) & (np.abs(p) <= radius)
        ax.scatter(p.real[keep], p.imag[keep], c=J[keep], cmap=cmap, norm=norm, s=7,
                   marker=_DESIGN_STYLES.get(sw.label, ("-", "o", 0))[1], linewidths=0)  # fmt: skip
        beyond = np.isfinite(sw.poles) & (sw.poles.imag >= -1e-9) & (np.abs(sw.poles) > radius)
        outside = int(np.max(np.sum(beyond, axis=1))) if beyond.size else 0
        ax.axvline(0.0, color="black", linewidth=0.8)
        if decay is not None and decay > 0:
            ax.axvline(-decay, color="black", linestyle=":", linewidth=0.9)
        if damping is not None and 0 < damping < 1:
            angle = math.acos(damping)
            ax.plot([0, -radius * math.cos(angle)], [0, radius * math.sin(angle)],
                    color="black", linestyle=":", linewidth=0.9)  # fmt: skip
        shown = p[keep]
        left = float(min(shown.real.min(), -0.05 * radius)) if shown.size else -radius
        ax.set_xlim(1.1 * left, -0.12 * left)
        ax.set_ylim(0.0, radius)
        note = f" ({outside} beyond)" if outside else ""
        ax.set_title(title + note, fontsize=8.5)
        ax.set_xlabel("Re s [1/s]", fontsize=8)
        ax.set_ylabel("Im s [rad/s]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    # the colour scale as vector bands, one per J_L sample (a colorbar would be a raster image)
    cax = fig.add_axes((0.89, 0.15, 0.025, 0.7))
    values = np.unique(np.concatenate([sw.J_L for sw in sweeps]))
    edges = np.sqrt(values[1:] * values[:-1]) if values.size > 1 else np.array([])
    edges = np.concatenate([[values[0] / 1.02], edges, [values[-1] * 1.02]])
    for k, v in enumerate(values):
        cax.axhspan(edges[k], edges[k + 1], color=cmap(norm(v)), linewidth=0)
    cax.set_yscale("log")
    cax.set_ylim(edges[0], edges[-1])
    cax.set_xticks([])
    cax.yaxis.tick_right()
    cax.yaxis.set_label_position("right")
    cax.yaxis.set_major_formatter(FuncFormatter(_plain_label))
    cax.yaxis.set_minor_formatter(NullFormatter())
    cax.set_yticks([float(f"{v:.2g}") for v in np.geomspace(values[0], values[-1], 4)])
    cax.set_ylabel(r"$J_L$ [kg·m²]", fontsize=8)
    cax.tick_params(labelsize=7)
    return fig
