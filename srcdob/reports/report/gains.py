"""Section 8, the gain tables and the interpolating schedule."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from srcdob.reports.document import Block

if TYPE_CHECKING:
    from srcdob.pipeline import Tuning
from srcdob.reports.report import text as t
from srcdob.reports.report.context import Context
from srcdob.reports.report.text import fmt


def build_gains(ctx: Context) -> None:
    r = ctx.r
    if r.tuning is None or ctx.gains is None:
        ctx.section("gains", "Gain tables", [t.p("No gain table: the tuning did not produce one.")])
        return
    table = r.tuning.table
    gains_rows, robust_rows = [], []
    for k, row in enumerate(table.rows):
        src = f"gains:rows/{k}"
        name = "robust" if k == 0 else f"bin {k}"
        gains_rows.append(
            [
                name,
                t.interval6(*row.J_L_range),
                t.cell(row.nominal_J_L, f"{src}/nominal_J_L", 6),
                t.cell(row.omega_C, f"{src}/omega_C", 6),
                t.cell(row.omega_Q, f"{src}/omega_Q", 6),
                t.cell(row.gamma, f"{src}/gamma", 6),
                t.cell(row.kp, f"{src}/kp", 6),
                t.cell(row.ki, f"{src}/ki", 6),
                t.cell(row.kd, f"{src}/kd", 6),
                t.cell(row.q_pole, f"{src}/q_pole", 6),
            ]
        )
        robust_rows.append(
            [
                name,
                "yes" if row.stable else "NO",
                t.cell(row.worst_disk_margin, f"{src}/worst_disk_margin", 3),
                t.cell(row.worst_Ms, f"{src}/worst_Ms", 3),
                t.cell(row.worst_gain_margin_dB, f"{src}/worst_gain_margin_dB", 3),
                t.cell(row.worst_phase_margin_deg, f"{src}/worst_phase_margin_deg", 3),
                t.cell(row.worst_decay_rate, f"{src}/worst_decay_rate", 3),
                t.cell(row.worst_damping, f"{src}/worst_damping", 3),
                t.binding_text(row.binding, row.binding_J_L).replace(" (interior optimum)", ""),
            ]
        )
    first = table.rows[0]
    blocks: list[Block] = [
        t.p(
            f"Controller {t.CONTROLLER_NAMES.get(table.controller, table.controller)}, sample "
            f"time {fmt(ctx.study.implementation.sample_time)} s; "
            f"the same for every row: α = {fmt(first.alpha, 6)} kg·m², β = "
            f"{fmt(first.beta, 6)} N·m·s/rad (B_Mn = 0 design), δ = {fmt(first.delta, 6)} "
            "N·m·s/rad. Gains at 6 significant digits (the files hold every digit). As in "
            "tuning/gains.md; the C header tuning/gains.h holds the same rows with the "
            "difference equations."
        ),
        t.table(
            "gain-table",
            [
                "Gains of each row (C_FB's k_p, k_i, k_d); a_Q = exp(−ω_Q T_s) is the pole of "
                "the discretised Q filter."
            ],
            [
                "row",
                "J_L range (kg·m²)",
                "J_Ln (kg·m²)",
                "ω_C (rad/s)",
                "ω_Q (rad/s)",
                "γ (kg·m²)",
                "k_p (1/s²)",
                "k_i (1/s³)",
                "k_d (1/s)",
                "a_Q",
            ],
            gains_rows,
            "llrrrrrrrr",
            size="small",
        ),
        t.table(
            "robustness-table",
            ["Worst-case robustness of each row over its J_L range (GM in either direction)."],
            [
                "row",
                "stable",
                "disk α",
                "Ms",
                "GM (dB)",
                "PM (°)",
                "decay (1/s)",
                "ζ_min",
                "binding",
            ],
            robust_rows,
            "lcrrrrrrl",
            size="small",
        ),
    ]
    blocks += schedule_blocks(r.tuning)
    blocks += codegen_blocks(ctx)
    ctx.section("gains", "Gain tables", blocks)


def schedule_blocks(tuning: Tuning) -> list[Block]:
    """The interpolating schedule: its form and coefficients, and a few of its rows (numbers
    from its record in gains.json)."""
    if tuning.schedule_failure is not None:
        return [t.p(f"No interpolating schedule: {tuning.schedule_failure}")]
    if tuning.scheduled is None:
        return []
    scheduled = tuning.scheduled.as_dict()
    table = scheduled["table"]
    step = max(1, (len(table) - 1) // 8)
    picks = sorted({*range(0, len(table), step), len(table) - 1})
    rows = []
    for k in picks:
        row = table[k]
        src = f"gains:meta/scheduled/table/{k}"
        rows.append(
            [
                t.cell(row["J_L"], f"{src}/J_L", 6),
                t.cell(row["omega_C"], f"{src}/omega_C", 6),
                t.cell(row["omega_Q"], f"{src}/omega_Q", 6),
                t.cell(row["kp"], f"{src}/kp", 6),
                t.cell(row["worst_Ms"], f"{src}/worst_Ms", 3),
                t.cell(row["worst_disk_margin"], f"{src}/worst_disk_margin", 3),
                t.cell(row["worst_decay_rate"], f"{src}/worst_decay_rate", 3),
                t.cell(row["objective_ratio"], f"{src}/objective_ratio", 3),
            ]
        )
    coefficients = "; ".join(
        f"{symbol}: " + ", ".join(fmt(c, 6) for c in scheduled[f"{key}_coefficients"])
        for key, symbol in (("omega_C", "ω_C"), ("omega_Q", "ω_Q"))
    )
    verdict = (
        f"It meets every constraint at each of the {len(table)} frozen J_L values checked."
        if scheduled["meets_constraints"]
        else "It does NOT meet every constraint: "
        + t.tuner_text("; ".join(scheduled["violations"][:3]))
        + "."
    )
    return [
        t.p(
            "Interpolating schedule (tuning/schedule.csv, tuning/gains.h, tuning/gains.json): "
            f"ln ω = Σ c_i xⁱ with x = ln(J_L/{fmt(scheduled['center'])})"
            f"/{fmt(scheduled['half_span'])}, degree {scheduled['degree']}, the controller "
            "at each J_L designed with J_Ln = J_L; fitted to the best fixed designs of "
            f"narrow bins at {len(scheduled['anchors'])} anchors. Coefficients c_0, c_1, … of "
            f"{coefficients}. {verdict}"
        ),
        t.table(
            "schedule-table",
            [
                "The interpolating schedule at some of its frozen J_L values (worst case on "
                "the plant at that J_L; objective relative to the anchors' narrow-bin "
                "designs)."
            ],
            [
                "J_L (kg·m²)",
                "ω_C (rad/s)",
                "ω_Q (rad/s)",
                "k_p (1/s²)",
                "Ms",
                "disk α",
                "decay (1/s)",
                "objective ratio",
            ],
            rows,
            "rrrrrrrr",
            size="small",
        ),
    ]


def codegen_blocks(ctx: Context) -> list[Block]:
    """The C library of the tuned designs that ``srcdob run`` wrote into ``codegen/``: its
    files and what each holds, and what a single-precision build changes."""
    library = ctx.codegen
    if library is None:
        return [
            t.p(
                "Controller code for the drive: srcdob run writes the C99 library of these "
                "designs into codegen/; srcdob codegen --gains tuning/gains.json --out DIR "
                "writes it from the gain table alone."
            )
        ]
    rows = [[[{"code": f"codegen/{name}"}], _about(about)] for name, about in library.about.items()]
    changes = [row.largest_change() for row in library.check]
    finite = [c for c in changes if not math.isnan(c)]
    precision = (
        f" With every number rounded to single precision (the float build), the margins of "
        f"the {len(library.check)} checked design points change by at most "
        f"{fmt(max(finite), 2)} relative (codegen/codegen.json)."
        if finite
        else ""
    )
    return [
        t.p(
            {"b": "Controller code for the drive. "},
            "The C99 library that runs these designs on the drive: a step function per "
            "controller that implements the digital controller exactly as it is analysed "
            "here (same blocks, same arithmetic; double and float builds from one source), "
            "the binned schedule with bumpless switching and the interpolating schedule, the "
            "torque limit with anti-windup (codegen/README.md shows how to call it from a "
            f"control interrupt).{precision}",
        ),
        t.table(
            "codegen-files",
            ["The generated files (regenerate rather than edit)."],
            ["file", "what it holds"],
            rows,
            "ll",
            size="small",
        ),
    ]


def _about(text: str) -> list[Any]:
    """What a generated file holds, in the report's words: controllers by name, identifiers
    and compiler flags (words with ``_``) as code."""
    out: list[Any] = []
    for k, word in enumerate(t.tuner_text(text).split(" ")):
        space = " " if k else ""
        if "_" in word:
            out += [space, {"code": word.rstrip(".,;:)")}, word[len(word.rstrip(".,;:)")) :]]
        else:
            out.append(space + word)
    return out
