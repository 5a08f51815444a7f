"""Section 1, the summary: the recommended gains, the margins over the range, what binds,
the certificates' verdict, the comparison with the paper and the baseline, the warnings."""

from __future__ import annotations

from typing import Any

from srcdob.pipeline import TUNED
from srcdob.reports.document import Block, Inline
from srcdob.reports.objectives import objective_heading
from srcdob.reports.report import text as t
from srcdob.reports.report.context import Context
from srcdob.reports.report.text import User, fmt


def warnings(ctx: Context) -> list[Inline]:
    out: list[Inline] = []
    r = ctx.r
    for stage, message in r.failures.items():
        if stage == "tune":
            continue  # said at the top
        out.append([{"b": f"{stage} failed: "}, User(message.replace("\n", " "))])
    for note in ctx.study.warnings:
        out.append(["Study file: ", User(note)])
    if r.tuning is not None:
        for note in r.tuning.results[0].evaluation.report.warnings:
            out.append(
                [
                    f"{ctx.name(TUNED)}: ",
                    t.tuner_text(note.split(": ", 1)[-1]),
                    " — SRC cancels this resonance from its apparent plant, it does not damp it.",
                ]
            )
        scheduled = r.tuning.scheduled
        if scheduled is not None and scheduled.violations:
            out.append(
                [
                    {"b": "Interpolating schedule: "},
                    "does not meet every constraint (",
                    t.tuner_text("; ".join(scheduled.violations[:3])),
                    ").",
                ]
            )
        rows = r.tuning.table.rows[1:]
        for k in range(len(rows) - 1):
            a, b = rows[k].omega_C, rows[k + 1].omega_C
            ratio = max(a, b) / min(a, b)
            if ratio > t.RATIO_WARN:
                out.append(
                    [
                        f"Schedule bins {k + 1} and {k + 2} differ strongly: ",
                        t.sym("omega_C"),
                        f" = {fmt(a)} and {fmt(b)} rad/s (a factor {ratio:.1f} between "
                        f"neighbouring rows, J_L = {fmt(rows[k].J_L_range[1])} kg·m² at "
                        "their border); switching between them needs bumpless transfer, or "
                        "use the robust row.",
                    ]
                )
    if r.analysis is not None:
        for name, report in r.analysis.robustness.items():
            if r.tuning is not None and not ctx.tuned_apart and name == r.tuning.spec.controller:
                continue  # the tuned design itself, said above
            for note in report.warnings:
                out.append([f"{ctx.name(name)}: ", t.tuner_text(note.split(": ", 1)[-1]), "."])
        for note in r.analysis.notes:
            out.append(["Analysis and simulation: ", t.tuner_text(note), "."])
        if r.analysis.unstable:
            names = ", ".join(ctx.name(name) for name in r.analysis.unstable)
            out.append([{"b": "Unstable: "}, f"the digital loop of {names} on the true plant."])
    if r.verification is not None and not r.verification.holds:
        out.append([{"b": "A check of the derivation does not hold "}, "(", t.tab("checks"), ")."])
    if r.certificates is not None:
        for label, cert in r.certificates.certificates:
            if not cert.proven:
                out.append(
                    [
                        f"{t.tuner_text(label)}, {cert.method} loop: not proven — ",
                        t.tuner_text(cert.verdict),
                    ]
                )
    return out


