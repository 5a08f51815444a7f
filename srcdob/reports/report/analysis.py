"""Section 4, the frequency analysis (Figs. 4, 8–10 analogues, the open loop and its margins,
T and K S, the disk margin against frequency, margins and poles against J_L)."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

from srcdob.pipeline import TUNED
from srcdob.reports.document import Block
from srcdob.reports.report import text as t
from srcdob.reports.report.context import Context
from srcdob.reports.report.text import fmt

if TYPE_CHECKING:
    from srcdob.analysis import BodeSet

# the magnitude band of the sensitivity figures (dB): where disturbance rejection is read;
# below it the curves go on at the slopes the captions state
SENSITIVITY_BAND = (-60.0, 15.0)
# the band of T and K S (dB)
T_BAND = (-60.0, 15.0)


def _label(ctx: Context, c: Any, designs: set[str]) -> str:
    loop = "digital" if c.discrete else "continuous"
    if c.group in designs:
        if "SRCDOB" in c.label and "P_SRC" in c.label:
            return f"$P_{{SRC}}$ with the SRCDOB of {ctx.name(c.group)}, {loop}"
        if "(load encoder)" in c.label:
            return f"{ctx.name(c.group)}, load encoder"
        return f"{ctx.name(c.group)}, {loop}"
    text = c.label.replace(" (continuous)", "").replace(" (digital)", "")
    text = text.replace(" (nominal)", ", nominal").replace("P_SRC", "$P_{SRC}$")
    if text in ("nominal", "true"):
        text += " plant"
    return f"{text}, {loop}" if "1/s²" not in text else text


def shown(
    ctx: Context,
    data: BodeSet,
    title: str,
    quantity: str,
    ylim: tuple[float, float] | None = None,
    *,
    digital_only: bool = False,
) -> BodeSet:
    """A Bode set as the report shows it: the designs named for a reader, title and quantity
    in mathtext, the magnitude band, the digital curves only if asked."""
    designs = {c.group for c in data.curves} - {"nominal", "true", "plant"}
    curves = tuple(
        dataclasses.replace(c, label=_label(ctx, c, designs), group=ctx.style_key(c.group))
        for c in data.curves
        if c.discrete or not digital_only
    )
    return dataclasses.replace(
        data, title=title, quantity=quantity, curves=curves, ylim_db=ylim or data.ylim_db
    )


def _sweep_figure(ctx: Context) -> Any:
    """Margins against J_L of the tuned design and the analysed controllers."""
    import numpy as np

    from srcdob.reports.figures import SWEEP_METRICS, sweep_figure

    results = ctx.r
    analysis = results.analysis
    assert analysis is not None
    reports = dict(analysis.robustness)
    if results.tuning is not None and ctx.tuned_apart:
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
    title = f"Digital-loop robustness over $J_L$ ∈ [{fmt(lo, 6)}, {fmt(hi, 6)}] kg·m²"
    names = ctx.names(reports)
    key = ctx.style_key
    return sweep_figure(
        "$J_L$ [kg·m²]",
        {key(k): v for k, v in values.items()},
        {key(k): v for k, v in metrics.items()},
        dict(analysis.limits),
        title,
        names={key(k): v for k, v in names.items()},
    )


def _gains_of(ctx: Context) -> str:
    a = ctx.r.analysis
    assert a is not None
    parts = []
    for name, c in a.controllers.items():
        parts.append(
            f"{ctx.name(name)} (ω_C = {fmt(c.omega_C)}, ω_Q = {fmt(c.omega_Q or 0)} rad/s)"
        )
    return " and ".join(parts)


def build_analysis(ctx: Context) -> None:
    from srcdob.reports.figures import bode_figure

    a = ctx.r.analysis
    if a is None or ctx.summary is None:
        ctx.section("analysis", "Frequency analysis", [t.p("The analyse stage was not run.")])
        return
    Ts = ctx.study.implementation.sample_time
    lo, hi = ctx.study.range_of("J_L")
    bode = {data.key: data for data in a.bode}
    from srcdob.reports.report.summary import robust_recommended

    row_name = (
        "the recommended robust row"
        if robust_recommended(ctx)
        else "the robust row; the recommendation is the interpolating schedule, whose gains "
        "follow J_L"
    )
    tuned = (
        f"{ctx.name(TUNED)} ({row_name}, ω_C = "
        f"{fmt(ctx.r.tuned.controller.omega_C)}, ω_Q = "
        f"{fmt(ctx.r.tuned.controller.omega_Q or 0)} rad/s) and "
        if ctx.r.tuned is not None and ctx.r.tuned.controller is not None and ctx.tuned_apart
        else ""
    )
    blocks: list[Block] = [
        t.p(
            "On ",
            t.true_plant_text(a.true_plant.J_L, ctx.study.plant.J_L, a.true_plant_rule, lo, hi),
            f". Digital responses (solid) stop at the Nyquist frequency {fmt(0.5 / Ts)} Hz; "
            "the ideal continuous loops are dashed. Designs: ",
            tuned,
            _gains_of(ctx),
            ". Each design keeps its colour and marker in every figure.",
        ),
    ]
    plant_blocks: list[Block] = [
        t.fig(
            "fig-plant",
            bode_figure(
                shown(
                    ctx,
                    bode["fig04_plant"],
                    r"Plant $T_M \to \theta_M$",
                    r"$\theta_M/T_M$ [rad/(N·m)]",
                )
            ),
            ["The plant T_M → θ_M (Fig. 4 analogue), nominal and true."],
        ),
        t.fig(
            "fig-psrc",
            bode_figure(
                shown(ctx, bode["fig08_psrc"], r"SRC plant $P_{SRC}$", r"$P_{SRC}$ [rad/(N·m)]"),
                xlim=(1.0, 0.5 / Ts),
            ),
            [
                "The SRC plant P_SRC (Fig. 8 analogue): the nominal 1/s², the true plant's "
                "and the true plant's nominalised by the SRCDOB."
            ],
        ),
    ]
    if "fig08b_psrc_times_s2" in bode:
        lo_db, hi_db = bode["fig08b_psrc_times_s2"].ylim_db or (-20.0, 20.0)
        plant_blocks.append(
            t.fig(
                "fig-psrc-normalised",
                bode_figure(
                    shown(
                        ctx,
                        bode["fig08b_psrc_times_s2"],
                        r"SRC plant relative to $1/s^2$",
                        r"$P_{SRC} \cdot s^2$",
                    ),
                    xlim=(1.0, 0.5 / Ts),
                ),
                [
                    "The same, divided by the nominal 1/s² (0 dB and 0° are a perfectly "
                    "nominal plant): what is left of the resonance on the true plant and what "
                    f"the SRCDOB corrects; magnitude shown from {fmt(lo_db)} to "
                    f"{fmt(hi_db)} dB."
                ],
            )
        )
    sens_blocks = _sensitivity_blocks(ctx)
    loop_blocks = _loop_blocks(ctx)
    range_blocks = _range_blocks(ctx)
    ctx.section("analysis", "Frequency analysis", blocks)
    ctx.section("analysis-plant", "The plant and the SRC plant", plant_blocks, 2)
    if sens_blocks:
        ctx.section("analysis-sensitivity", "Disturbance sensitivities", sens_blocks, 2)
    ctx.section("analysis-loop", "The open loop and its margins", loop_blocks, 2)
    ctx.section("analysis-range", "Over the range of load inertia", range_blocks, 2)


def _slope_text(ctx: Context, key: str, data: BodeSet) -> str:
    slopes = (ctx.r.tuned.slopes or {}).get(key, {}) if ctx.r.tuned is not None else {}
    parts = []
    for c in data.curves:
        value = slopes.get(c.label)
        if value is None or not math.isfinite(value):
            continue
        loop = "digital" if c.discrete else "continuous"
        parts.append(f"{ctx.name(c.group)}, {loop}: {value:.0f} dB/decade")
    return "; ".join(parts)


def _sensitivity_blocks(ctx: Context) -> list[Block]:
    from srcdob.reports.figures import bode_figure

    sens = ctx.r.tuned.sensitivities if ctx.r.tuned is not None else None
    if sens is None:
        return []
    s_m, s_l = sens
    lo_db, hi_db = SENSITIVITY_BAND
    band = f"magnitude shown from {fmt(lo_db)} to +{fmt(hi_db)} dB"
    Ts = ctx.study.implementation.sample_time
    max_Ms = ctx.r.tuning.spec.max_Ms if ctx.r.tuning is not None else math.inf
    bound = (20 * math.log10(max_Ms), "Ms limit") if math.isfinite(max_Ms) else None
    bound_text = (
        f"; the dotted line is the tuning limit Ms ≤ {fmt(max_Ms)} "
        f"({fmt(20 * math.log10(max_Ms))} dB): a curve above it breaks that limit on this plant"
        if bound is not None
        else ""
    )
    return [
        t.fig(
            "fig-sm",
            bode_figure(
                shown(
                    ctx, s_m, "Motor-side sensitivity $S_M$", r"$S_M = -u_M/d_M$", SENSITIVITY_BAND
                ),
                bound=bound,
            ),
            [
                "Motor-side sensitivity S_M = −u_M/d_M = 1/(1 + L) (Fig. 9 analogue), the "
                f"loop broken at the motor torque; {band}{bound_text}. Low-frequency slopes "
                f"over the lowest decade: {_slope_text(ctx, s_m.key, s_m)}."
            ],
        ),
        t.fig(
            "fig-sl",
            bode_figure(
                shown(
                    ctx, s_l, "Load-side sensitivity $S_L$", r"$S_L = -u_L/d_L$", SENSITIVITY_BAND
                )
            ),
            [
                f"Load-side sensitivity S_L = −u_L/d_L (Fig. 10 analogue); {band}. "
                "Low-frequency slopes over the lowest decade (20 dB/decade is ∝ s, a steady "
                "load-angle error after a load step; 40 dB/decade ∝ s², none): "
                f"{_slope_text(ctx, s_l.key, s_l)}. A digital S_L meets a floor |S_L| ≈ "
                f"ω T_s/2 (T_s = {fmt(Ts)} s) at the lowest frequencies and rises at "
                "20 dB/decade there: the sampled signals see the held disturbance half a "
                "sample before the spring torque, a property of sampling, not of the "
                "controller."
            ],
        ),
    ]


def _loop_blocks(ctx: Context) -> list[Block]:
    from srcdob.reports.loop_figures import disk_margin_figure, loop_figure, loop_views_figure

    blocks: list[Block] = [_margins_table(ctx)]
    loops = ctx.r.tuned.loops if ctx.r.tuned is not None else None
    if loops is None:
        return blocks
    names = ctx.names(loops.designs)
    L = shown(ctx, loops.open_loop, "Loop transfer $L$ at the motor torque", "L", digital_only=True)
    blocks.append(
        t.fig(
            "fig-loop",
            loop_figure(L, {ctx.style_key(k): m for k, m in loops.margins.items()}),
            [
                "The open loop L of the compared designs (digital, true plant), broken at the "
                "motor torque: Bode plot with the phase margin (PM, at the gain crossover "
                "|L| = 1) and the gain margins (GM, at the phase crossovers ∠L = −180°; "
                "+ a gain increase, − a gain reduction) marked, and the Nyquist plot near −1 "
                "with the circle of radius 1/Ms about it (dotted), which the curve touches. "
                "Designs: " + ", ".join(names.values()) + "."
            ],
        )
    )
    T, KS, alpha = loops.views
    limit = ctx.r.analysis.limits.get("disk_margin") if ctx.r.analysis is not None else None
    blocks.append(
        t.fig(
            "fig-disk",
            disk_margin_figure(
                shown(ctx, alpha, "Disk margin against frequency", "α(ω)", digital_only=True),
                limit,
            ),
            [
                "The disk margin at each frequency, α(ω) = 1/|S(jω) − ½| (digital loop, true "
                "plant): the loop tolerates a simultaneous gain and phase change inside the "
                "disk of size α at that frequency; its minimum (marked) is the disk margin "
                "of the tables, the dotted line the tuning limit; the axis stops at 2.5 "
                "(α ≥ 2 tolerates every gain from 0 to ∞)."
            ],
        )
    )
    lo_db, hi_db = T_BAND
    blocks.append(
        t.fig(
            "fig-t-ks",
            loop_views_figure(
                [
                    shown(
                        ctx, T, "Complementary sensitivity $T = L/(1+L)$", "T", digital_only=True
                    ),
                    shown(
                        ctx, KS, "Encoder noise to torque $K S$", "K S [N·m/rad]", digital_only=True
                    ),
                ],
                T_BAND,
            ),
            [
                "Top: T = L/(1 + L) = T_M/d_M at the motor torque, the torque the loop "
                "returns against a motor-side disturbance; 1/|T| bounds the relative plant "
                f"error the loop tolerates at each frequency (shown from {fmt(lo_db)} to "
                f"+{fmt(hi_db)} dB). Bottom: K S, the motor torque per radian of measurement "
                "noise on the motor encoder (solid) and on the load encoder (dashed; PID+DOB "
                "reads the motor angle only), in dB of N·m/rad: what quantisation and encoder "
                "noise cost in torque ripple."
            ],
        )
    )
    return blocks


def _margins_table(ctx: Context) -> Block:
    assert ctx.summary is not None
    rows: list[list[Any]] = []
    for name, per_loop in ctx.summary["margins"].items():
        for loop in ("digital", "continuous"):
            m = per_loop[loop]
            src = f"summary:margins/{name}/{loop}"
            at = t.number(m["Ms_freq"])
            rows.append(
                [
                    ctx.name(name),
                    loop,
                    "yes" if m["stable"] else "NO",
                    t.cell(m["gain_margin_upper_dB"], f"{src}/gain_margin_upper_dB", 3),
                    t.cell(m["gain_margin_lower_dB"], f"{src}/gain_margin_lower_dB", 3),
                    t.cell(m["phase_margin_deg"], f"{src}/phase_margin_deg", 3),
                    t.cell(m["disk_margin"], f"{src}/disk_margin", 3),
                    t.cell(m["Ms"], f"{src}/Ms", 3),
                    "∞" if math.isinf(at) else fmt(at / t.TWO_PI, 4),
                    t.cell(t.number(m["phase_margin_freq"]) / t.TWO_PI, None, 4),
                ]
            )
    loops = ctx.r.tuned.loops if ctx.r.tuned is not None else None
    tuned_rows = 0
    designs = loops.designs if loops is not None and ctx.tuned_apart else {}
    for key, (_, whose) in designs.items():
        if whose != "tuned" or loops is None or key not in loops.margins:
            continue
        m = loops.margins[key]  # the loop views' margins: the digital loop on the true plant
        tuned_rows += 1
        rows.insert(
            tuned_rows - 1,
            [
                ctx.name(key),
                "digital",
                "yes" if m.stable else "NO",
                t.cell(m.gain_margin_upper_dB, None, 3),
                t.cell(m.gain_margin_lower_dB, None, 3),
                t.cell(m.phase_margin_deg, None, 3),
                t.cell(m.disk_margin, None, 3),
                t.cell(m.Ms, None, 3),
                "∞" if math.isinf(m.Ms_freq) else fmt(m.Ms_freq / t.TWO_PI, 4),
                t.cell(m.phase_margin_freq / t.TWO_PI, None, 4),
            ],
        )
    ends = any(
        math.isinf(t.number(per_loop[loop]["Ms_freq"]))
        for per_loop in ctx.summary["margins"].values()
        for loop in ("digital", "continuous")
    )
    why = (
        " Ms = 1 at ∞: an ideal continuous loop without feedthrough has |S| → 1 as ω → ∞, "
        "and where |S| < 1 at every finite frequency that limit is its peak (the loop "
        "amplifies no disturbance anywhere)."
        if ends
        else ""
    )
    return t.table(
        "margins-true",
        [
            f"Margins on the true plant (J_L = {fmt(ctx.true_J_L, 6)} kg·m²), loop broken at "
            "the motor torque, S = 1/(1 + L). GM+: how much the loop gain may grow, GM−: how "
            "much it may shrink (negative dB; a loop with integrators goes unstable at a "
            "lower gain) before the closed loop is unstable; the worst-case tables give "
            "GM = min(GM+, −GM−), the margin in either direction. Ms over the whole frequency "
            "axis, its ends included, and the frequency of its peak."
            + (
                " The tuned designs (first rows) are shown in the digital loop, as the "
                "compared loops of the figures below; the others come from the analyse "
                "stage (analysis/summary.json)."
                if tuned_rows
                else ""
            )
            + why
        ],
        [
            "design",
            "loop",
            "stable",
            "GM+ (dB)",
            "GM− (dB)",
            "PM (°)",
            "disk α",
            "Ms",
            "Ms at (Hz)",
            "crossover (Hz)",
        ],
        rows,
        "llcrrrrrrr",
        size="small",
    )


def _range_blocks(ctx: Context) -> list[Block]:
    from srcdob.reports.loop_figures import poles_figure

    assert ctx.summary is not None
    assert ctx.r.analysis is not None
    a = ctx.r.analysis
    lo, hi = ctx.study.range_of("J_L")
    samples = min((len(r.samples) for r in a.robustness.values()), default=0)
    blocks: list[Block] = [
        t.fig(
            "fig-sweep",
            _sweep_figure(ctx),
            [
                f"Margins against J_L over the study's range {t.interval6(lo, hi)} kg·m² "
                "(digital loop; the gain margin in either direction), with the tuning limits "
                "dotted; an unstable sample leaves a gap."
            ],
        )
    ]
    rows = []
    tuned = 0
    if ctx.r.tuning is not None and ctx.tuned_apart:  # the tuned designs: the gain table's
        for k, (design, entry) in enumerate(
            zip(ctx.r.tuning.comparison, ctx.r.tuning.comparison.as_dicts(), strict=True)
        ):
            if design.origin != "tuned" or "infeasible" in entry:
                continue
            tuned += 1
            src = f"gains:meta/comparison/{k}"
            keys = (
                "worst_Ms", "worst_disk_margin", "worst_gain_margin_dB",
                "worst_phase_margin_deg", "worst_decay_rate", "worst_damping",
            )  # fmt: skip
            rows.append(
                [
                    t.design_name(design.controller, design.origin, t.paper_key(design.label)),
                    "meets every constraint" if not entry.get("violated") else "violates",
                    *[t.cell(entry[key], f"{src}/{key}", 3) for key in keys],
                ]
            )
    reports = dict(ctx.summary["robustness_vs_J_L"])
    for name, rep in reports.items():
        w = rep["worst"]
        src = f"summary:robustness_vs_J_L/{name}/worst"
        rows.append(
            [
                ctx.name(name),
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
                "Worst case over the J_L range (digital loop, "
                f"{samples} samples, worst cases refined between them). GM is the gain margin "
                "in either direction, min(GM+, −GM−): the numbers of ",
                t.tab("margins-true"),
                " at one plant, taken at the worst J_L."
                + (
                    f" The tuned designs (first rows) are the gain table's worst cases, over "
                    f"its {ctx.r.tuning.spec.grid_points} samples refined between them "
                    "(tuning/gains.json)."
                    if tuned and ctx.r.tuning is not None
                    else ""
                ),
            ],
            ["design", "verdict", "Ms", "disk α", "GM (dB)", "PM (°)", "decay (1/s)", "ζ"],
            rows,
            "llrrrrrr",
        )
    )
    loops = ctx.r.tuned.loops if ctx.r.tuned is not None else None
    if loops is not None and loops.poles:
        import numpy as np

        sweeps = [
            dataclasses.replace(sw, label=ctx.style_key(key)) for key, sw in loops.poles.items()
        ]
        finite = np.concatenate([np.abs(sw.poles[np.isfinite(sw.poles)]) for sw in sweeps])
        w_r = ctx.summary["plant"]["resonance"]["omega_undamped_rad_s"]
        radius = float(min(3 * w_r, finite.max() * 1.05)) if finite.size else 3 * w_r
        limits = a.limits
        blocks.append(
            t.fig(
                "fig-poles",
                poles_figure(
                    sweeps,
                    [ctx.name(key) for key in loops.poles],
                    radius,
                    decay=limits.get("decay_rate"),
                    damping=limits.get("damping"),
                ),
                [
                    f"Closed-loop poles over J_L ∈ {t.interval6(lo, hi)} kg·m² "
                    f"({len(sweeps[0].J_L)} geometric samples; digital loop, poles mapped to "
                    "the s-plane by s = ln(z)/T_s; upper half plane), coloured by J_L; zoomed "
                    f"to |s| ≤ {fmt(radius, 3)} rad/s (3 times the nominal resonance); each "
                    "title gives the number of poles per J_L sample beyond (fast observer, "
                    "filter and delay poles). Dotted: the decay-rate limit Re s = −σ and the "
                    "damping limit ζ of the tuning."
                ],
            )
        )
    return blocks
