"""Section 2, the plant: parameters, resonances, where the values come from, the
implementation."""

from __future__ import annotations

from typing import Any

from srcdob.reports.document import Block
from srcdob.reports.report import text as t
from srcdob.reports.report.context import Context
from srcdob.reports.report.text import fmt


def build_plant(ctx: Context, source: str) -> None:
    p = ctx.study.plant
    units = {
        "J_M": ("motor inertia", "kg·m²"),
        "B_M": ("motor viscous damping", "N·m·s/rad"),
        "J_L": ("load inertia", "kg·m²"),
        "B_L": ("load viscous damping", "N·m·s/rad"),
        "K": ("belt stiffness seen at the motor", "N·m/rad"),
        "n": ("gear ratio", "–"),
    }
    rows: list[list[Any]] = []
    for key, (meaning, unit) in units.items():
        rng = ctx.study.uncertainty.get(key)
        rows.append(
            [
                [t.sym(key)],
                meaning,
                t.cell(getattr(p, key), None, 6),
                unit,
                t.interval6(*rng) if rng is not None else "nominal only",
            ]
        )
    lo, hi = ctx.study.range_of("J_L")
    single = (
        [
            " The margins, sensitivities and time responses on a single plant use ",
            t.true_plant_text(ctx.true_J_L, p.J_L, ctx.true_rule, lo, hi),
            "; the robustness figures and tables cover the whole range.",
        ]
        if ctx.true_J_L is not None
        else []
    )
    blocks: list[Block] = [
        t.p(
            "Source of the values: ",
            source,
            ". The nominal model is the design model; the true plant ranges over the "
            "uncertainty column.",
            *single,
        ),
        t.table(
            "plant-parameters",
            ["Plant parameters (SI units)."],
            ["symbol", "meaning", "nominal", "unit", "true-plant range"],
            rows,
            "llrll",
        ),
    ]
    blocks += fit_source(ctx)
    if ctx.summary is not None:
        rows = []
        true_name = f"true (J_L = {fmt(ctx.true_J_L, 6)} kg·m²)"
        for which, key in (("nominal", "plant"), (true_name, "true_plant")):
            for mode in ("resonance", "antiresonance"):
                d = ctx.summary[key][mode]
                src = f"summary:{key}/{mode}"
                rows.append(
                    [
                        which,
                        "anti-resonance" if mode == "antiresonance" else "resonance",
                        t.cell(d["f_undamped_Hz"], f"{src}/f_undamped_Hz"),
                        t.cell(d["omega_undamped_rad_s"], f"{src}/omega_undamped_rad_s"),
                        t.cell(d["f_damped_Hz"], f"{src}/f_damped_Hz"),
                        t.cell(d["zeta"], f"{src}/zeta", 3),
                    ]
                )
        blocks.append(
            t.table(
                "plant-modes",
                [
                    "Resonance (poles) and anti-resonance (zeros of P_MM) of the plant. "
                    "Undamped: B_M = B_L = 0; damped: |Im λ|; ζ the modal damping ratio."
                ],
                ["plant", "mode", "undamped (Hz)", "(rad/s)", "damped (Hz)", "ζ"],
                rows,
                "llrrrr",
            )
        )
        s = ctx.summary["plant"]
        blocks.append(
            t.p(
                "Rigid-body inertia J_M + J_L/n² = ",
                t.cell(s["rigid_inertia_kg_m2"])["c"][0],
                " kg·m²; resonance ratio ω_r/ω_a = ",
                fmt(s["resonance_ratio"]),
                " (nominal).",
            )
        )
    impl = ctx.study.implementation
    delay = impl.delay_samples
    counts = (
        "ideal (no quantisation)"
        if impl.motor_encoder_counts is None and impl.load_encoder_counts is None
        else f"{fmt(impl.motor_encoder_counts, 6)} / {fmt(impl.load_encoder_counts, 6)}"
    )
    blocks.append(
        t.table(
            "implementation",
            ["The digital implementation (the study's [implementation])."],
            ["setting", "value"],
            [
                [
                    "sample time T_s",
                    f"{fmt(impl.sample_time)} s ({fmt(1 / impl.sample_time)} Hz)",
                ],
                [
                    "delay between measurement and torque",
                    f"{delay} sample{'s' if delay != 1 else ''} "
                    f"({fmt(delay * impl.sample_time * 1e3)} ms)",
                ],
                [
                    "observer form",
                    "velocity form" if impl.observer == "velocity" else "matched (discretised)",
                ],
                [
                    "torque limit (simulations)",
                    f"{fmt(impl.torque_limit)} N·m" if impl.torque_limit else "none",
                ],
                ["motor / load encoder counts per rev", counts],
            ],
            "ll",
        )
    )
    modes = ""
    if ctx.summary is not None:
        f_r = ctx.summary["plant"]["resonance"]["f_undamped_Hz"]
        f_a = ctx.summary["plant"]["antiresonance"]["f_undamped_Hz"]
        modes = (
            f" With this study's nominal values the undamped resonance is at {fmt(f_r, 4)} Hz "
            f"and the anti-resonance at {fmt(f_a, 4)} Hz"
        )
    blocks.append(t.p({"b": "Conventions."}))
    blocks.append(
        t.ul(
            [
                [
                    "The spring sits on the motor side of the gear (the timing belt between "
                    "motor and harmonic gear); K is the belt stiffness seen at the motor and "
                    "the spring torque is K(θ_M − n θ_L)."
                    + (modes + "." if modes else "")
                    + " Equations (1), (2), (5) are exactly this model's transfer functions."
                ],
                [
                    "Disturbances oppose the drive (the disturbance-observer convention of "
                    "(16) and (19)); P_ML and P_LL are the responses to a torque on the load, "
                    "so θ_L = P_LM (T_M − d_M) − P_LL d_L."
                ],
                [
                    "SI units throughout (Table I's printed units are wrong; its numbers are "
                    "these SI values). The reference is the load angle θ_L^ref; the motor "
                    "reference is n θ_L^ref."
                ],
                [
                    "“The controller” is the digital one as it runs on the drive: angles "
                    "sampled every T_s, velocities by backward difference, integrators by "
                    "forward Euler, Q discretised exactly for a held input, the torque "
                    "applied through a zero-order hold after the delay; the plant "
                    "discretised exactly."
                ],
                [
                    "Margins are taken with the loop broken at the motor torque (the plant "
                    "input), L = −(torque fed back)/(torque applied), S = 1/(1 + L); a gain "
                    "margin is the factor by which the loop gain may grow (a gain-increase "
                    "margin, > 0 dB) or shrink (a gain-reduction margin, printed negative in "
                    "dB: a loop with integrators goes unstable when its gain falls by that "
                    "much) before the closed loop is unstable."
                ],
            ]
        )
    )
    ctx.section("plant", "The plant", blocks)


def fit_source(ctx: Context) -> list[Block]:
    """The identification behind the nominal values, when the study came from a fit."""
    src = ctx.study.source
    if not src:
        return []
    parts: list[Any] = [{"b": "Identified from measurements."}, " The nominal values "]
    parts.append(f"were fitted by srcdob fit to {src.get('data', 'data')}")
    if "fit" in src:
        parts.append(f" (details in {src['fit']})")
    if "points" in src and "band_Hz" in src:
        lo, hi = src["band_Hz"]
        parts.append(f": {src['points']} points over {fmt(lo)}–{fmt(hi)} Hz")
    if "rms_mag_dB" in src and "rms_phase_deg" in src:
        mag, phase = fmt(src["rms_mag_dB"], 3), fmt(src["rms_phase_deg"], 3)
        parts.append(f", residuals {mag} dB and {phase}° rms")
    parts.append(".")
    errors = src.get("relative_standard_error", {})
    if errors:
        parts.append(" Relative standard errors: ")
        parts.append(", ".join(f"{k} {fmt(100 * v, 3)} %" for k, v in errors.items()) + ".")
    out: list[Block] = [t.p(*parts)]
    for note in src.get("warnings", []):
        out.append(t.note("warning", f"Fit: {note}"))
    return out