def build_summary(ctx: Context) -> None:
    r, blocks = ctx.r, []
    lo, hi = ctx.study.range_of("J_L")
    if "tune" in r.failures:
        first, *rest = r.failures["tune"].splitlines()
        blocks.append(
            t.note(
                "error",
                {"b": "The tuning specification is infeasible. "},
                "No design meets every constraint of the study's [tuning]: ",
                t.tuner_text(first.split(": ", 1)[-1]),
                ". The best achievable values are listed below; there is no gain table "
                "and no certificate.",
            )
        )
        blocks.append(t.ul([[t.tuner_text(line)] for line in rest]))
    if r.tuning is not None and ctx.gains is not None:
        from srcdob.reports.report.goals import which_gains

        blocks += which_gains(ctx)
        row = r.tuning.table.rows[0]
        blocks.append(
            t.p(
                {"b": "The robust design. "},
                f"The robust {t.CONTROLLER_NAMES.get(r.tuning.spec.controller, '')} design for "
                "the whole range J_L ∈ ",
                f"{t.interval6(lo, hi)} kg·m² is ",
                t.sym("omega_C"),
                f" = {fmt(row.omega_C)} rad/s ({t.hz(row.omega_C)} Hz) and ",
                t.sym("omega_Q"),
                f" = {fmt(row.omega_Q)} rad/s ({t.hz(row.omega_Q or 0)} Hz); a schedule of "
                f"{len(r.tuning.table.rows) - 1} geometric J_L bins is in ",
                t.sec("gains"),
                ". Gains for firmware: tuning/gains.h; every row can be re-checked from "
                "tuning/gains.json.",
            )
        )
        blocks.append(
            t.p(
                {"b": "Margins of the robust row, worst case over samples, refined. "},
                f"Over J_L ∈ {t.interval6(lo, hi)} kg·m² (worst case over "
                f"{r.tuning.spec.grid_points} samples, refined between them, digital loop "
                f"at T_s = {fmt(ctx.study.implementation.sample_time)} s): Ms ≤ "
                f"{fmt(row.worst_Ms, 3)}, disk margin α ≥ {fmt(row.worst_disk_margin, 3)}, "
                f"gain margin ≥ {fmt(row.worst_gain_margin_dB, 3)} dB in either direction, "
                "phase margin ≥ "
                f"{fmt(row.worst_phase_margin_deg, 3)}°, decay rate ≥ "
                f"{fmt(row.worst_decay_rate, 3)} 1/s, damping ζ ≥ "
                f"{fmt(row.worst_damping, 3)}. ",
                {"b": "What binds: "},
                t.binding_text(row.binding, row.binding_J_L),
                " for the robust row; in the schedule "
                + "; ".join(
                    f"bin {k}: {t.binding_text(b.binding, b.binding_J_L)}"
                    for k, b in enumerate(r.tuning.table.rows[1:], start=1)
                )
                + ".",
            )
        )
    if r.tuning is not None:
        from srcdob.reports.report.goals import goal_blocks

        blocks += goal_blocks(ctx)
        blocks.append(recommended_table(ctx))
    if r.certificates is not None:
        certs = r.certificates.certificates
        proven = sum(c.proven for _, c in certs)
        level = "ok" if proven == len(certs) else "warning"
        blocks.append(
            t.note(
                level,
                {"b": "Certificates: "},
                f"{proven} of {len(certs)} LMI certificates proven — every row of the gain "
                "table (the robust row and the bins) is stable for every constant J_L in its "
                "range, continuous and digital loop"
                + (
                    "; the schedule is checked at frozen J_L, not certified"
                    if r.tuning is not None and r.tuning.table.meta.get("scheduled")
                    else ""
                )
                if proven == len(certs)
                else f"{proven} of {len(certs)} LMI certificates proven",
                " (",
                t.sec("certificates"),
                " says exactly what is covered).",
            )
        )
    comparison = comparison_table(ctx)
    if comparison is not None:
        blocks.append(comparison)
    for warning in warnings(ctx):
        blocks.append(t.note("warning", *warning))
    if r.verification is not None:
        holds = sum(c.holds for c in r.verification.checks)
        wrong = sum(e.status == "wrong" for e in r.verification.errata)
        blocks.append(
            t.p(
                {"b": "Derivation. "},
                f"{holds} of {len(r.verification.checks)} identities of the derivation hold "
                f"exactly; the paper has {wrong} errata (",
                t.sec("errata") if r.derivation is not None else t.sec("derivation"),
                ").",
            )
        )
    ctx.section("summary", "Summary", blocks)


