"""Section 4, the frequency analysis (Figs. 4, 8–10 analogues, margins against J_L)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from srcdob.pipeline import TUNED
from srcdob.reports.document import Block

if TYPE_CHECKING:
    from srcdob.pipeline import StudyResults

from typing import Any

from srcdob.reports.report import text as t
from srcdob.reports.report.context import Context
from srcdob.reports.report.text import fmt


def _sweep_figure(results: StudyResults) -> Any:
    """Margins against J_L of the tuned design and the paper's controllers."""
    import numpy as np

    from srcdob.reports.figures import SWEEP_METRICS, sweep_figure

    analysis = results.analysis
    assert analysis is not None
    reports = dict(analysis.robustness)
    if results.tuning is not None:
        reports = {TUNED: results.tuning.results[0].evaluation.report, **reports}
    values: dict[str, Any] = {}
    metrics: dict[str, dict[str, Any]] = {}
    for name, report in reports.items():
        samples = sorted(report.samples, key=lambda smp: smp.plant.J_L)
        values[name] = np.array([smp.plant.J_L for smp in samples])
        metrics[name] = {
            key: np.array([getattr(smp, key) if smp.stable else np.nan for smp in samples])
            for key in SWEEP_METRICS
        }
    lo, hi = results.study.range_of("J_L")
    title = f"Digital-loop robustness over J_L ∈ [{lo:g}, {hi:g}] kg·m² (dotted: limits)"
    return sweep_figure("J_L [kg·m²]", values, metrics, dict(analysis.limits), title)


def build_analysis(ctx: Context) -> None:
    from srcdob.reports.figures import bode_figure

    a = ctx.r.analysis
    if a is None or ctx.summary is None:
        ctx.section("analysis", "Frequency analysis", [t.p("The analyse stage was not run.")])
        return
    Ts = ctx.study.implementation.sample_time
    bode = {data.key: data for data in a.bode}
    blocks: list[Block] = [
        t.p(
            "On the true plant J_L = ",
            fmt(a.true_JL_factor),
            " J_Ln; digital responses (solid) stop at the Nyquist frequency ",
            f"{fmt(0.5 / Ts)} Hz, continuous ones are dashed. Controllers: the paper's "
            "SRC+SRCDOB (ω_C = 50π, ω_Q = 600·2π rad/s) and PID+DOB (ω_C = 30·2π, ω_Q = "
            "25·2π rad/s), and, where the tuning ran, the tuned robust SRC+SRCDOB.",
        ),
        t.fig(
            "fig-plant",
            bode_figure(bode["fig04_plant"]),
            ["The plant T_M → θ_M (Fig. 4 analogue), nominal and true."],
        ),
        t.fig(
            "fig-psrc",
            bode_figure(bode["fig08_psrc"], xlim=(1.0, 0.5 / Ts)),
            [
                "The SRC plant P_SRC (Fig. 8 analogue): nominal, perturbed (J_L = 2 J_Ln) and "
                "nominalised by the SRCDOB."
            ],
        ),
    ]
    sens = ctx.r.tuned.sensitivities if ctx.r.tuned is not None else None
    if sens is not None:
        blocks.append(
            t.fig(
                "fig-sm",
                bode_figure(sens[0]),
                ["Motor-side sensitivity S_M = −u_M/d_M = 1/(1 + L) (Fig. 9 analogue)."],
            )
        )
        blocks.append(
            t.fig(
                "fig-sl",
                bode_figure(sens[1]),
                [
                    "Load-side sensitivity S_L = −u_L/d_L (Fig. 10 analogue): ∝ s at low "
                    "frequency for PID+DOB (steady load error), ∝ s² for SRC+SRCDOB."
                ],
            )
        )
    rows: list[list[Any]] = []
    for name, per_loop in ctx.summary["margins"].items():
        for loop in ("digital", "continuous"):
            m = per_loop[loop]
            src = f"summary:margins/{name}/{loop}"
            rows.append(
                [
                    f"{ctx.analysed} {name}",
                    loop,
                    "yes" if m["stable"] else "NO",
                    t.cell(m["gain_margin_dB"], f"{src}/gain_margin_dB", 3),
                    t.cell(m["phase_margin_deg"], f"{src}/phase_margin_deg", 3),
                    t.cell(m["disk_margin"], f"{src}/disk_margin", 3),
                    t.cell(m["Ms"], f"{src}/Ms", 3),
                    t.cell(t.number(m["phase_margin_freq"]) / t.TWO_PI, None, 4),
                ]
            )
    blocks.append(
        t.table(
            "margins-true",
            [
                f"Margins of the {ctx.analysed_whose} controllers on the true plant "
                "J_L = 2 J_Ln, loop broken at the motor torque."
            ],
            [
                "controller",
                "loop",
                "stable",
                "GM (dB)",
                "PM (°)",
                "disk α",
                "Ms",
                "crossover (Hz)",
            ],
            rows,
            "llcrrrrr",
        )
    )
    blocks.append(
        t.fig(
            "fig-sweep",
            _sweep_figure(ctx.r),
            [
                "Margins against J_L over the study's range (digital loop), with the tuning "
                "limits dotted."
            ],
        )
    )
    rows = []
    reports = dict(ctx.summary["robustness_vs_J_L"])
    for name, rep in reports.items():
        w = rep["worst"]
        src = f"summary:robustness_vs_J_L/{name}/worst"
        rows.append(
            [
                f"{ctx.analysed} {name}",
                rep["verdict"],
                *[
                    t.cell(w[key]["value"], f"{src}/{key}/value", 3)
                    for key in (
                        "worst_Ms",
                        "worst_disk_margin",
                        "worst_gain_margin_dB",
                        "worst_phase_margin_deg",
                        "worst_decay_rate",
                        "worst_damping",
                    )
                ],
            ]
        )
    blocks.append(
        t.table(
            "margins-range",
            [
                f"Worst case over the J_L range of the {ctx.analysed_whose} controllers "
                "(13 samples, worst cases refined)."
            ],
            ["controller", "verdict", "Ms", "disk α", "GM (dB)", "PM (°)", "decay (1/s)", "ζ"],
            rows,
            "llrrrrrr",
        )
    )
    ctx.section("analysis", "Frequency analysis", blocks)
