"""Which gains to use: the recommended design, the rule that chose it, and every goal — hard and
soft, in physical units — for it, the paper's gains and the tuned baseline, with ratios and the
channels where the recommendation loses said in words (``goals.md`` and the report's summary).

Every value of a design is the worst case over the tuner's plant samples of the study's J_L
range (the margins refined between the samples); the interpolating schedule's is the worst over
its frozen J_L values (each value at one J_L, the schedule's gains at that J_L).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from srcdob.optimise.goals import GOALS, SOFT_GOALS

if TYPE_CHECKING:
    from srcdob.optimise.tune import Evaluation
    from srcdob.pipeline import ComparedDesign, Tuning

__all__ = [
    "GoalColumn",
    "GoalRow",
    "Recommendation",
    "design_label",
    "goal_columns",
    "goal_rows",
    "goal_sentences",
    "goal_summary",
    "recommendation",
]

_SCHEDULE_GAIN = 0.9  # the schedule is recommended when its worst case is at most this × robust


def design_label(controller: str, origin: str) -> str:
    """How a design is named everywhere in the goals' tables and figures: whose gains, which
    controller (``SRC+SRCDOB, tuned``, ``SRC+SRCDOB, paper §IV``, ``PID+DOB, tuned``)."""
    from srcdob.reports.report.text import design_name

    return design_name(controller, origin)


@dataclass(frozen=True)
class Recommendation:
    """What to put on the drive: ``"robust"`` (the first row of the gain table) or
    ``"schedule"`` (the interpolating schedule), and why, in a sentence."""

    kind: str
    why: str


def _schedule_worst(tuning: Tuning) -> float:
    """The schedule's largest normalised goal over its frozen J_L values (∞ without one)."""
    scheduled = tuning.scheduled
    if scheduled is None or not scheduled.checks:
        return math.inf
    return max(float(row["objective"]) for row in scheduled.checks)


def recommendation(tuning: Tuning) -> Recommendation:
    """The robust row, unless the interpolating schedule meets every check at its frozen J_L
    values and its largest normalised goal over the range is at least 10 % lower than the
    robust row's (then the drive's knowledge of J_L is worth the schedule's complexity)."""
    robust = tuning.robust.evaluation.objective
    scheduled = tuning.scheduled
    if tuning.spec.objective != "goals":
        return Recommendation("robust", "the robust row, one design for the whole range")
    worst = _schedule_worst(tuning)
    if scheduled is None:
        why = "the robust row, one design for the whole range (no schedule was tuned)"
    elif not scheduled.meets_constraints:
        why = (
            "the robust row, one design for the whole range: the interpolating schedule "
            f"breaks {len(scheduled.violations)} checks between its anchors "
            f"(e.g. {scheduled.violations[0]})"
        )
    elif worst <= _SCHEDULE_GAIN * robust:
        return Recommendation(
            "schedule",
            "the interpolating schedule (schedule.csv; it needs J_L on the drive): its "
            f"largest normalised goal over the range is {worst:.3g} against {robust:.3g} for "
            "the robust row, and it meets every check at each frozen J_L",
        )
    else:
        why = (
            "the robust row, one design for the whole range: the interpolating schedule "
            f"lowers the largest normalised goal only to {worst:.3g} (from {robust:.3g}), "
            f"less than the {1 - _SCHEDULE_GAIN:.0%} that would pay for knowing J_L"
        )
    return Recommendation("robust", why)


@dataclass(frozen=True)
class GoalRow:
    """One line of the goal table: a goal's title, ``"soft"`` or ``"hard"``, the key of its
    value (:func:`design_values`), its unit, the limit's or target's text and whether larger
    values are better."""

    title: str
    kind: str
    key: str
    unit: str
    limit: str
    larger_better: bool


@dataclass(frozen=True)
class GoalColumn:
    """One design of the goal table: its label, what its values are the worst case over, and
    the values keyed as :func:`design_values`."""

    label: str
    over: str
    values: Mapping[str, float]


