"""Section 7, the time responses (Figs. 11–14 analogues)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from srcdob.reports.document import Block
from srcdob.reports.report import text as t
from srcdob.reports.report.context import Context
from srcdob.reports.report.text import fmt

if TYPE_CHECKING:
    from srcdob.simulate import SimulationResult

# values of the table below this fraction of its largest peak error print as 0
ZERO_FRACTION = 1e-6
# a response has settled when it stays within this fraction of its largest excursion
SETTLED = 0.02


def step_window(results: Sequence[SimulationResult]) -> tuple[float, float] | None:
    """The time window of a disturbance step where the responses move: from a little before
    the step to a little after the slowest load angle has settled (within 2 % of its largest
    excursion from its final value); ``None`` without a step, or when a response has not
    settled before the end of the run (a zoom would show the whole run)."""
    first = results[0]
    d = np.abs(first.d_M) + np.abs(first.d_L)
    moved = np.flatnonzero(d > 0)
    if not moved.size:
        return None
    t0 = float(first.t[moved[0]])
    end = t0
    for res in results:
        x = res.theta_L - res.theta_L[-1]
        peak = float(np.max(np.abs(x)))
        if peak == 0 or not np.isfinite(peak):
            continue
        outside = np.flatnonzero(np.abs(x) > SETTLED * peak)
        if outside.size and outside[-1] >= 0.95 * (x.size - 1):
            return None  # still moving at the end of the run
        end = max(end, float(res.t[outside[-1]]) if outside.size else t0)
    span = max(end - t0, 50 * float(first.t[1] - first.t[0]))
    lo, hi = t0 - 0.08 * span, min(float(first.t[-1]), t0 + 1.25 * span)
    return (max(float(first.t[0]), lo), hi)


def build_simulation(ctx: Context) -> None:
    from srcdob.reports.figures import (
        time_response_figure,
        tracking_error_figure,
        tracking_figure,
    )

    sim = ctx.r.simulation
    if sim is None:
        ctx.section("simulation", "Time responses", [t.p("The simulate stage was not run.")])
        return
    # the tuned robust design and the tuned baseline, run by the compare stage
    tuned: dict[str, list[SimulationResult]] = {}
    if ctx.r.tuned is not None and ctx.r.tuned.simulation is not None and ctx.tuned_apart:
        for scenario, results in ctx.r.tuned.simulation.runs:
            tuned[scenario.name] = list(results)
    lo, hi = ctx.study.range_of("J_L")
    keys = [res.controller for results in tuned.values() for res in results]
    keys = list(dict.fromkeys(keys + [res.controller for _, rs in sim.runs for res in rs]))
    names = {ctx.style_key(key): name for key, name in ctx.names(keys).items()}
    limit = ctx.study.implementation.torque_limit
    blocks: list[Block] = [
        t.p(
            "The digital controllers on the exact ZOH plant, on ",
            t.true_plant_text(sim.true_plant.J_L, ctx.study.plant.J_L, sim.true_plant_rule, lo, hi),
            ". Designs: " + ", ".join(dict.fromkeys(names.values())) + ". The step responses "
            "show the whole run and, beside it, the window where the responses move.",
        )
    ]
    rows: list[list[Any]] = []
    captions = {
        "motor-step": ("fig-motor-step", "Motor-side step disturbance d_M", "Fig. 11"),
        "load-step": ("fig-load-step", "Load-side step disturbance d_L", "Fig. 12"),
    }
    all_runs: list[tuple[str, list[SimulationResult]]] = []
    for scenario, results in sim.runs:
        runs = tuned.get(scenario.name, []) + list(results)
        # drawn under the style of whose gains they are (the tuned ones where the analysed
        # designs are tuned)
        runs = [dataclasses.replace(res, controller=ctx.style_key(res.controller)) for res in runs]
        all_runs.append((scenario.name, runs))
        if scenario.name in captions:
            ident, what, paper = captions[scenario.name]
            size = float(np.max(np.abs(runs[0].d_M if "d_M" in what else runs[0].d_L)))
            moved = np.flatnonzero(np.abs(runs[0].d_M) + np.abs(runs[0].d_L) > 0)
            at = float(runs[0].t[moved[0]]) if moved.size else 0.0
            window = step_window(runs)
            zoom = (
                f" Right: {fmt(window[0], 3)}–{fmt(window[1], 3)} s, until the slowest load "
                "angle has settled within 2 % of its largest excursion."
                if window
                else " A response has not settled by the end of the run."
            )
            title = f"{what.replace('d_M', '$d_M$').replace('d_L', '$d_L$')} = {fmt(size)} N·m"
            blocks.append(
                t.fig(
                    ident,
                    time_response_figure(runs, title, zoom=window, names=names),
                    [
                        f"{what} = {fmt(size)} N·m at {fmt(at, 3)} s ({paper} analogue): load "
                        "angle θ_L and applied motor torque T_M." + zoom
                    ],
                )
            )
        elif scenario.name == "tracking":
            spread = max(float(np.max(np.abs(res.e_L))) for res in runs)
            motion = float(np.max(runs[0].r) - np.min(runs[0].r))
            limit_text: list[Any] = (
                [f"; the torque limit ±{fmt(limit)} N·m dotted"]
                if limit
                else [
                    "; the study sets no torque limit (",
                    {"code": "torque_limit"},
                    " in [implementation])",
                ]
            )
            peak = max(float(np.max(np.abs(res.T_M))) for res in runs)
            blocks.append(
                t.fig(
                    "fig-tracking",
                    tracking_figure(
                        runs,
                        "Reference tracking",
                        torque_limit=limit,
                        torque=True,
                        names=names,
                    ),
                    [
                        "Tracking of the synthetic knee cycle (Fig. 13 analogue): minimum-jerk "
                        "moves to 0.3 rad, two flexions to 0.8 rad and back, with a "
                        "hip-reaction load torque. Top: the load angle; the curves lie within "
                        f"{fmt(spread * 1e3, 3)} mrad of the reference, "
                        f"{fmt(100 * spread / motion, 2)} % of the {fmt(motion, 3)} rad motion"
                        + (", so they overlap here: " if spread < 0.02 * motion else "; "),
                        t.figref("fig-tracking-error"),
                        " shows the difference. Bottom: the applied motor torque "
                        f"(largest {fmt(peak, 3)} N·m)",
                        *limit_text,
                        ".",
                    ],
                )
            )
            blocks.append(
                t.fig(
                    "fig-tracking-error",
                    tracking_error_figure(runs, "Tracking error", names=names),
                    ["Load-angle tracking error (Fig. 14 analogue), RMS in the legend."],
                )
            )
    scale = max(
        (
            abs(res.peak_error)
            for _, runs in all_runs
            for res in runs
            if np.isfinite(res.peak_error)
        ),
        default=0.0,
    )
    zero = ZERO_FRACTION * scale * 1e3
    for name, runs in all_runs:
        for res in runs:
            rows.append(
                [
                    name.replace("-", " "),
                    names.get(res.controller, res.controller),
                    t.cell(res.steady_state_error * 1e3, None, 3, zero=zero),
                    t.cell(res.rms_error * 1e3, None, 3, zero=zero),
                    t.cell(res.peak_error * 1e3, None, 3, zero=zero),
                    t.cell(float(np.max(np.abs(res.T_M))), None, 3),
                ]
            )
    blocks.append(
        t.table(
            "simulation-table",
            [
                "Load-angle error e_L = θ_L^ref − θ_L per run: steady state (mean over the "
                "last 10 % of the run), RMS and peak, in mrad, and the largest applied torque; "
                f"errors below {fmt(ZERO_FRACTION)} of the largest peak error of the table "
                f"({fmt(scale * 1e3, 3)} mrad) are shown as 0 (rounding, not a residual)."
            ],
            ["scenario", "design", "steady (mrad)", "RMS (mrad)", "peak (mrad)", "|T_M| max (N·m)"],
            rows,
            "llrrrr",
        )
    )
    if sim.unstable:
        blocks.insert(
            0,
            t.note(
                "error",
                "Unstable on the true plant: ",
                ", ".join(ctx.name(name) for name in sim.unstable),
            ),
        )
    ctx.section("simulation", "Time responses", blocks)
