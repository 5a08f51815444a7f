"""``srcdob tune``: robust ω_C, ω_Q over the J_L range, a schedule over J_L bins, gain tables."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from srcdob.commands import add_config, add_out, study_from_args
from srcdob.controllers import make_controller
from srcdob.errors import CheckFailed, InputError
from srcdob.io import staged_output
from srcdob.optimise.config import TUNABLE_CONTROLLERS, TuningSpec, geometric_bins
from srcdob.optimise.tables import GainRow, GainTable, gain_fields, to_json
from srcdob.optimise.tune import Evaluation, Progress, TuningResult, evaluate, tune_range
from srcdob.optimise.writers import to_c_header, to_csv, to_latex, to_markdown
from srcdob.params import Study

__all__ = ["add_arguments", "run", "tune_study"]

_TWO_PI = 2 * math.pi
# the paper's hand-picked values (sections IV, VI and the conclusion)
PAPER_POINTS: dict[str, list[tuple[str, float, float]]] = {
    "src+srcdob": [
        ("paper, section IV (omega_C = 50π)", 50 * math.pi, 600 * _TWO_PI),
        ("paper, conclusion (omega_C = 50·2π)", 50 * _TWO_PI, 600 * _TWO_PI),
    ],
    "pid+dob": [("paper (omega_C = 30·2π, omega_Q = 25·2π)", 30 * _TWO_PI, 25 * _TWO_PI)],
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    add_out(parser)
    parser.add_argument(
        "--controller",
        choices=TUNABLE_CONTROLLERS,
        default=None,
        help="controller to tune (default: [tuning].controller, src+srcdob)",
    )
    parser.add_argument(
        "--no-schedule", action="store_true", help="only the robust design for the whole range"
    )


def _row(result: TuningResult, study: Study) -> GainRow:
    from srcdob.digital import difference_equations

    ev = result.evaluation
    blocks = difference_equations(ev.controller, study.implementation)["blocks"]
    return GainRow(
        J_L_range=result.J_L_range,
        **gain_fields(ev.controller, study.implementation.sample_time),
        stable=ev.report.stable,
        objective=ev.objective,
        **ev.report.worst_fields(),
        binding=result.binding,
        binding_J_L=result.binding_J_L,
        difference_equations={k: {"b": v["b"], "a": v["a"]} for k, v in blocks.items()},
    )


def _summary(ev: Evaluation) -> dict[str, Any]:
    w = ev.report.worst_fields()
    return {
        "omega_C": ev.controller.omega_C,
        "omega_Q": ev.controller.omega_Q,
        "objective": ev.objective,
        "disturbance": ev.disturbance,
        "disturbance_J_L": ev.disturbance_J_L,
        "steady_state_error": ev.steady_state_error,
        "verdict": ev.report.verdict,
        "violated": list(ev.violated),
        **w,
        "warnings": list(ev.report.warnings),
    }


def tune_study(study: Study, spec: TuningSpec, schedule: bool = True) -> dict[str, Any]:
    """Tune the robust design and the schedule; evaluate the paper's points and the baseline.

    Returns ``{"table": GainTable, "comparison": [...], "results": [...]}``.
    """
    rng = study.range_of("J_L")
    bins = geometric_bins(*rng, spec.bins) if schedule and rng[0] < rng[1] else []
    baseline = "pid+dob" if spec.controller == "src+srcdob" else "src+srcdob"
    progress = Progress(spec.multistart * (2 + len(bins)), "srcdob tune")
    robust = tune_range(study, spec, progress=progress.step)
    results = [robust]
    for lo, hi in bins:
        results.append(tune_range(study, spec, (lo, hi), math.sqrt(lo * hi), progress.step))
    rows = [_row(r, study) for r in results]
    comparison: list[dict[str, Any]] = [
        {
            "label": f"tuned {spec.controller} (robust, whole range)",
            "controller": spec.controller,
            **_summary(robust.evaluation),
            "binding": robust.binding,
            "binding_J_L": robust.binding_J_L,
        }
    ]
    for label, wC, wQ in PAPER_POINTS[spec.controller]:
        ctrl = make_controller(spec.controller, study.plant, wC, wQ, b_mn_zero=spec.b_mn_zero)
        comparison.append(
            {"label": label, "controller": spec.controller, **_summary(evaluate(ctrl, study, spec))}
        )
    base_spec = TuningSpec.from_mapping(
        {**study.tuning, "controller": baseline}, study.implementation
    )
    try:
        base = tune_range(study, base_spec, progress=progress.step)
        comparison.append(
            {
                "label": f"tuned {baseline} (same constraints)",
                "controller": baseline,
                **_summary(base.evaluation),
                "binding": base.binding,
                "binding_J_L": base.binding_J_L,
            }
        )
    except CheckFailed as err:  # the baseline may be infeasible where the tuned design is not
        comparison.append(
            {
                "label": f"tuned {baseline}",
                "controller": baseline,
                "infeasible": str(err).splitlines()[0],
            }
        )
    for label, wC, wQ in PAPER_POINTS[baseline]:
        ctrl = make_controller(baseline, study.plant, wC, wQ, b_mn_zero=spec.b_mn_zero)
        comparison.append(
            {"label": label, "controller": baseline, **_summary(evaluate(ctrl, study, base_spec))}
        )
    meta = {
        "study": study.name,
        "tuning": spec.as_dict(),
        "objective": _objective_text(spec, study),
        "rows": ["robust design for the whole range"]
        + [f"schedule bin {i + 1}" for i in range(len(bins))],
        "active_constraints": [[list(a) for a in r.active] for r in results],
        "comparison": comparison,
        "warnings": list(study.warnings) + list(robust.evaluation.report.warnings),
    }
    table = GainTable(
        study.plant, study.uncertainty, study.implementation, spec.controller, tuple(rows), meta
    )
    return {"table": table, "comparison": comparison, "results": results}


def _objective_text(spec: TuningSpec, study: Study) -> str:
    weight = spec.effective_motor_weight(study.plant.n)
    return (
        f"{spec.objective}: worst case over the J_L samples of T_s·Σ_(k<N) θ_L[k]² after a unit "
        f"step of d_L plus {weight:.6g} × the same for d_M (N = horizon/T_s, horizon = "
        f"{spec.horizon:g} s; digital loop, exact closed-loop simulation)"
        if spec.objective == "disturbance"
        else f"{spec.objective} (optimise/config.py TuningSpec); "
        "row objective values in those units"
    )


def _fmt(value: Any, digits: int = 4) -> str:
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return "-" if value is None else str(value)


def comparison_markdown(comparison: list[dict[str, Any]]) -> str:
    """The tuned designs beside the paper's points, as a Markdown table."""
    heads = [
        "design",
        "omega_C",
        "omega_Q",
        "objective",
        "worst Ms",
        "worst disk margin",
        "worst GM dB",
        "worst PM deg",
        "worst decay 1/s",
        "worst damping",
        "steady-state θ_L per N·m",
        "violates",
    ]
    keys = [
        "omega_C",
        "omega_Q",
        "objective",
        "worst_Ms",
        "worst_disk_margin",
        "worst_gain_margin_dB",
        "worst_phase_margin_deg",
        "worst_decay_rate",
        "worst_damping",
        "steady_state_error",
    ]
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for entry in comparison:
        if "infeasible" in entry:
            lines.append(f"| {entry['label']} | infeasible: {entry['infeasible']} |")
            continue
        cells = [
            entry["label"],
            *[_fmt(entry.get(k)) for k in keys],
            ", ".join(entry.get("violated", [])) or "none",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return (
        "# Tuned designs and the paper's hand-picked values\n\nSame digital implementation, "
        "same plant samples and constraints. PID+DOB feeds back θ_M only and keeps a "
        "steady-state load-angle error under a load step, so its objective grows with the "
        "horizon: compare on the finite horizon and read the steady-state column.\n\n"
        + "\n".join(lines)
        + "\n"
    )


def _binding_text(binding: str, J_L: Any) -> str:
    if binding == "none":
        return "none (interior optimum)"
    where = isinstance(J_L, float) and math.isfinite(J_L)
    return f"{binding} @ J_L={J_L:.3g}" if where else binding


def summary_table(table: GainTable, comparison: list[dict[str, Any]]) -> str:
    """The designs in a few readable columns for the terminal: the tuned rows, then the
    paper's points and the baseline (whose last column lists the constraints they break)."""
    heads = (
        "design",
        "ω_C rad/s",
        "(Hz)",
        "ω_Q rad/s",
        "(Hz)",
        "objective",
        "Ms",
        "disk α",
        "GM dB",
        "PM deg",
        "decay 1/s",
        "binding constraint (where) / violates",
    )
    lines: list[tuple[str, ...]] = []

    def cells(label: str, values: dict[str, Any], last: str) -> tuple[str, ...]:
        wQ = values.get("omega_Q")
        return (
            label,
            f"{values['omega_C']:.4g}",
            f"{values['omega_C'] / _TWO_PI:.4g}",
            _fmt(wQ),
            "-" if wQ is None else f"{wQ / _TWO_PI:.4g}",
            f"{values['objective']:.4g}",
            f"{values['worst_Ms']:.3f}",
            f"{values['worst_disk_margin']:.3f}",
            f"{values['worst_gain_margin_dB']:.1f}",
            f"{values['worst_phase_margin_deg']:.1f}",
            f"{values['worst_decay_rate']:.3g}",
            last,
        )

    for row, label in zip(table.rows, table.meta["rows"], strict=True):
        lines.append(cells(label, row.__dict__, _binding_text(row.binding, row.binding_J_L)))
    for entry in comparison[1:]:
        if "infeasible" in entry:
            lines.append((entry["label"], *["-"] * 10, f"infeasible: {entry['infeasible']}"))
            continue
        last = (
            _binding_text(entry["binding"], entry.get("binding_J_L"))
            if "binding" in entry
            else "violates: " + (", ".join(entry["violated"]) or "none")
        )
        lines.append(cells(entry["label"], entry, last))
    widths = [max(len(r[i]) for r in (heads, *lines)) for i in range(len(heads))]
    text = []
    for r in (heads, *lines):
        first = r[0].ljust(widths[0])
        middle = [r[i].rjust(widths[i]) for i in range(1, len(r) - 1)]
        text.append("  ".join([first, *middle, r[-1]]).rstrip())
    return "\n".join(text)


def run(args: argparse.Namespace) -> int:
    study = study_from_args(args)
    tuning = dict(study.tuning)
    if args.controller is not None:
        tuning["controller"] = args.controller
    spec = TuningSpec.from_mapping(tuning, study.implementation)
    if "J_L" not in study.uncertainty:
        raise InputError("uncertainty.J_L", None, "a J_L range is required for tuning")
    out = tune_study(study, spec, schedule=not args.no_schedule)
    table: GainTable = out["table"]
    with staged_output(args.out) as stage:
        stage.write_text("gains.json", to_json(table))
        stage.write_text("gains.csv", to_csv(table))
        stage.write_text("gains.md", to_markdown(table))
        stage.write_text("gains.tex", to_latex(table))
        stage.write_text("gains.h", to_c_header(table))
        stage.write_text("comparison.md", comparison_markdown(out["comparison"]))
    print(summary_table(table, out["comparison"]))
    print(
        f"wrote {args.out}/gains.json, gains.csv, gains.md, gains.tex, gains.h, comparison.md",
        file=sys.stderr,
    )
    return 0