def _rows(tuning: Tuning) -> list[GoalRow]:
    spec = tuning.spec
    rows = []
    for goal in spec.goals:
        g = GOALS[goal]
        target = spec.target(goal)
        rows.append(
            GoalRow(
                g.title,
                "soft",
                goal,
                g.unit,
                "" if target is None else f"target {target:.3g}",
                False,
            )
        )
    margins = (
        ("peak sensitivity Ms", "worst_Ms", "", f"≤ {spec.max_Ms:g}", False),
        ("disk margin α", "worst_disk_margin", "", f"≥ {spec.min_disk_margin:g}", True),
        ("gain margin", "worst_gain_margin_dB", "dB", f"≥ {spec.min_gain_margin_dB:g}", True),
        ("phase margin", "worst_phase_margin_deg", "°", f"≥ {spec.min_phase_margin_deg:g}", True),
        ("slowest decay rate", "worst_decay_rate", "1/s", f"≥ {spec.min_decay_rate:.3g}", True),
        ("least damping ζ", "worst_damping", "", f"≥ {spec.min_damping:.3g}", True),
    )
    rows += [
        GoalRow(title, "hard", key, unit, limit, better)
        for title, key, unit, limit, better in margins
    ]
    if "torque_noise" not in spec.goals or math.isfinite(spec.max_torque_noise):
        limit = (
            f"≤ {spec.max_torque_noise:.3g}" if math.isfinite(spec.max_torque_noise) else "no limit"
        )
        rows.append(GoalRow("torque noise (limit)", "hard", "torque_noise", "N·m", limit, False))
    peak = f"≤ {spec.max_peak_torque:.3g}" if math.isfinite(spec.max_peak_torque) else "no limit"
    rows.append(GoalRow("peak torque", "hard", "peak_torque", "N·m", peak, False))
    return rows


def design_values(ev: Evaluation) -> dict[str, float]:
    """The values of the goal table of an evaluated design: the goals in their shown units
    (keys of :data:`srcdob.optimise.goals.GOALS`) and the worst-case margins (``worst_*``)."""
    out = {k: float(v) for k, v in ev.report.worst_fields().items() if k.startswith("worst_")}
    if ev.goals is not None:
        out |= {k: ev.goals.shown(k) for k in (*SOFT_GOALS, "peak_torque")}
    return out


def schedule_values(
    rows: Sequence[Mapping[str, Any]], table: Sequence[GoalRow]
) -> dict[str, float]:
    """The interpolating schedule's values: the worst over its frozen J_L rows of each line of
    the goal table (the largest of a goal or Ms, the smallest of a margin)."""
    out: dict[str, float] = {}
    for line in table:
        column = GOALS[line.key].column if line.key in GOALS else line.key
        values = [float(r[column]) for r in rows if column in r]
        if values:
            out[line.key] = min(values) if line.larger_better else max(values)
    return out


def goal_columns(tuning: Tuning) -> list[GoalColumn]:
    """The designs of the goal table: the recommended one first (with the robust row beside it
    when the schedule is recommended), then the paper's §IV gains and the tuned baseline."""
    comparison = tuning.comparison
    spec = tuning.spec
    samples = f"worst over {spec.grid_points} plant samples, refined"
    rec = recommendation(tuning)
    robust = comparison.robust
    columns = []
    scheduled = tuning.scheduled
    if rec.kind == "schedule" and scheduled is not None:
        over = f"worst over {len(scheduled.checks)} frozen J_L"
        values = schedule_values(scheduled.checks, _rows(tuning))
        columns.append(GoalColumn("recommended: interpolating schedule", over, values))
        columns.append(
            _column(f"{design_label(robust.controller, 'tuned')} (robust row)", robust, samples)
        )
    else:
        label = f"recommended: {design_label(robust.controller, 'tuned')} (robust row)"
        columns.append(_column(label, robust, samples))
    paper = comparison.paper(spec.controller)
    if paper:
        columns.append(_column(design_label(spec.controller, "paper"), paper[0], samples))
    baseline = comparison.baseline
    columns.append(_column(design_label(baseline.controller, "tuned"), baseline, samples))
    return columns


def _column(label: str, design: ComparedDesign, over: str) -> GoalColumn:
    values = design_values(design.evaluation) if design.evaluation is not None else {}
    return GoalColumn(label, over, values)


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return "∞" if x == math.inf else "–"
    return f"{x:.3g}"


def goal_rows(tuning: Tuning) -> tuple[list[str], list[list[str]]]:
    """The goal table: heading and rows of text (values in their units; ratios of the
    recommended design's value to each other design's)."""
    columns = goal_columns(tuning)
    compared = _compared(columns)
    head = ["goal", "soft or hard: target or limit", *[c.label for c in columns]]
    head += [f"recommended ÷ {c.label}" for c in compared]
    rows = []
    for line in _rows(tuning):
        values = [c.values.get(line.key, math.nan) for c in columns]
        unit_text = f" ({line.unit})" if line.unit else ""
        limit = f"{line.kind}: {line.limit}" if line.limit else line.kind
        row = [f"{line.title}{unit_text}", limit, *[_fmt(v) for v in values]]
        for other in compared:
            theirs = other.values.get(line.key, math.nan)
            ok = math.isfinite(values[0]) and math.isfinite(theirs) and theirs != 0
            row.append(f"{values[0] / theirs:.3g}×" if ok else "–")
        rows.append(row)
    return head, rows


