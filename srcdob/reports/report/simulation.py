"""Section 7, the time responses (Figs. 11–14 analogues)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from srcdob.pipeline import TUNED
from srcdob.reports.document import Block

if TYPE_CHECKING:
    from srcdob.simulate import SimulationResult

from typing import Any

from srcdob.reports.report import text as t
from srcdob.reports.report.context import Context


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
    tuned: dict[str, SimulationResult] = {}
    if ctx.r.tuned is not None and ctx.r.tuned.simulation is not None:
        for scenario, results in ctx.r.tuned.simulation.runs:
            tuned[scenario.name] = results[0]
    blocks: list[Block] = [
        t.p(
            "The digital controllers on the exact ZOH plant, true plant J_L = 2 J_Ln: "
            + (f"{TUNED} (the robust row), " if tuned else "")
            + "the paper's src+srcdob (ω_C = 50π, ω_Q = 600·2π rad/s) and the paper's "
            "pid+dob (ω_C = 30·2π, ω_Q = 25·2π rad/s)."
        )
    ]
    rows: list[list[Any]] = []
    captions = {
        "motor-step": (
            "fig-motor-step",
            "Motor-side step disturbance d_M = 1 N·m at 0.5 s (Fig. 11 analogue).",
        ),
        "load-step": (
            "fig-load-step",
            "Load-side step disturbance d_L = 120 N·m at 0.5 s (Fig. 12 analogue).",
        ),
    }
    for scenario, results in sim.runs:
        all_results = ([tuned[scenario.name]] if scenario.name in tuned else []) + list(results)
        if scenario.name in captions:
            ident, caption = captions[scenario.name]
            blocks.append(
                t.fig(ident, time_response_figure(all_results, caption.split(" (")[0]), [caption])
            )
        elif scenario.name == "tracking":
            blocks.append(
                t.fig(
                    "fig-tracking",
                    tracking_figure(all_results, "Reference tracking"),
                    [
                        "Tracking of the synthetic knee cycle (Fig. 13 analogue): minimum-jerk "
                        "moves to 0.3 rad, two flexions to 0.8 rad and back, with a "
                        "hip-reaction load torque."
                    ],
                )
            )
            blocks.append(
                t.fig(
                    "fig-tracking-error",
                    tracking_error_figure(all_results, "Tracking error"),
                    ["Load-angle tracking error (Fig. 14 analogue), RMS in the legend."],
                )
            )
        for res in all_results:
            rows.append(
                [
                    scenario.name,
                    res.controller,
                    t.cell(res.steady_state_error * 1e3, None, 3),
                    t.cell(res.rms_error * 1e3, None, 3),
                    t.cell(res.peak_error * 1e3, None, 3),
                ]
            )
    blocks.append(
        t.table(
            "simulation-table",
            [
                "Load-angle error e_L = θ_L^ref − θ_L per run: steady state (mean over the "
                "last 10 %), RMS and peak, in mrad."
            ],
            ["scenario", "controller", "steady (mrad)", "RMS (mrad)", "peak (mrad)"],
            rows,
            "llrrr",
        )
    )
    if sim.unstable:
        blocks.insert(0, t.note("error", "Unstable on the true plant: ", ", ".join(sim.unstable)))
    ctx.section("simulation", "Time responses", blocks)
