"""Writers: the result objects of :mod:`srcdob.pipeline` as files and as terminal text.

Each ``write_*`` stages the files of one stage into a :class:`srcdob.io.StagedOutput` (nothing
reaches the disk until the stage commits); each ``*_text`` is what the command prints. The
files are pure functions of the results, so a rerun is byte-identical.
"""

from __future__ import annotations

import math
import re
import textwrap
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from srcdob.errors import InputError
from srcdob.io import StagedOutput
from srcdob.optimise.metrics import WORST_KEYS
from srcdob.reports.escape import md_text

if TYPE_CHECKING:
    from srcdob.analysis import BodeSet
    from srcdob.optimise.tables import GainTable
    from srcdob.pipeline import Analysis, CertificateSet, Simulation, Tuning, Verification
    from srcdob.symbolic.artifacts import Derivation
    from srcdob.symbolic.errata import Erratum

__all__ = [
    "FIGURE_FORMATS",
    "analysis_text",
    "certificates_markdown",
    "certificates_text",
    "comparison_markdown",
    "csv_text",
    "derivation_text",
    "figure_files",
    "parse_formats",
    "simulation_text",
    "slug",
    "tuning_text",
    "unstable_analysis_text",
    "verification_text",
    "write_analysis",
    "write_certificates",
    "write_derivation",
    "write_simulation",
    "write_tuning",
]

FIGURE_FORMATS = ("png", "svg", "pdf")
_TWO_PI = 2 * math.pi


def parse_formats(text: str, field: str = "formats") -> tuple[str, ...]:
    """Figure formats from a comma-separated list (``"png,svg"``), in the order given.

    >>> parse_formats("PNG, svg,png")
    ('png', 'svg')
    """
    chosen = tuple(dict.fromkeys(f.strip().lower() for f in text.split(",") if f.strip()))
    if not chosen or any(f not in FIGURE_FORMATS for f in chosen):
        raise InputError(field, text, f"choose from {', '.join(FIGURE_FORMATS)}")
    return chosen


def figure_files(stage: StagedOutput, stem: str, fig: Any, formats: Sequence[str]) -> None:
    """Stage a figure in each of ``formats`` (:func:`srcdob.reports.figures.figure_files`;
    imported on first use, so that writers without figures do not load matplotlib)."""
    from srcdob.reports.figures import figure_files as stage_figure

    stage_figure(stage, stem, fig, formats)


def slug(name: str) -> str:
    """A file-name-safe form of a controller label.

    >>> slug("src+srcdob")
    'src-srcdob'
    """
    return re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-")


def csv_text(columns: Mapping[str, Any]) -> str:
    """Columns of equal length as CSV text with a header (``%.12g``, deterministic).

    >>> csv_text({"t": [0.0, 0.5], "x": [1, 2]})
    't,x\\n0,1\\n0.5,2\\n'
    """
    names = list(columns)
    data = np.column_stack([np.asarray(columns[name], dtype=float) for name in names])
    rows, width = data.shape
    # one %-format over the whole table (C, not a Python loop per value); "%.12g" % x is
    # f"{x:.12g}" for every float, nan, inf and -0 included
    body = "\n".join([",".join(["%.12g"] * width)] * rows) % tuple(data.ravel().tolist())
    return ",".join(names) + "\n" + (body + "\n" if rows else "")


# ---------------------------------------------------------------------------------------------
# verify and derive


def verification_text(verification: Verification) -> str:
    """The verification table and the errata list, as ``srcdob verify`` prints them."""
    checks = verification.checks
    lines = [f"{'check':<26} {'equations':<14} {'holds':<6} claim"]
    lines.append("-" * 100)
    for c in checks:
        eqs = ", ".join(c.equations)
        claim = textwrap.wrap(c.claim, 52) or [""]
        lines.append(f"{c.id:<26} {eqs:<14} {'yes' if c.holds else 'NO':<6} {claim[0]}")
        lines += [" " * 48 + more for more in claim[1:]]
    failed = [c for c in checks if not c.holds]
    lines.append("")
    lines.append(f"{len(checks) - len(failed)} of {len(checks)} checks hold")
    lines.append("")
    lines.append(f"{'erratum':<10} {'status':<11} note")
    lines.append("-" * 100)
    for e in verification.errata:
        note = textwrap.wrap(e.note, 77) or [""]
        lines.append(f"{e.equation:<10} {e.status:<11} {note[0]}")
        lines += [" " * 22 + more for more in note[1:]]
    lines.append("")
    lines.append(_errata_counts(verification.errata))
    if not verification.proven_now:
        lines.append(
            "(the identities do not depend on the study: this is the outcome of their proof "
            "for this version of the symbolic code, srcdob/data/verification.json; "
            "`srcdob verify` proves every one again)"
        )
    return "\n".join(lines)