def recommended_table(ctx: Context) -> Block:
    assert ctx.r.tuning is not None
    table = ctx.r.tuning.table
    rows: list[list[Any]] = []
    for k, row in enumerate(table.rows):
        src = f"gains:rows/{k}"
        rows.append(
            [
                "robust" if k == 0 else f"bin {k}",
                t.interval(*row.J_L_range),
                t.cell(row.omega_C, f"{src}/omega_C"),
                t.cell(row.omega_Q, f"{src}/omega_Q"),
                t.cell(row.kp, f"{src}/kp"),
                t.cell(row.ki, f"{src}/ki"),
                t.cell(row.kd, f"{src}/kd"),
                t.cell(row.worst_Ms, f"{src}/worst_Ms", 3),
                t.cell(row.worst_phase_margin_deg, f"{src}/worst_phase_margin_deg", 3),
                t.binding_text(row.binding, row.binding_J_L).replace(" (interior optimum)", ""),
            ]
        )
    return t.table(
        "recommended",
        [
            "Gain sets: the robust row for the whole range, then the schedule bins (C_FB "
            "gains at 4 significant digits: ",
            t.sec("gains"),
            " has the digits for firmware; Ms and PM worst case over each row's range).",
        ],
        [
            "row",
            "J_L range (kg·m²)",
            "ω_C (rad/s)",
            "ω_Q (rad/s)",
            "k_p (1/s²)",
            "k_i (1/s³)",
            "k_d (1/s)",
            "Ms",
            "PM (°)",
            "binds",
        ],
        rows,
        "llrrrrrrrl",
        size="small",
    )


def comparison_table(ctx: Context) -> Block | None:
    r = ctx.r
    if r.tuning is None or ctx.gains is None:
        return None
    rows: list[list[Any]] = []
    for k, (design, entry) in enumerate(
        zip(r.tuning.comparison, r.tuning.comparison.as_dicts(), strict=True)
    ):
        src = f"gains:meta/comparison/{k}"
        label = t.design_name(design.controller, design.origin, t.paper_key(design.label))
        if design.origin == "tuned" and k == 0:
            label += " (recommended)" if robust_recommended(ctx) else " (robust row)"
        if "infeasible" in entry:
            rows.append([label, *["–"] * 7, "infeasible"])
            continue
        violated = (
            ", ".join(
                t.CONSTRAINT_TEXT[v][1] if v in t.CONSTRAINT_TEXT else t.tuner_text(v)
                for v in entry.get("violated", [])
            )
            or "none"
        )
        rows.append(
            [
                label,
                t.cell(entry["omega_C"], f"{src}/omega_C"),
                t.cell(entry["omega_Q"], f"{src}/omega_Q"),
                t.cell(entry["objective"], f"{src}/objective"),
                t.cell(entry["worst_Ms"], f"{src}/worst_Ms", 3),
                t.cell(entry["worst_disk_margin"], f"{src}/worst_disk_margin", 3),
                t.cell(entry["worst_gain_margin_dB"], f"{src}/worst_gain_margin_dB", 3),
                t.cell(entry["worst_phase_margin_deg"], f"{src}/worst_phase_margin_deg", 3),
                violated,
            ]
        )
    return t.table(
        "comparison",
        [
            "The tuned designs beside the paper's hand-picked gains (section IV of the paper: "
            "ω_C = 50π and 30·2π rad/s; its conclusion, section VI: 50·2π rad/s) and the "
            "PID+DOB baseline tuned under the same constraints, all on the same digital "
            "implementation, plant samples and constraints (worst case over the J_L range; "
            "GM in either direction; objective: ",
            t.sec("tuning"),
            ", smaller is better).",
        ],
        [
            "design",
            ["ω_C (rad/s)"],
            ["ω_Q (rad/s)"],
            objective_heading(r.tuning.spec.objective),
            "Ms",
            "disk α",
            "GM (dB)",
            "PM (°)",
            "violates",
        ],
        rows,
        "lrrrrrrrl",
        size="small",
    )


def robust_recommended(ctx: Context) -> bool:
    """Whether the robust row is what the report recommends (the design goals may recommend
    the interpolating schedule instead)."""
    from srcdob.reports.goal_table import recommendation

    return ctx.r.tuning is None or recommendation(ctx.r.tuning).kind == "robust"
