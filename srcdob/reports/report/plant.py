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
                t.interval(*rng) if rng is not None else "nominal",
            ]
        )
    blocks: list[Block] = [
        t.p(
            "Source of the values: ",
            source,
            ". The nominal model is the design model; the true plant ranges over the "
            "uncertainty column. The paper's simulations use the true plant J_L = 2 J_Ln; "
            "the margins and simulations on a single plant below do the same.",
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
        for which, key in (("nominal", "plant"), ("true (J_L = 2 J_Ln)", "true_plant")):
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
                    "Undamped: B_M = B_L = 0; damped: |Im λ|. The paper's “resonance at "
                    "60 Hz” is the anti-resonance (erratum II-B)."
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
                ["delay between measurement and torque", f"{impl.delay_samples} sample(s)"],
                ["observer form", impl.observer],
                [
                    "torque limit (simulations)",
                    fmt(impl.torque_limit) + (" N·m" if impl.torque_limit else ""),
                ],
                [
                    "motor / load encoder counts per rev",
                    f"{fmt(impl.motor_encoder_counts)} / {fmt(impl.load_encoder_counts)}",
                ],
            ],
            "ll",
        )
    )
    blocks.append(t.p({"b": "Conventions."}))
    blocks.append(
        t.ul(
            [
                [
                    "The spring sits on the motor side of the gear (the timing belt between "
                    "motor and harmonic gear); K is the belt stiffness seen at the motor and "
                    "the spring torque is K(θ_M − n θ_L). With Table I this puts the resonance "
                    "at 67.0 Hz and the anti-resonance at 61.9 Hz; equations (1), (2), (5) "
                    "are exactly this model's transfer functions."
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
                    "discretised exactly. Margins are taken with the loop broken at the "
                    "motor torque."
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