def derivation_text(derivation: Derivation) -> str:
    """How many checks hold and how the errata are distributed, in one line."""
    holds = sum(c.holds for c in derivation.checks)
    counts = _errata_counts(derivation.errata)
    return f"{holds} of {len(derivation.checks)} checks hold; errata: {counts}"


def _errata_counts(errata: Sequence[Erratum]) -> str:
    """``"17 holds, 2 convention, 8 wrong"``."""
    statuses = ("holds", "convention", "wrong")
    return ", ".join(f"{sum(e.status == s for e in errata)} {s}" for s in statuses)


def write_derivation(stage: StagedOutput, derivation: Derivation) -> None:
    """``derivation.tex``, ``.md`` and ``.json``."""
    from srcdob.symbolic.artifacts import to_json, to_latex, to_markdown

    stage.write_text("derivation.tex", to_latex(derivation))
    stage.write_text("derivation.md", to_markdown(derivation))
    stage.write_json("derivation.json", to_json(derivation))


# ---------------------------------------------------------------------------------------------
# analyse

_CSV_COLUMNS = (
    "curve",
    "discrete",
    "f_Hz",
    "omega_rad_s",
    "magnitude_dB",
    "phase_deg",
    "re",
    "im",
)


def _csv_field(text: str) -> str:
    """A text field quoted as RFC 4180 wants when it holds a comma, a quote or a line break.

    >>> _csv_field("P_SRC, true plant (digital)")
    '"P_SRC, true plant (digital)"'
    """
    if any(c in text for c in ',"\r\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


def _bode_csv(data: BodeSet) -> str:
    lines = [",".join(_CSV_COLUMNS)]
    row_format = "%s,%d" + ",%.12g" * (len(_CSV_COLUMNS) - 2)  # one format per row: fast
    for row in data.rows():
        cells = tuple(row[c] for c in _CSV_COLUMNS)
        lines.append(row_format % (_csv_field(str(cells[0])), *cells[1:]))
    return "\n".join(lines) + "\n"


def _sweep(analysis: Analysis) -> tuple[str, Any]:
    """Robustness of each controller against J_L: the CSV text and the figure."""
    from srcdob.reports.figures import SWEEP_METRICS, sweep_figure

    values: dict[str, Any] = {}
    metrics: dict[str, dict[str, Any]] = {}
    lines = ["controller,J_L," + ",".join(["stable", *SWEEP_METRICS])]
    for name, report in analysis.robustness.items():
        samples = sorted(report.samples, key=lambda smp: smp.plant.J_L)
        values[name] = np.array([smp.plant.J_L for smp in samples])
        metrics[name] = {
            key: np.array([getattr(smp, key) if smp.stable else np.nan for smp in samples])
            for key in SWEEP_METRICS
        }
        for smp in samples:
            cells = [f"{getattr(smp, key):.10g}" for key in SWEEP_METRICS]
            lines.append(f"{name},{smp.plant.J_L:.10g},{int(smp.stable)}," + ",".join(cells))
    lo, hi = analysis.study.range_of("J_L")
    title = f"Digital-loop robustness over J_L ∈ [{lo:g}, {hi:g}] kg·m² (limits: [tuning])"
    fig = sweep_figure("J_L [kg·m²]", values, metrics, dict(analysis.limits), title)
    return "\n".join(lines) + "\n", fig


def write_analysis(
    stage: StagedOutput, analysis: Analysis, formats: Sequence[str] = FIGURE_FORMATS
) -> None:
    """Per Bode set a CSV and its figure; ``summary.json``; the margins-against-J_L CSV and
    figure."""
    from srcdob.reports.figures import bode_figure

    Ts = analysis.study.implementation.sample_time
    for data in analysis.bode:
        # Fig. 8's curves differ only around the resonance and above: zoom there
        zoom = (1.0, 0.5 / Ts) if data.key.startswith("fig08") else None
        stage.write_text(f"{data.key}.csv", _bode_csv(data))
        figure_files(stage, data.key, bode_figure(data, xlim=zoom), formats)
    stage.write_json("summary.json", analysis.summary())
    robust_csv, robust_fig = _sweep(analysis)
    stage.write_text("margins_vs_J_L.csv", robust_csv)
    figure_files(stage, "margins_vs_J_L", robust_fig, formats)


def unstable_analysis_text(analysis: Analysis) -> str:
    """Why an analysis with an unstable loop fails (the exit-1 line of ``srcdob analyse``)."""
    return (
        f"the digital loop of {', '.join(analysis.unstable)} is unstable on the true plant "
        f"(J_L = {analysis.true_plant.J_L:.4g} kg·m²): its margins and sensitivity functions "
        "describe no working loop"
    )


def analysis_text(analysis: Analysis) -> str:
    """The notes on the controllers, plant summaries, the digital margins on the true plant,
    and robustness over J_L."""
    lines = [f"note: {note}" for note in analysis.notes]
    lines += [analysis.nominal_summary.table(), analysis.true_summary.table()]
    for name, per_loop in analysis.margins.items():
        d = per_loop["digital"].as_dict()
        lines.append(
            f"{name:12} digital margins on the true plant: stable={d['stable']}, "
            f"GM={d['gain_margin_dB']:.2f} dB, PM={d['phase_margin_deg']:.1f} deg, "
            f"disk={d['disk_margin']:.3f}, Ms={d['Ms']:.3f}"
        )
    lines.append("robustness over the J_L range (digital loop; worst case and where):")
    for name, report in analysis.robustness.items():
        cells = ", ".join(
            f"{k.replace('worst_', '')} {w.value:.3g} at J_L = {w.J_L:.3g}"
            for k, w in report.worst.items()
        )
        lines.append(f"  {name:12} {report.verdict}: {cells}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# simulate

_FIGURES = {
    "motor-step": ("fig11_motor_step", "Motor-side step disturbance d_M = 1 N·m (Fig. 11)"),
    "load-step": ("fig12_load_step", "Load-side step disturbance d_L = 120 N·m (Fig. 12)"),
    "tracking": ("fig13_tracking", "Reference tracking (Fig. 13)"),
}


def write_simulation(
    stage: StagedOutput, simulation: Simulation, formats: Sequence[str] = FIGURE_FORMATS
) -> None:
    """Per run a CSV of its signals; per scenario its figure (Figs. 11–14);
    ``simulation.json``."""
    from srcdob.reports.figures import (
        time_response_figure,
        tracking_error_figure,
        tracking_figure,
    )

    for scenario, results in simulation.runs:
        for res in results:
            stage.write_text(
                f"sim_{scenario.name}_{slug(res.controller)}.csv", csv_text(res.columns())
            )
        stem, title = _FIGURES[scenario.name]
        if scenario.name == "tracking":
            figure_files(stage, stem, tracking_figure(results, title), formats)
            figure_files(
                stage,
                "fig14_tracking_error",
                tracking_error_figure(results, "Tracking error (Fig. 14)"),
                formats,
            )
        else:
            figure_files(stage, stem, time_response_figure(results, title), formats)
    stage.write_json("simulation.json", simulation.summary())


def simulation_text(simulation: Simulation) -> str:
    """The notes on the controllers, then one line per run: steady-state, RMS and peak
    load-angle error."""
    lines = [f"note: {note}" for note in simulation.notes]
    lines += [f"{'scenario':12}{'controller':28}{'steady e_L':>14}{'RMS e_L':>12}{'peak e_L':>12}"]
    for scenario, results in simulation.runs:
        for res in results:
            lines.append(
                f"{scenario.name:12}{res.controller:28}{res.steady_state_error:14.4e}"
                f"{res.rms_error:12.4e}{res.peak_error:12.4e}"
            )
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# tune


def _fmt(value: Any, digits: int = 4) -> str:
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return "-" if value is None else str(value)


def comparison_markdown(comparison: Sequence[Mapping[str, Any]], objective: str) -> str:
    """The tuned designs beside the paper's points, as a Markdown table; ``objective``: the
    tuned objective's kind (the column's heading and unit)."""
    from srcdob.reports.objectives import objective_heading

    heads = [
        "design",
        "ω_C (rad/s)",
        "ω_Q (rad/s)",
        objective_heading(objective),
        "worst Ms",
        "worst disk margin",
        "worst GM (dB)",
        "worst PM (°)",
        "worst decay (1/s)",
        "worst damping",
        "steady-state θ_L per N·m of d_L (rad/(N·m))",
        "violates",
    ]
    keys = [
        "omega_C",
        "omega_Q",
        "objective",
        *WORST_KEYS,
        "steady_state_error",
    ]
    from srcdob.reports.report.text import design_name, fmt, paper_key

    # a column's values below 1e-6 of its largest are rounding (SRC+SRCDOB's steady error)
    scale = {
        k: max(
            (abs(v) for e in comparison if isinstance(v := e.get(k), float) and math.isfinite(v)),
            default=0.0,
        )
        for k in keys
    }
    lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
    for entry in comparison:
        origin = "paper" if paper_key(entry["label"]) is not None else "tuned"
        name = design_name(entry["controller"], origin, paper_key(entry["label"]))
        if "infeasible" in entry:
            lines.append(f"| {md_text(name)} | infeasible: {md_text(str(entry['infeasible']))} |")
            continue
        cells = [
            name,
            *[fmt(entry.get(k), 4, zero=1e-6 * scale[k]) for k in keys],
            ", ".join(entry.get("violated", [])) or "none",
        ]
        lines.append("| " + " | ".join(md_text(str(c)) for c in cells) + " |")
    lines.append("")
    lines.append("Values below 10⁻⁶ of their column's largest are shown as 0 (rounding).")
    return (
        "# Tuned designs and the paper's hand-picked values\n\nSame digital implementation, "
        "same plant samples and constraints; lower objectives are better. PID+DOB feeds back "
        "θ_M only and keeps a steady-state load-angle error under a load step: a goal or an "
        "objective over a finite horizon counts that error only up to the horizon, so read "
        "the steady-state column beside it.\n\n" + "\n".join(lines) + "\n"
    )


# every file write_tuning may write (schedule.csv only with an interpolating schedule,
# pareto.csv and its figure only when a Pareto front was computed)
TUNING_FILES = (
    "gains.json",
    "gains.csv",
    "gains.md",
    "gains.tex",
    "gains.h",
    "comparison.md",
    "goals.md",
    "schedule.csv",
    "pareto.csv",
    *(f"fig_pareto.{ext}" for ext in FIGURE_FORMATS),
)


def write_tuning(stage: StagedOutput, tuning: Tuning) -> tuple[str, ...]:
    """The gain table as JSON, CSV, Markdown, LaTeX and a C header, ``comparison.md``, the
    design goals ``goals.md``, with an interpolating schedule ``schedule.csv`` and with a
    Pareto front ``pareto.csv`` and its figure; returns the names of the files staged (in
    the order of :data:`TUNING_FILES`)."""
    from srcdob.optimise.tables import to_json
    from srcdob.reports.gain_tables import schedule_csv, to_c_header, to_csv, to_latex, to_markdown

    table = tuning.table
    before = set(stage.names)
    stage.write_text("gains.json", to_json(table))
    stage.write_text("gains.csv", to_csv(table))
    stage.write_text("gains.md", to_markdown(table))
    stage.write_text("gains.tex", to_latex(table))
    stage.write_text("gains.h", to_c_header(table))
    stage.write_text(
        "comparison.md", comparison_markdown(tuning.comparison.as_dicts(), tuning.spec.objective)
    )
    stage.write_text("goals.md", goals_markdown(tuning))
    dense = schedule_csv(table.meta.get("scheduled"))
    if dense:
        stage.write_text("schedule.csv", dense)
    if tuning.pareto is not None:
        from srcdob.reports.goal_figures import stage_pareto

        stage_pareto(stage, tuning, FIGURE_FORMATS)
    written = set(stage.names) - before
    return tuple(name for name in TUNING_FILES if name in written)


def goals_markdown(tuning: Tuning) -> str:
    """``goals.md``: the design goals, hard and soft, of the recommended design, the paper's
    gains and the tuned baseline, in physical units, with ratios (the report's goal table)."""
    from srcdob.reports.goal_table import goal_rows, goal_sentences

    head, rows = goal_rows(tuning)
    lines = ["# Design goals", ""]
    for sentence in goal_sentences(tuning):
        lines += [md_text(sentence), ""]
    lines.append("| " + " | ".join(md_text(h) for h in head) + " |")
    lines.append("|" + "---|" * len(head))
    lines += ["| " + " | ".join(md_text(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _binding_text(binding: str, J_L: Any) -> str:
    if binding == "none":
        return "none (interior optimum)"
    where = isinstance(J_L, float) and math.isfinite(J_L)
    return f"{binding} @ J_L={J_L:.3g}" if where else binding


def _table_text(table: GainTable, comparison: Sequence[Mapping[str, Any]]) -> str:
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

    def cells(label: str, values: Mapping[str, Any], last: str) -> tuple[str, ...]:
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


def tuning_text(tuning: Tuning) -> str:
    """The settings derived from the study, then the designs in a few readable columns: the
    tuned rows, then the paper's points and the baseline (whose last column lists the
    constraints they break)."""
    spec = tuning.spec
    fs = 1.0 / tuning.study.implementation.sample_time
    notes = dict(spec.derived_notes)
    lines = []
    for name in spec.derived:
        value = getattr(spec, name)
        if name.endswith("_bounds"):
            shown = f"[{value[0]:.6g}, {value[1]:.6g}] rad/s"
        elif name in ("goal_targets", "goal_weights"):
            shown = ", ".join(f"{k} = {v:.4g}" for k, v in value)
        else:
            shown = f"{value:.6g}"
        why = notes.get(
            name, f"derived from the {fs:g} Hz sampling, see optimise.config.sampling_defaults"
        )
        lines.append(f"{name} = {shown} (not in [tuning]: {why})")
    lines.append(_table_text(tuning.table, tuning.comparison.as_dicts()))
    lines.append(f"objective = {tuning.table.meta['objective']}")
    lines += _schedule_text(tuning.table.meta)
    if spec.objective == "goals":
        from srcdob.reports.goal_table import recommendation

        lines.append(f"recommended: {recommendation(tuning).why} (goals.md: every goal)")
    return "\n".join(lines)


def _schedule_text(meta: Mapping[str, Any]) -> list[str]:
    """The interpolating schedule in a few lines, and the binned rows that jump."""
    lines = [f"warning: {jump}" for jump in meta.get("schedule_jumps", [])]
    scheduled = meta.get("scheduled")
    if not isinstance(scheduled, Mapping):
        return lines
    if "infeasible" in scheduled:
        return [*lines, f"interpolating schedule: {scheduled['infeasible']}"]
    table = scheduled["table"]
    wC = [r["omega_C"] for r in table]
    wQ = [r["omega_Q"] for r in table]
    verdict = (
        "meets every constraint"
        if scheduled["meets_constraints"]
        else f"breaks {len(scheduled['violations'])} checks, e.g. {scheduled['violations'][0]}"
    )
    ratios = [r["objective_ratio"] for r in table if r["objective_ratio"] == r["objective_ratio"]]
    worst = f"; objective at most {max(ratios):.3f}× the narrow-bin designs" if ratios else ""
    lines.append(
        f"interpolating schedule (degree {scheduled['degree']} in ln J_L, schedule.csv): "
        f"omega_C {min(wC):.4g}–{max(wC):.4g}, omega_Q {min(wQ):.4g}–{max(wQ):.4g} rad/s over "
        f"{len(table)} frozen J_L; {verdict}{worst}"
    )
    return lines


# ---------------------------------------------------------------------------------------------
# certify


def certificates_markdown(certificates: CertificateSet) -> str:
    """The certificates as a Markdown table, with the assumptions of each method."""
    results = certificates.as_dict()["certificates"]
    lines = [
        "# Robust-stability certificates",
        "",
        "What a certificate proves: the loop is asymptotically stable for every constant J_L "
        "in its range (a Lyapunov function per piece). A decay rate is proven only where the "
        "column gives one above 0; otherwise the certificate says nothing of how fast.",
        "",
        "| design | loop | J_L range | proven | certified decay rate (1/s) | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        lo, hi = r["J_L_range"]
        rate = r["decay_rate"]
        rate = (
            "not quantified (stability only)" if rate is None or not rate > 0 else f"≥ {rate:.3g}"
        )
        cells = [
            str(r["design"]), str(r["method"]), f"[{lo:.4g}, {hi:.4g}]",
            "yes" if r["proven"] else "no", rate, str(r["verdict"]),
        ]  # fmt: skip
        lines.append("| " + " | ".join(md_text(c) for c in cells) + " |")
    lines += ["", "## Assumptions", ""]
    for method in ("continuous", "digital"):
        text = next((r["assumptions"] for r in results if r["method"] == method), None)
        if text:
            lines += [f"**{method}**: {md_text(str(text))}", ""]
    return "\n".join(lines) + "\n"


def write_certificates(stage: StagedOutput, certificates: CertificateSet) -> None:
    """``certificates.json`` and ``certificates.md``."""
    stage.write_json("certificates.json", certificates.as_dict())
    stage.write_text("certificates.md", certificates_markdown(certificates))


def certificates_text(certificates: CertificateSet) -> str:
    """One line per design and loop: proven or not, and the verdict."""
    return "\n".join(
        f"{label:<36} {cert.method:<10} proven={'yes' if cert.proven else 'no ':<3} {cert.verdict}"
        for label, cert in certificates.certificates
    )
