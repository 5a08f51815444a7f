"""Figures of the design goals: the Pareto front of two soft goals with the designs marked,
and the files of the tuning folder that hold it (``pareto.csv``, ``fig_pareto.*``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

from srcdob.optimise.goals import GOALS

if TYPE_CHECKING:
    from srcdob.io import StagedOutput
    from srcdob.optimise.pareto import ParetoFront
    from srcdob.pipeline import Tuning

__all__ = ["design_marks", "pareto_csv", "pareto_figure", "stage_pareto"]

# (label, x, y) of a design drawn on the front, in the goals' units
Mark = tuple[str, float, float]
_STYLES: tuple[dict[str, Any], ...] = (
    {"marker": "*", "markersize": 13, "color": "tab:red"},
    {"marker": "s", "markersize": 8, "color": "tab:gray", "fillstyle": "none"},
    {"marker": "^", "markersize": 8, "color": "tab:blue", "fillstyle": "none"},
    {"marker": "D", "markersize": 7, "color": "tab:green", "fillstyle": "none"},
)


def _mathtext(text: str) -> str:
    """Symbols with subscripts in matplotlib's mathtext (θ_L, J_L)."""
    return text.replace("θ_L", r"$\theta_L$").replace("J_L", "$J_L$")


def _axis_label(goal: str) -> str:
    g = GOALS[goal]
    return _mathtext(f"{g.title} [{g.unit}]")


def design_marks(tuning: Tuning) -> list[Mark]:
    """The tuned robust design, the paper's gains and the tuned baseline, on the front's axes
    (each one design for the whole J_L range, as every point of the front); a design that
    breaks a hard goal says so in its label."""
    from srcdob.reports.goal_table import design_label, recommendation
    from srcdob.reports.report.text import design_name, paper_key

    front = tuning.pareto
    if front is None:
        return []
    marks: list[Mark] = []
    comparison = tuning.comparison
    robust = comparison.robust
    recommended = recommendation(tuning).kind == "robust"
    labelled = [
        (
            ("recommended: " if recommended else "")
            + f"{design_label(robust.controller, 'tuned')} (robust row)",
            robust,
        ),
        *[
            (design_name(d.controller, "paper", paper_key(d.label)), d)
            for d in comparison.paper(tuning.spec.controller)
        ],
        (f"baseline: {design_label(comparison.baseline.controller, 'tuned')}", comparison.baseline),
    ]
    for name, design in labelled:
        ev = design.evaluation
        if ev is None or ev.goals is None:
            continue
        count = len(ev.violated)
        label = f"{name}: breaks {count} hard goal{'s' * (count > 1)}" if count else name
        marks.append((label, ev.goals.shown(front.x_goal), ev.goals.shown(front.y_goal)))
    return marks


def pareto_figure(front: ParetoFront, marks: Sequence[Mark] = ()) -> Figure:
    """The front (line and points; x minimised with y capped), the points a cap left without
    a design (crosses, at their cap on the left edge), and the designs ``marks``."""
    fig = Figure(figsize=(7.0, 5.0))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.12, right=0.97, top=0.89, bottom=0.32)
    ax = fig.add_subplot(1, 1, 1)
    points = front.front()
    if points:
        ax.plot(
            [p.x for p in points],
            [p.y for p in points],
            "-o",
            color="black",
            markersize=4,
            linewidth=1.2,
            label="Pareto front (hard goals met)",
        )
    dominated = [p for p in front.points if p.feasible and p.dominated]
    if dominated:
        ax.plot(
            [p.x for p in dominated],
            [p.y for p in dominated],
            "o",
            color="0.6",
            markersize=4,
            label="dominated (a local optimum)",
        )
    infeasible = [p for p in front.points if not p.feasible and p.cap is not None]
    xs = [p.x for p in points] + [m[1] for m in marks]
    left = min(xs) if xs else 1.0
    if infeasible:
        ax.plot(
            [left] * len(infeasible),
            [float(p.cap or math.nan) for p in infeasible],
            "x",
            color="tab:red",
            markersize=8,
            label="cap no design meets",
        )
    for (label, x, y), style in zip(marks, _STYLES, strict=False):
        if math.isfinite(x) and math.isfinite(y):
            ax.plot([x], [y], linestyle="none", label=label, **style)
    ys = [p.y for p in points] + [m[2] for m in marks if math.isfinite(m[2]) and m[2] > 0]
    if ys and min(ys) > 0:
        ax.set_yscale("log")
    finite = [x for x in xs if math.isfinite(x)]
    if finite and min(finite) > 0:
        ax.set_xscale("log")  # the designs may lie a factor of several apart
        lo, hi = min(finite), max(finite)
        ax.set_xlim(lo / 1.08, hi * 1.08)
    ax.set_xlabel(_axis_label(front.x_goal))
    ax.set_ylabel(_axis_label(front.y_goal))
    ax.set_title(
        "Trade-off, one design for the whole $J_L$ range (worst case over $J_L$):\n"
        "the best of one goal with the other capped",
        fontsize=10,
    )
    for axis in (ax.xaxis, ax.yaxis):
        if axis.get_scale() == "log":
            axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(ScalarFormatter())
        axis.set_minor_formatter(NullFormatter())
    ax.grid(True, which="both", alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, loc="lower left", bbox_to_anchor=(0.1, 0.0))
    return fig


def pareto_csv(front: ParetoFront) -> str:
    """One line per point: the cap, both goals (their units), ω_C, ω_Q and the status."""
    x, y = front.x_goal, front.y_goal
    head = f"cap_{y},{x}_{GOALS[x].unit},{y}_{GOALS[y].unit},omega_C,omega_Q,status"
    lines = [head.replace("·", "")]
    for p in front.points:
        status = "infeasible" if not p.feasible else "dominated" if p.dominated else "front"
        cells = [p.cap, p.x, p.y, p.omega_C, p.omega_Q]
        lines.append(
            ",".join("" if c is None or not np.isfinite(c) else repr(float(c)) for c in cells)
            + f",{status}"
        )
    return "\n".join(lines) + "\n"


def stage_pareto(stage: StagedOutput, tuning: Tuning, formats: Sequence[str]) -> list[str]:
    """``pareto.csv`` and ``fig_pareto.<fmt>`` of a tuning with a front; their names."""
    from srcdob.reports.figures import figure_files

    front = tuning.pareto
    if front is None:
        return []
    stage.write_text("pareto.csv", pareto_csv(front))
    figure_files(stage, "fig_pareto", pareto_figure(front, design_marks(tuning)), formats)
    return ["pareto.csv", *(f"fig_pareto.{fmt}" for fmt in formats)]