def _compared(columns: Sequence[GoalColumn]) -> list[GoalColumn]:
    """The designs the recommendation's ratios are against: the paper's gains and the
    baseline (not the robust row beside a recommended schedule: it is the same design rule)."""
    return [c for c in columns[1:] if "(robust row)" not in c.label or c is columns[0]]


def _losses(tuning: Tuning, mine: GoalColumn, other: GoalColumn) -> str:
    """The sentence naming every goal where ``mine`` is worse than ``other``."""
    worse = []
    compared = 0
    for line in _rows(tuning):
        a, b = mine.values.get(line.key, math.nan), other.values.get(line.key, math.nan)
        if not (math.isfinite(a) and math.isfinite(b)) or b == 0:
            continue
        compared += 1
        ratio = a / b
        if (ratio < 1 - 1e-3) if line.larger_better else (ratio > 1 + 1e-3):
            unit = f" {line.unit}" if line.unit else ""
            worse.append(f"{line.title} {ratio:.3g}× ({_fmt(a)} against {_fmt(b)}{unit})")
    if not compared:
        return f"No goal has a value for both it and {other.label}: nothing to compare."
    if not worse:
        return f"Not worse than {other.label} on any of the {compared} goals with values."
    return f"Worse than {other.label}: " + "; ".join(worse) + "."


def goal_sentences(tuning: Tuning) -> list[str]:
    """The recommendation and its rule, what the values are the worst case over, the
    schedule's bins in words, then every channel where the recommendation is worse than the
    paper's gains or the baseline."""
    rec = recommendation(tuning)
    robust = tuning.robust.evaluation
    spec = tuning.spec
    lines = [f"Recommended: {rec.why}."]
    columns = goal_columns(tuning)
    if spec.objective == "goals":
        normalised = ", ".join(
            f"{GOALS[g].key.replace('_', ' ')} {v:.3g}" for g, v in robust.normalised
        )
        lines.append(
            "Rule: the largest normalised soft goal (weight × value / target; 1: the target just "
            f"met) is minimised under every hard goal; the robust row reaches {normalised}."
        )
        if tuning.reference is not None:
            lines.append(f"Targets: {tuning.reference.how}.")
    else:
        lines.append(f"Rule: objective {spec.objective!r} (the classical rule of [tuning]).")
    lo, hi = tuning.study.range_of("J_L")
    samples = (
        f"over {spec.grid_points} plant samples of J_L ∈ [{lo:.4g}, {hi:.4g}] kg·m², the "
        "margins refined between them"
    )
    if rec.kind == "schedule" and tuning.scheduled is not None:
        lines.append(
            "Each value is a worst case: the schedule's over its "
            f"{len(tuning.scheduled.checks)} frozen J_L values, each other design's {samples}; "
            "all for the digital loop."
        )
    else:
        lines.append(f"Each value is the worst case {samples}, for the digital loop.")
    lines += _bin_sentences(tuning)
    lines += [_losses(tuning, columns[0], other) for other in columns[1:]]
    return lines


def goal_summary(tuning: Tuning) -> str:
    """The recommendation in one sentence that starts with a capital."""
    why = recommendation(tuning).why
    return why[:1].upper() + why[1:] + "."


def _bin_sentences(tuning: Tuning) -> list[str]:
    """The schedule bins in words: how far they moved from the robust design, and the notes
    and jumps the tuner recorded."""
    meta = tuning.table.meta
    out = [str(note) + "." for note in meta.get("bin_notes", [])]
    out += [f"Warning: {jump}." for jump in meta.get("schedule_jumps", [])]
    if tuning.spec.objective == "goals" and tuning.results[1:]:
        out.append(
            f"The schedule bins are designed with the nominal J_L at each bin's centre; each "
            f"stays as near the robust row's ω_C and ω_Q as {tuning.spec.schedule_slack:.0%} of "
            "its largest normalised goal allows, so that flat goals do not scatter the gains."
        )
    return out
