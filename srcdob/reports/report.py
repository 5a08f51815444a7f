"""The design report: one HTML file and one PDF from the results of ``srcdob run``.

The report is the document an engineer sends to a colleague or attaches to a design review: a
summary first (recommended gains, guaranteed margins, what binds, the certificates' verdict, the
comparison with the paper and the baseline, warnings), then the plant, the derivation, the
frequency analysis, the tuning problem, the certificates, the time responses, the gain tables
and what is needed to reproduce it.

How it is built:

1. :func:`complete` computes what the stages of :func:`srcdob.pipeline.run_study` leave out
   and the report shows: the tuned design's time responses and sensitivities beside the
   paper's controllers (``simulate_study`` and :func:`srcdob.analysis.sensitivities`).
2. :func:`report_data` turns the result objects (never the output files) into the report's
   data (:mod:`srcdob.reports.document`): plain JSON holding exactly what the report shows,
   with the figures as SVG and the equations as trees of :mod:`srcdob.reports.maths`.
   ``srcdob run`` saves it as ``DIR/report/report.json``; ``srcdob report --from DIR`` prints
   the report again from it, byte for byte, without recomputing.
3. :func:`render_html` and :func:`render_pdf` print the data.

Why these formats and tools.  HTML: one self-contained file (inline CSS, figures as inline
SVG, equations as MathML, which Chromium, Firefox and Safari lay out natively) needs nothing on
the reader's machine and no network, and prints.  PDF: typst (the ``typst`` wheel on PyPI) is a
complete typesetter in one pip-installable binary with its fonts embedded (Libertinus Serif,
New Computer Modern Math, DejaVu Sans Mono), so no TeX installation is needed; it typesets
mathematics from a compact syntax (printed here from the same trees as the MathML), embeds SVG
as vector graphics, makes an outline with links and page numbers, writes real (searchable,
tagged) text, compiles a report in well under a second, and takes the PDF's creation date as an
argument, so that the output is deterministic.  The alternatives were heavier or weaker:
LaTeX needs a TeX installation; WeasyPrint needs Pango and cannot lay out MathML; a browser's
print-to-PDF needs a browser; matplotlib's PDF backend has no text flow.

Determinism: the same study gives the same bytes; the only date in either file is the report's
date, the current time unless ``SOURCE_DATE_EPOCH`` (seconds since 1970, UTC) fixes it.
User-provided strings (the study's name, file names, warnings that quote values) are text in
both outputs: escaped in HTML, string literals in typst.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import re
import sys
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from srcdob._version import __version__
from srcdob.errors import InputError
from srcdob.io import dumps_json
from srcdob.reports.document import Block, Inline, to_html, to_typst_source
from srcdob.reports.maths import (
    Node,
    break_lines,
    factored,
    from_latex,
    from_sympy,
    identifier,
    subscript,
)

if TYPE_CHECKING:
    import sympy as sp

    from srcdob.analysis import BodeSet
    from srcdob.controllers import Controller
    from srcdob.io import StagedOutput
    from srcdob.pipeline import Simulation, StudyResults
    from srcdob.simulate import SimulationResult

__all__ = [
    "FORMAT",
    "REPORT_DATA",
    "Extras",
    "complete",
    "has_content",
    "load_report_data",
    "render_html",
    "render_pdf",
    "report_data",
    "report_time",
    "write_report",
]

FORMAT = "srcdob-report/1"
REPORT_DATA = "report/report.json"  # under the run's directory
TUNED = "tuned src+srcdob"
_TWO_PI = 2 * math.pi
_LINE = 40.0  # width of a display line, in em (see maths.width)
_RATIO_WARN = 3.0  # neighbouring schedule rows whose ω_C differ by more than this are flagged


# ---------------------------------------------------------------------------------------------
# what the report shows beyond the stages' results


@dataclass(frozen=True)
class Extras:
    """What :func:`complete` adds: the tuned robust design (``None`` when tuning failed or was
    skipped), its time responses on the true plant (the paper's runs beside it) and the
    sensitivities of the tuned design and the paper's controllers (Figs. 9, 10)."""

    tuned: Controller | None
    simulation: Simulation | None
    sensitivities: tuple[BodeSet, BodeSet] | None


def complete(results: StudyResults) -> Extras:
    """The tuned design's simulations and sensitivities (``run_study`` simulates and analyses
    the paper's controllers only)."""
    from srcdob.analysis import sensitivities
    from srcdob.pipeline import simulate_study

    tuning = results.tuning
    tuned = tuning.results[0].evaluation.controller if tuning is not None else None
    simulation = None
    sens = None
    if tuned is not None:
        simulation = simulate_study(results.study, {TUNED: tuned})
    if results.analysis is not None:
        a = results.analysis
        ctrls = {**({TUNED: tuned} if tuned is not None else {}), **a.controllers}
        sens = sensitivities(ctrls, a.true_plant, results.study.implementation)
    return Extras(tuned, simulation, sens)


# ---------------------------------------------------------------------------------------------
# formatting


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


# how the JSON outputs write non-finite numbers (srcdob.io)
_NON_FINITE = ("inf", "-inf", "nan")


def _number(value: Any) -> float:
    """A number of an output file: a float, or one of the strings JSON writes for ±∞ and NaN.

    >>> _number("-inf"), _number(2)
    (-inf, 2.0)
    """
    return float(value) if not isinstance(value, str) or value in _NON_FINITE else math.nan


def fmt(value: Any, digits: int = 4, *, zeros: bool = False) -> str:
    """A number for a table: ``digits`` significant figures, powers of ten as ×10ⁿ;
    ``zeros`` keeps trailing zeros (a measured 2.00 is not a limit of 2).

    >>> fmt(65.4524880896181), fmt(1.7056e-10), fmt(None), fmt(math.inf), fmt(1.99986, 3)
    ('65.45', '1.706×10⁻¹⁰', '–', '∞', '2')
    >>> fmt(1.99986, 3, zeros=True)
    '2.00'
    """
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, str) and value not in _NON_FINITE:
        return value
    x = float(value)
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if x == 0:
        return "0"
    alt = "#" if zeros else ""
    if 1e-3 <= abs(x) < 1e6:
        text = f"{x:{alt}.{digits}g}".rstrip(".")
        if "e" not in text:
            return text.replace("-", "−")
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    if not zeros and "." in mantissa:
        mantissa = mantissa.rstrip("0").rstrip(".")
    power = f"10{str(int(exponent)).translate(_SUPERSCRIPT)}"
    text = power if mantissa in ("1", "-1") else f"{mantissa}×{power}"
    return ("−" + text if mantissa == "-1" else text).replace("-", "−")


def _cell(value: Any, src: str | None = None, digits: int = 4, unit: str = "") -> dict[str, Any]:
    """A table cell showing a number (3 digits: a measured value, trailing zeros kept) and
    holding it exactly, with the output file and path it comes from (``src``)."""
    cell: dict[str, Any] = {"c": [fmt(value, digits, zeros=digits <= 3) + unit]}
    if isinstance(value, int | float) and not isinstance(value, bool):
        cell["v"] = float(value) if math.isfinite(float(value)) else repr(float(value))
    if src is not None:
        cell["src"] = src
    return cell


def _m(node: Node) -> dict[str, Node]:
    return {"m": node}


class User(str):
    """A user-provided string (study name, file name, a warning quoting a value): always
    shown as plain text, never read for notation."""

    __slots__ = ()


# X_Y, θ_L^ref, ΔP_XY, d̂_SRC, θ̇_SRC, ω_a² in the program's own prose
_NOTATION = re.compile(
    r"(?<![\w/.\-])(Δ?)([A-Za-zα-ωθ])([\u0302\u0307]?)_([A-Za-z0-9]+)"
    r"(?:\^([A-Za-z0-9]+)|([²³]))?(?![\w])"
)
_GREEK_NAMES = {"α", "β", "γ", "δ", "ζ", "θ", "ω", "λ"}


def _notation(match: re.Match[str]) -> Node:
    delta, base, accent, sub, sup, sup_digit = match.groups()
    node: Node = ["i", base]
    if accent:
        node = ["acc", "hat" if accent == "\u0302" else "dot", node]
    sub_node = subscript(sub)
    exponent: Node | None = None
    if sup:
        exponent = ["n", sup] if sup.isdigit() else ["i", sup]
    elif sup_digit:
        exponent = ["n", "23"["²³".index(sup_digit)]]
    tree: Node = (
        ["sub", node, sub_node] if exponent is None else ["subsup", node, sub_node, exponent]
    )
    return ["row", [["i", "Δ"], tree]] if delta else tree


def rich(text: str) -> Inline:
    """The program's prose with its notation typeset: ``J_L`` becomes J with subscript L
    (user strings, :class:`User`, are kept as they are).

    >>> rich("at J_L = 0.3")
    ['at ', {'m': ['sub', ['i', 'J'], ['i', 'L']]}, ' = 0.3']
    """
    if isinstance(text, User):
        return [str(text)]
    out: Inline = []
    pos = 0
    for match in _NOTATION.finditer(text):
        if match.start() > pos:
            out.append(text[pos : match.start()])
        out.append(_m(_notation(match)))
        pos = match.end()
    if pos < len(text):
        out.append(text[pos:])
    return out


def _runs(runs: Sequence[Any]) -> Inline:
    out: Inline = []
    for run in runs:
        if isinstance(run, str):
            out.extend(rich(run))
        else:
            out.append(run)
    return out


def _sym(name: str) -> dict[str, Node]:
    return _m(identifier(name))


def _p(*runs: Any) -> Block:
    return {"type": "p", "content": _runs(runs)}


def _note(level: str, *runs: Any) -> Block:
    return {"type": "note", "level": level, "content": _runs(runs)}


def _ul(items: Sequence[Inline]) -> Block:
    return {"type": "ul", "items": [_runs(i) for i in items]}


def _cellify(c: Any) -> Any:
    if isinstance(c, dict) and "c" in c:
        return c
    if isinstance(c, str):
        return rich(c)
    return _runs(c)


def _eq(node: Node, tag: str = "") -> Block:
    return {"type": "eq", "lines": break_lines(node, _LINE), "tag": tag}


def _table(
    ident: str,
    caption: Inline,
    head: Sequence[Any],
    rows: Sequence[Sequence[Any]],
    align: str,
    *,
    size: str = "",
) -> Block:
    if len(align) != len(head) or any(len(r) != len(head) for r in rows):
        raise ValueError(f"table {ident}: columns do not match")
    return {
        "type": "table",
        "id": ident,
        "caption": _runs(caption),
        "head": [_cellify(h) for h in head],
        "rows": [[_cellify(c) for c in r] for r in rows],
        "align": align,
        "size": size,
    }


def _eqn(lhs: str | Node, rhs: Node) -> Node:
    left = identifier(lhs) if isinstance(lhs, str) else lhs
    return ["row", [left, ["o", "="], rhs]]


def _hz(omega: float) -> str:
    return fmt(_number(omega) / _TWO_PI)


def _range(lo: float, hi: float) -> str:
    return f"[{fmt(lo)}, {fmt(hi)}]"


_CONSTRAINT_TEXT = {
    "max_Ms": ("peak sensitivity", "Ms", "≤", ""),
    "min_disk_margin": ("disk margin", "α", "≥", ""),
    "min_gain_margin_dB": ("gain margin (both directions)", "GM", "≥", " dB"),
    "min_phase_margin_deg": ("phase margin", "PM", "≥", "°"),
    "min_decay_rate": ("closed-loop decay rate", "σ", "≥", " 1/s"),
    "min_damping": ("closed-loop damping ratio", "ζ", "≥", ""),
}


def _tuner_text(text: str) -> str:
    """The tuner's message (its own words and numbers) with ω for omega."""
    return text.replace("omega_C", "ω_C").replace("omega_Q", "ω_Q")


def _binding_text(binding: str, where: Any) -> str:
    if binding == "none":
        return "none (interior optimum)"
    name = binding.split(".", maxsplit=1)[0]
    text = _CONSTRAINT_TEXT[name][1] + " limit" if name in _CONSTRAINT_TEXT else binding
    if binding.endswith(".lo"):
        text = f"lower bound of {name.removesuffix('_bounds')}"
    elif binding.endswith(".hi"):
        text = f"upper bound of {name.removesuffix('_bounds')}"
    if isinstance(where, float) and math.isfinite(where):
        text += f" at J_L = {fmt(where)} kg·m²"
    return text


def report_time() -> _dt.datetime:
    """The report's date: ``SOURCE_DATE_EPOCH`` when set (reproducible builds), else now."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None and epoch.strip():
        try:
            seconds = int(epoch)
        except ValueError:
            raise InputError("SOURCE_DATE_EPOCH", epoch, "must be an integer (seconds)") from None
        return _dt.datetime.fromtimestamp(seconds, tz=_dt.UTC)
    return _dt.datetime.now(tz=_dt.UTC).replace(microsecond=0)


# ---------------------------------------------------------------------------------------------
# figures


def _svg(fig: Any, prefix: str) -> str:
    """The figure as SVG text, its element ids prefixed (several figures share one page)."""
    from srcdob.reports.figures import figure_bytes

    svg = figure_bytes(fig, "svg").decode("utf-8")
    svg = re.sub(r'\bid="([^"]+)"', lambda m: f'id="{prefix}-{m[1]}"', svg)
    svg = re.sub(r'href="#([^"]+)"', lambda m: f'href="#{prefix}-{m[1]}"', svg)
    return re.sub(r"url\(#([^)]+)\)", lambda m: f"url(#{prefix}-{m[1]})", svg)


def _fig(ident: str, fig: Any, caption: Inline) -> Block:
    return {"type": "fig", "id": ident, "svg": _svg(fig, ident), "caption": _runs(caption)}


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


# ---------------------------------------------------------------------------------------------
# the sections


class _Builder:
    def __init__(self, results: StudyResults, extras: Extras) -> None:
        self.r, self.x = results, extras
        self.study = results.study
        self.sections: list[dict[str, Any]] = []
        self.gains: dict[str, Any] | None = None
        self.certs: dict[str, Any] | None = None
        self.summary: dict[str, Any] | None = None
        if results.tuning is not None:
            from srcdob.optimise.tables import to_json

            self.gains = json.loads(to_json(results.tuning.table))
        if results.certificates is not None:
            self.certs = json.loads(dumps_json(results.certificates.as_dict()))
        if results.analysis is not None:
            self.summary = json.loads(dumps_json(results.analysis.summary()))

    @property
    def analysed(self) -> str:
        """Whose gains the analysed controllers have: paper, tuned or given."""
        return str((self.summary or {}).get("label", "paper"))

    @property
    def analysed_whose(self) -> str:
        return {"paper": "paper's", "tuned": "tuned", "given": "given"}.get(
            self.analysed, self.analysed
        )

    def section(self, ident: str, title: str, blocks: list[Block], level: int = 1) -> None:
        self.sections.append({"id": ident, "title": title, "level": level, "blocks": blocks})

    # -- summary ------------------------------------------------------------------------------

    def warnings(self) -> list[Inline]:
        out: list[Inline] = []
        r = self.r
        for stage, message in r.failures.items():
            if stage == "tune":
                continue  # said at the top
            out.append([{"b": f"{stage} failed: "}, User(message.replace("\n", " "))])
        for note in self.study.warnings:
            out.append(["Study file: ", User(note)])
        if r.tuning is not None:
            for note in r.tuning.results[0].evaluation.report.warnings:
                out.append(
                    [
                        "Tuned design: ",
                        note.split(": ", 1)[-1],
                        " — SRC cancels this resonance from its apparent plant, it does not "
                        "damp it.",
                    ]
                )
            scheduled = r.tuning.table.meta.get("scheduled")
            if isinstance(scheduled, dict) and scheduled.get("violations"):
                out.append(
                    [
                        {"b": "Interpolating schedule: "},
                        "does not meet every constraint (",
                        User("; ".join(scheduled["violations"][:3])),
                        ").",
                    ]
                )
            rows = r.tuning.table.rows[1:]
            for k in range(len(rows) - 1):
                a, b = rows[k].omega_C, rows[k + 1].omega_C
                ratio = max(a, b) / min(a, b)
                if ratio > _RATIO_WARN:
                    out.append(
                        [
                            f"Schedule bins {k + 1} and {k + 2} differ strongly: ",
                            _sym("omega_C"),
                            f" = {fmt(a)} and {fmt(b)} rad/s (a factor {ratio:.1f} between "
                            f"neighbouring rows, J_L = {fmt(rows[k].J_L_range[1])} kg·m² at "
                            "their border); switching between them needs bumpless transfer, or "
                            "use the robust row.",
                        ]
                    )
        if r.analysis is not None:
            whose = self.analysed_whose
            for name, report in r.analysis.robustness.items():
                for note in report.warnings:
                    out.append(
                        [f"{whose[0].upper()}{whose[1:]} {name}: ", note.split(": ", 1)[-1], "."]
                    )
            for note in r.analysis.notes:
                out.append(["Analysis and simulation: ", User(note)])
            if r.analysis.unstable:
                names = ", ".join(r.analysis.unstable)
                out.append([{"b": "Unstable: "}, f"the digital loop of {names} on the true plant."])
        if r.verification is not None and not r.verification.holds:
            out.append([{"b": "A check of the derivation does not hold "}, "(Table 6)."])
        if r.certificates is not None:
            for label, cert in r.certificates.certificates:
                if not cert.proven:
                    out.append([f"{label}, {cert.method} loop: not proven — {cert.verdict}"])
        return out

    def build_summary(self) -> None:
        r, blocks = self.r, []
        lo, hi = self.study.range_of("J_L")
        if "tune" in r.failures:
            first, *rest = r.failures["tune"].splitlines()
            blocks.append(
                _note(
                    "error",
                    {"b": "The tuning specification is infeasible. "},
                    "No design meets every constraint of the study's [tuning]: ",
                    _tuner_text(first.split(": ", 1)[-1]),
                    ". The best achievable values are listed below; there is no gain table "
                    "and no certificate.",
                )
            )
            blocks.append(_ul([[_tuner_text(line)] for line in rest]))
        if r.tuning is not None and self.gains is not None:
            row = r.tuning.table.rows[0]
            blocks.append(
                _p(
                    {"b": "Recommended gains. "},
                    "The robust SRC+SRCDOB design for the whole range J_L ∈ ",
                    f"{_range(lo, hi)} kg·m² is ",
                    _sym("omega_C"),
                    f" = {fmt(row.omega_C)} rad/s ({_hz(row.omega_C)} Hz) and ",
                    _sym("omega_Q"),
                    f" = {fmt(row.omega_Q)} rad/s ({_hz(row.omega_Q or 0)} Hz); a schedule of "
                    f"{len(r.tuning.table.rows) - 1} geometric J_L bins is in ",
                    {"ref": "gains", "t": "section 8"},
                    ". Gains for firmware: tuning/gains.h; every row can be re-checked from "
                    "tuning/gains.json.",
                )
            )
            blocks.append(
                _p(
                    {"b": "Guaranteed margins. "},
                    f"Over J_L ∈ {_range(lo, hi)} kg·m² (worst case over "
                    f"{r.tuning.spec.grid_points} samples, refined between them, digital loop "
                    f"at T_s = {fmt(self.study.implementation.sample_time)} s): Ms ≤ "
                    f"{fmt(row.worst_Ms, 3)}, disk margin α ≥ {fmt(row.worst_disk_margin, 3)}, "
                    f"gain margin ≥ {fmt(row.worst_gain_margin_dB, 3)} dB, phase margin ≥ "
                    f"{fmt(row.worst_phase_margin_deg, 3)}°, decay rate ≥ "
                    f"{fmt(row.worst_decay_rate, 3)} 1/s, damping ζ ≥ "
                    f"{fmt(row.worst_damping, 3)}. ",
                    {"b": "What binds: "},
                    _binding_text(row.binding, row.binding_J_L),
                    " for the robust row; in the schedule "
                    + "; ".join(
                        f"bin {k}: {_binding_text(b.binding, b.binding_J_L)}"
                        for k, b in enumerate(r.tuning.table.rows[1:], start=1)
                    )
                    + ".",
                )
            )
        if r.tuning is not None:
            blocks.append(self.recommended_table())
        if r.certificates is not None:
            certs = r.certificates.certificates
            proven = sum(c.proven for _, c in certs)
            level = "ok" if proven == len(certs) else "warning"
            blocks.append(
                _note(
                    level,
                    {"b": "Certificates: "},
                    f"{proven} of {len(certs)} LMI certificates proven — every row of the gain "
                    "table is stable for every constant J_L in its range, continuous and digital "
                    "loop"
                    if proven == len(certs)
                    else f"{proven} of {len(certs)} LMI certificates proven (see section 6)",
                    " (",
                    {"ref": "certificates", "t": "section 6"},
                    " says exactly what is covered).",
                )
            )
        comparison = self.comparison_table()
        if comparison is not None:
            blocks.append(comparison)
        for warning in self.warnings():
            blocks.append(_note("warning", *warning))
        if r.verification is not None:
            holds = sum(c.holds for c in r.verification.checks)
            wrong = sum(e.status == "wrong" for e in r.verification.errata)
            blocks.append(
                _p(
                    {"b": "Derivation. "},
                    f"{holds} of {len(r.verification.checks)} identities of the derivation hold "
                    f"exactly; the paper has {wrong} errata (",
                    {"ref": "errata", "t": "section 3.5"}
                    if r.derivation is not None
                    else {"ref": "derivation", "t": "section 3"},
                    ").",
                )
            )
        self.section("summary", "Summary", blocks)

    def recommended_table(self) -> Block:
        assert self.r.tuning is not None
        table = self.r.tuning.table
        rows: list[list[Any]] = []
        for k, row in enumerate(table.rows):
            src = f"gains:rows/{k}"
            rows.append(
                [
                    "robust" if k == 0 else f"bin {k}",
                    _range(*row.J_L_range),
                    _cell(row.omega_C, f"{src}/omega_C"),
                    _cell(row.omega_Q, f"{src}/omega_Q"),
                    _cell(row.kp, f"{src}/kp"),
                    _cell(row.ki, f"{src}/ki"),
                    _cell(row.kd, f"{src}/kd"),
                    _cell(row.worst_Ms, f"{src}/worst_Ms", 3),
                    _cell(row.worst_phase_margin_deg, f"{src}/worst_phase_margin_deg", 3),
                    _binding_text(row.binding, row.binding_J_L).replace(" (interior optimum)", ""),
                ]
            )
        return _table(
            "recommended",
            [
                "Recommended gains: the robust row for the whole range, then the schedule (C_FB "
                "gains k_p in 1/s², k_i in 1/s³, k_d in 1/s; worst case over each row's range)."
            ],
            [
                "row",
                "J_L range (kg·m²)",
                "ω_C (rad/s)",
                "ω_Q (rad/s)",
                "k_p",
                "k_i",
                "k_d",
                "Ms",
                "PM (°)",
                "binds",
            ],
            rows,
            "llrrrrrrrl",
            size="small",
        )

    def comparison_table(self) -> Block | None:
        r = self.r
        if r.tuning is None or self.gains is None:
            return None
        rows: list[list[Any]] = []
        for k, entry in enumerate(r.tuning.comparison):
            src = f"gains:meta/comparison/{k}"
            label = entry["label"].replace("omega_C", "ω_C").replace("omega_Q", "ω_Q")
            if "infeasible" in entry:
                rows.append([label, *["–"] * 7, "infeasible"])
                continue
            violated = (
                ", ".join(
                    _CONSTRAINT_TEXT[v][1] if v in _CONSTRAINT_TEXT else v
                    for v in entry.get("violated", [])
                )
                or "none"
            )
            rows.append(
                [
                    label,
                    _cell(entry["omega_C"], f"{src}/omega_C"),
                    _cell(entry["omega_Q"], f"{src}/omega_Q"),
                    _cell(entry["objective"], f"{src}/objective"),
                    _cell(entry["worst_Ms"], f"{src}/worst_Ms", 3),
                    _cell(entry["worst_disk_margin"], f"{src}/worst_disk_margin", 3),
                    _cell(entry["worst_gain_margin_dB"], f"{src}/worst_gain_margin_dB", 3),
                    _cell(entry["worst_phase_margin_deg"], f"{src}/worst_phase_margin_deg", 3),
                    violated,
                ]
            )
        return _table(
            "comparison",
            [
                "The tuned designs beside the paper's hand-picked gains and the PID+DOB "
                "baseline, all on the same digital implementation, plant samples and "
                "constraints (worst case over the J_L range; objective: ",
                {"ref": "tuning", "t": "section 5"},
                ", smaller is better).",
            ],
            [
                "design",
                ["ω_C (rad/s)"],
                ["ω_Q (rad/s)"],
                "objective",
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

    # -- plant --------------------------------------------------------------------------------

    def build_plant(self, source: str) -> None:
        p = self.study.plant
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
            rng = self.study.uncertainty.get(key)
            rows.append(
                [
                    [_sym(key)],
                    meaning,
                    _cell(getattr(p, key), None, 6),
                    unit,
                    _range(*rng) if rng is not None else "nominal",
                ]
            )
        blocks: list[Block] = [
            _p(
                "Source of the values: ",
                source,
                ". The nominal model is the design model; the true plant ranges over the "
                "uncertainty column. The paper's simulations use the true plant J_L = 2 J_Ln; "
                "the margins and simulations on a single plant below do the same.",
            ),
            _table(
                "plant-parameters",
                ["Plant parameters (SI units)."],
                ["symbol", "meaning", "nominal", "unit", "true-plant range"],
                rows,
                "llrll",
            ),
        ]
        blocks += self.fit_source()
        if self.summary is not None:
            rows = []
            for which, key in (("nominal", "plant"), ("true (J_L = 2 J_Ln)", "true_plant")):
                for mode in ("resonance", "antiresonance"):
                    d = self.summary[key][mode]
                    src = f"summary:{key}/{mode}"
                    rows.append(
                        [
                            which,
                            "anti-resonance" if mode == "antiresonance" else "resonance",
                            _cell(d["f_undamped_Hz"], f"{src}/f_undamped_Hz"),
                            _cell(d["omega_undamped_rad_s"], f"{src}/omega_undamped_rad_s"),
                            _cell(d["f_damped_Hz"], f"{src}/f_damped_Hz"),
                            _cell(d["zeta"], f"{src}/zeta", 3),
                        ]
                    )
            blocks.append(
                _table(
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
            s = self.summary["plant"]
            blocks.append(
                _p(
                    "Rigid-body inertia J_M + J_L/n² = ",
                    _cell(s["rigid_inertia_kg_m2"])["c"][0],
                    " kg·m²; resonance ratio ω_r/ω_a = ",
                    fmt(s["resonance_ratio"]),
                    " (nominal).",
                )
            )
        impl = self.study.implementation
        blocks.append(
            _table(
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
        blocks.append(_p({"b": "Conventions."}))
        blocks.append(
            _ul(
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
        self.section("plant", "The plant", blocks)

    def fit_source(self) -> list[Block]:
        """The identification behind the nominal values, when the study came from a fit."""
        src = self.study.source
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
        out: list[Block] = [_p(*parts)]
        for note in src.get("warnings", []):
            out.append(_note("warning", f"Fit: {note}"))
        return out

    # -- derivation ---------------------------------------------------------------------------

    def build_derivation(self) -> None:
        import sympy as sp

        d = self.r.derivation
        if d is None:
            self.section("derivation", "Derivation", [_p("The derive stage was not run.")])
            return
        E = {e.name: e.expr for e in d.expressions}
        s = sp.Symbol("s")
        D_M = E["D_M"]
        names = {"D_M": D_M}

        def poly_factor(expr: sp.Expr, part: int) -> sp.Expr:
            factors = sp.Mul.make_args(sp.fraction(factored(expr))[part])
            polys = [f for f in factors if f.is_Add and f.has(s) and sp.degree(f, s) >= 3]
            return max(polys, key=lambda f: len(f.args))

        N_SRC = poly_factor(E["P_SRC"], 0)
        N_L = poly_factor(E["dhat_SRC/d_L"], 0)
        N_T = poly_factor(E["dhat_SRC/T_M"], 0)
        D_20 = poly_factor(E["thetadot_SRC/T_M'"], 1)
        named = {"D_M": D_M, "N_SRC": N_SRC, "N_L": N_L, "N_Δ": N_T, "D_20": D_20}

        def rhs(key: str) -> Node:
            return from_sympy(E[key], names=named)

        def _dm(key: str) -> list[dict[str, list[Node]]]:
            return [{"dm": [rhs(key)]}]

        def poly(name: str, expr: sp.Expr, tag: str = "") -> Block:
            return _eq(_eqn(name, from_sympy(expr)), tag)

        corrected_17 = next(e.derived for e in d.errata if e.equation == "17")
        hat = ["acc", "hat", ["i", "d"]]
        dhat = ["sub", hat, ["i", "SRC"]]

        def ratio(num: Node, den: str) -> Node:
            return ["frac", num, identifier(den)]

        blocks: list[Block] = [
            _p(
                "Exact derivation (sympy, polynomial arithmetic on cleared denominators), "
                "printed with the paper's equation numbers; polynomials in s are collected in "
                "descending powers with grouped coefficients. Equations of motion:"
            ),
            _eq(
                from_latex(
                    r"J_M \ddot\theta_M + B_M \dot\theta_M = T_M - d_M - K(\theta_M - n\theta_L)"
                )
            ),
            _eq(
                from_latex(
                    r"J_L \ddot\theta_L + B_L \dot\theta_L = n K(\theta_M - n\theta_L) - d_L"
                )
            ),
        ]
        tf = [
            ("P_MM", "1", "θ_M/T_M"),
            ("P_LM", "2", "θ_L/T_M"),
            ("P_ML", "3", "θ_M/d_L, sign of a torque on the load"),
            ("P_LL", "4", "θ_L/d_L, same sign"),
        ]
        sub: list[Block] = [
            _p("The plant's transfer functions, with the common denominator D_M (5):"),
        ]
        for name, tag, _what in tf:
            sub.append(_eq(_eqn(name, rhs(name)), f"({tag})"))
        sub.append(poly("D_M", D_M, "(5)"))
        sub.append(
            _p(
                "Undamped (B_M = B_L = 0) anti-resonance and resonance, the zeros and poles of "
                "P_MM:"
            )
        )
        for name in ("a", "r"):
            square = ["subsup", ["i", "ω"], ["i", name], ["n", "2"]]
            sub.append(_eq(_eqn(square, rhs(f"omega_{name}_squared"))))
        blocks_plant = sub
        src: list[Block] = [
            _p(
                "The SRC error e_SRC = (α + β/s) e_M + (γ + δ/s) e_L (12) makes the apparent "
                "plant P_SRC = P_MM (α + β/s) + P_LM (γ + δ/s) (13); the unique parameters for "
                "which the nominal apparent plant is a double integrator (10) are (11):"
            ),
            _eq(
                [
                    "row",
                    [
                        _eqn("alpha", rhs("alpha")),
                        ["o", ","],
                        ["sp", 1.0],
                        _eqn("beta", rhs("beta")),
                        ["o", ","],
                        ["sp", 1.0],
                        _eqn("gamma", rhs("gamma")),
                        ["o", ","],
                        ["sp", 1.0],
                        _eqn("delta", rhs("delta")),
                    ],
                ],
                "(11)",
            ),
            _eq(_eqn("P_SRCn", rhs("P_SRCn")), "(10)"),
            _p("On the true plant (parameters J_M … K, design values J_Mn … B_Ln):"),
            _eq(_eqn("P_SRC", rhs("P_SRC")), "(13)"),
            poly("N_SRC", N_SRC),
            _p(
                "SRC cancels the resonance from its apparent plant; it does not damp it: the "
                "closed-loop characteristic polynomial with exact nominal values is "
                "(D_Mn/s)(s³ + k_d s² + k_p s + k_i)(s + ω_Q), so the plant's own resonance "
                "poles stay closed-loop poles. The PID places three roots at −ω_C (section IV):"
            ),
            _eq(
                [
                    "row",
                    [
                        _eqn("k_d", rhs("kd")),
                        ["o", ","],
                        ["sp", 1.0],
                        _eqn("k_p", rhs("kp")),
                        ["o", ","],
                        ["sp", 1.0],
                        _eqn("k_i", rhs("ki")),
                    ],
                ],
                "(IV)",
            ),
            _p("with J = 1 for SRC (P_SRCn = 1/s²) and J = J_Mn + J_Ln/n² for PID+DOB."),
        ]
        Q_node = from_latex(r"Q = \frac{\omega_Q}{s+\omega_Q}")
        dob: list[Block] = [
            _p(
                "The SRCDOB (16) with the Q filter (21) estimates the disturbance from the SRC "
                "momentum:"
            ),
            _eq(from_latex(r"\hat d_{SRC} = Q(T_M - s\dot\theta_{SRC})"), "(16)"),
            _eq(Q_node, "(21)"),
            _p("Without modelling error it sees exactly the disturbances, filtered by Q (19):"),
            _eq(
                _eqn(
                    dhat,
                    [
                        "row",
                        [
                            rhs("dhat_SRC/d_M (nominal)"),
                            ["sp", 0.17],
                            identifier("d_M"),
                            ["o", "+"],
                            rhs("dhat_SRC/d_L (nominal)"),
                            ["sp", 0.17],
                            identifier("d_L"),
                        ],
                    ],
                ),
                "(19)",
            ),
            _p(
                "With modelling errors ΔP_XY = P_XY − P_XYn (18) the estimate is the corrected "
                "(17) (erratum (17)):"
            ),
            _eq(from_latex(corrected_17), "(17)"),
            _p("that is, input by input, with the polynomials N given below:"),
            _eq(_eqn(ratio(dhat, "T_M"), rhs("dhat_SRC/T_M"))),
            _eq(_eqn(ratio(dhat, "d_M"), rhs("dhat_SRC/d_M"))),
            _eq(_eqn(ratio(dhat, "d_L"), rhs("dhat_SRC/d_L"))),
            poly("N_Δ", N_T),
            poly("N_L", N_L),
            _p("With T_M = T′ + d̂_SRC the SRCDOB nominalises the plant seen by C_FB (20):"),
            _eq(
                _eqn(
                    ["frac", ["sub", ["acc", "dot", ["i", "θ"]], ["i", "SRC"]], ["i", "T′"]],
                    rhs("thetadot_SRC/T_M'"),
                ),
                "(20)",
            ),
            poly("D_20", D_20),
            _p(
                "which tends to 1/s (the nominal P_SRCn·s) as Q → 1. The final-value theorem on "
                "the true plant gives the steady load-angle error after a load step:"
            ),
            _table(
                "final-values",
                ["Final load-angle error after a unit load-side step, per N·m (section III-C)."],
                ["design", [{"m": from_latex(r"e_L(\infty)/d_L")}]],
                [
                    [
                        "SRC+SRCDOB designed with B_Mn = 0 (the default)",
                        _dm("e_L(inf)/d_L, SRC+SRCDOB, B_Mn = 0"),
                    ],
                    [
                        "SRC+SRCDOB designed with B_Mn ≠ 0",
                        _dm("e_L(inf)/d_L, SRC+SRCDOB, B_Mn != 0"),
                    ],
                    ["PID+DOB", _dm("e_L(inf)/d_L, PID+DOB")],
                ],
                "lc",
            ),
        ]
        checks = [
            [c.id, ", ".join(c.equations), "yes" if c.holds else "NO", c.claim] for c in d.checks
        ]
        verification = [
            _p(
                "Each identity is proven by polynomial arithmetic on cleared denominators (no "
                "simplification heuristics, no sampling):"
            ),
            _table(
                "checks",
                [
                    f"The verification table: {sum(c.holds for c in d.checks)} of {len(d.checks)} "
                    "checks hold."
                ],
                ["check", "eq.", "holds", "claim"],
                checks,
                "llcl",
                size="small",
            ),
        ]
        errata_rows = [[e.equation, e.status, e.note] for e in d.errata]
        errata: list[Block] = [
            _table(
                "errata-table",
                [
                    "Errata of the paper: each status computed (holds: the printed form equals "
                    "the derived one; convention: it does in another stated convention; wrong: "
                    "otherwise)."
                ],
                ["where", "status", "finding"],
                errata_rows,
                "lll",
                size="small",
            ),
        ]
        forms = []
        for e in d.errata:
            if e.status == "holds":
                continue
            printed = break_lines(from_latex(e.printed, names=names), _LINE - 8)
            derived = break_lines(from_latex(e.derived, names=names), _LINE - 8)
            forms.append([f"({e.equation})", e.status, "printed", [{"dm": printed}]])
            forms.append(["", "", "corrected", [{"dm": derived}]])
        errata.append(
            _table(
                "errata-forms",
                [
                    "Printed and corrected (derived) forms of the equations that do not hold as "
                    "printed; D_M is the denominator (5)."
                ],
                ["where", "status", "form", ""],
                forms,
                "lllc",
            )
        )
        self.section("derivation", "Derivation", blocks)
        self.section("transfer-functions", "The plant's transfer functions", blocks_plant, 2)
        self.section("src-plant", "The SRC plant", src, 2)
        self.section("srcdob", "The SRCDOB estimate", dob, 2)
        self.section("verification", "Verification", verification, 2)
        self.section("errata", "Errata of the paper", errata, 2)

    # -- frequency analysis -------------------------------------------------------------------

    def build_analysis(self) -> None:
        from srcdob.reports.figures import bode_figure

        a = self.r.analysis
        if a is None or self.summary is None:
            self.section("analysis", "Frequency analysis", [_p("The analyse stage was not run.")])
            return
        Ts = self.study.implementation.sample_time
        bode = {data.key: data for data in a.bode}
        blocks: list[Block] = [
            _p(
                "On the true plant J_L = ",
                fmt(a.true_JL_factor),
                " J_Ln; digital responses (solid) stop at the Nyquist frequency ",
                f"{fmt(0.5 / Ts)} Hz, continuous ones are dashed. Controllers: the paper's "
                "SRC+SRCDOB (ω_C = 50π, ω_Q = 600·2π rad/s) and PID+DOB (ω_C = 30·2π, ω_Q = "
                "25·2π rad/s), and, where the tuning ran, the tuned robust SRC+SRCDOB.",
            ),
            _fig(
                "fig-plant",
                bode_figure(bode["fig04_plant"]),
                ["The plant T_M → θ_M (Fig. 4 analogue), nominal and true."],
            ),
            _fig(
                "fig-psrc",
                bode_figure(bode["fig08_psrc"], xlim=(1.0, 0.5 / Ts)),
                [
                    "The SRC plant P_SRC (Fig. 8 analogue): nominal, perturbed (J_L = 2 J_Ln) and "
                    "nominalised by the SRCDOB."
                ],
            ),
        ]
        sens = self.x.sensitivities
        if sens is not None:
            blocks.append(
                _fig(
                    "fig-sm",
                    bode_figure(sens[0]),
                    ["Motor-side sensitivity S_M = −u_M/d_M = 1/(1 + L) (Fig. 9 analogue)."],
                )
            )
            blocks.append(
                _fig(
                    "fig-sl",
                    bode_figure(sens[1]),
                    [
                        "Load-side sensitivity S_L = −u_L/d_L (Fig. 10 analogue): ∝ s at low "
                        "frequency for PID+DOB (steady load error), ∝ s² for SRC+SRCDOB."
                    ],
                )
            )
        rows: list[list[Any]] = []
        for name, per_loop in self.summary["margins"].items():
            for loop in ("digital", "continuous"):
                m = per_loop[loop]
                src = f"summary:margins/{name}/{loop}"
                rows.append(
                    [
                        f"{self.analysed} {name}",
                        loop,
                        "yes" if m["stable"] else "NO",
                        _cell(m["gain_margin_dB"], f"{src}/gain_margin_dB", 3),
                        _cell(m["phase_margin_deg"], f"{src}/phase_margin_deg", 3),
                        _cell(m["disk_margin"], f"{src}/disk_margin", 3),
                        _cell(m["Ms"], f"{src}/Ms", 3),
                        _cell(_number(m["phase_margin_freq"]) / _TWO_PI, None, 4),
                    ]
                )
        blocks.append(
            _table(
                "margins-true",
                [
                    f"Margins of the {self.analysed_whose} controllers on the true plant "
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
            _fig(
                "fig-sweep",
                _sweep_figure(self.r),
                [
                    "Margins against J_L over the study's range (digital loop), with the tuning "
                    "limits dotted."
                ],
            )
        )
        rows = []
        reports = dict(self.summary["robustness_vs_J_L"])
        for name, rep in reports.items():
            w = rep["worst"]
            src = f"summary:robustness_vs_J_L/{name}/worst"
            rows.append(
                [
                    f"{self.analysed} {name}",
                    rep["verdict"],
                    *[
                        _cell(w[key]["value"], f"{src}/{key}/value", 3)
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
            _table(
                "margins-range",
                [
                    f"Worst case over the J_L range of the {self.analysed_whose} controllers "
                    "(13 samples, worst cases refined)."
                ],
                ["controller", "verdict", "Ms", "disk α", "GM (dB)", "PM (°)", "decay (1/s)", "ζ"],
                rows,
                "llrrrrrr",
            )
        )
        self.section("analysis", "Frequency analysis", blocks)

    # -- tuning -------------------------------------------------------------------------------

    def build_tuning(self) -> None:
        from srcdob.pipeline import tuning_spec

        r = self.r
        spec = r.tuning.spec if r.tuning is not None else tuning_spec(self.study)
        lo, hi = self.study.range_of("J_L")
        blocks: list[Block] = [
            _p(
                {"b": "Decision variables: "},
                _sym("omega_C"),
                " (the triple closed-loop root of C_FB) and ",
                _sym("omega_Q"),
                " (the Q-filter cut-off) of ",
                spec.controller,
                f", in ω_C ∈ {_range(*spec.omega_C_bounds)} rad/s, ω_Q ∈ "
                f"{_range(*spec.omega_Q_bounds)} rad/s, for the digital loop, over "
                f"{spec.grid_points} plant samples of J_L ∈ {_range(lo, hi)} kg·m².",
            ),
        ]
        objective = r.tuning.table.meta["objective"] if r.tuning is not None else spec.objective
        if spec.objective == "disturbance":
            weight = spec.effective_motor_weight(self.study.plant.n)
            blocks.append(
                _p(
                    {"b": "Objective: "},
                    "the worst case over the plant samples of the integrated squared load-angle "
                    f"error over the horizon N T_s = {fmt(spec.horizon)} s after a unit load-side "
                    f"step, plus w = {fmt(weight)} (1/n², load-referred) times the same after a "
                    "unit motor-side step (x_L[k] and x_M[k] the load angle θ_L at sample k after "
                    "each step; exact closed-loop simulation of the digital loop):",
                )
            )
            blocks.append(
                _eq(from_latex(r"J = \max_{J_L} T_s \sum_{k<N} (x_L^2[k] + w\, x_M^2[k])"))
            )
        else:
            blocks.append(_p({"b": "Objective: "}, objective, "."))
        rows: list[list[Any]] = []
        for name, (what, symbol, sense, unit) in _CONSTRAINT_TEXT.items():
            value = getattr(spec, name)
            rows.append([what, f"{symbol} {sense} {fmt(value)}{unit}", name])
        blocks.append(
            _table(
                "constraints",
                ["Constraints, each for every plant sample (worst case over the range)."],
                ["constraint", "limit", "[tuning] key"],
                rows,
                "lll",
            )
        )
        if r.tuning is None:
            if "tune" in r.failures:
                first, *rest = r.failures["tune"].splitlines()
                blocks.append(_note("error", {"b": "No feasible design. "}, _tuner_text(first)))
                blocks.append(_ul([[_tuner_text(line)] for line in rest]))
            else:
                blocks.append(_p("The tune stage was not run."))
            self.section("tuning", "The tuning problem", blocks)
            return
        table = r.tuning.table
        rows = []
        for k, (row, label) in enumerate(zip(table.rows, table.meta["rows"], strict=True)):
            src = f"gains:rows/{k}"
            rows.append(
                [
                    label,
                    _range(*row.J_L_range),
                    _cell(row.omega_C, f"{src}/omega_C"),
                    _cell(row.omega_Q, f"{src}/omega_Q"),
                    _cell(row.objective, f"{src}/objective"),
                    _binding_text(row.binding, row.binding_J_L),
                ]
            )
        blocks.append(
            _table(
                "tuning-result",
                [
                    "Result of the tuning: the robust row and the schedule; the binding constraint "
                    "is the one active at the optimum (relative slack below 0.2 %), and where."
                ],
                [
                    "row",
                    "J_L range (kg·m²)",
                    "ω_C (rad/s)",
                    "ω_Q (rad/s)",
                    "objective",
                    "binding constraint (where)",
                ],
                rows,
                "llrrrl",
                size="small",
            )
        )
        runs = r.tuning.results[0].runs
        best = r.tuning.results[0].evaluation.controller
        rows = []
        for s0, s1, status in runs:
            rows.append([fmt(s0[0]), fmt(s0[1]), fmt(s1[0]), fmt(s1[1]), status.replace("_", " ")])
        spread = max(
            max(abs(e[0] / best.omega_C - 1), abs(e[1] / (best.omega_Q or 1) - 1))
            for _, e, _ in runs
        )
        blocks.append(
            _p(
                {"b": "Optimality check. "},
                f"IPOPT started from the {len(runs)} best points of a 7 × 7 scan of the box; "
                "the reported design is the best end point, re-evaluated exactly (eigenvalues "
                "and all margins over the range, worst case refined between samples). The end "
                f"points lie within {fmt(100 * spread, 2)} % of it (robust row):",
            )
        )
        blocks.append(
            _table(
                "multistart",
                ["Multistart of the robust row: start and end points of each NLP run."],
                ["start ω_C", "start ω_Q", "end ω_C", "end ω_Q", "solver status"],
                rows,
                "rrrrl",
                size="small",
            )
        )
        self.section("tuning", "The tuning problem", blocks)

    # -- certificates -------------------------------------------------------------------------

    def build_certificates(self) -> None:
        c = self.r.certificates
        if c is None or self.certs is None:
            why = (
                "the tuning is infeasible: there is no gain table to certify"
                if "tune" in self.r.failures
                else "the certify stage was not run"
            )
            self.section(
                "certificates", "Robust-stability certificates", [_p(f"No certificate: {why}.")]
            )
            return
        entries = self.certs["certificates"]
        rows: list[list[Any]] = []
        for k, (entry, (_label, cert)) in enumerate(zip(entries, c.certificates, strict=True)):
            src = f"certificates:certificates/{k}"
            count = len(cert.pieces)
            rows.append(
                [
                    entry["design"],
                    entry["method"],
                    _range(*entry["J_L_range"]),
                    "yes" if entry["proven"] else "NO",
                    str(count),
                    _cell(entry["condition_number"], f"{src}/condition_number", 3),
                ]
            )
        blocks: list[Block] = [
            _p(
                "Each row of the gain table is certified over its own J_L range, for the ideal "
                "continuous loop and for the digital loop, by LMIs solved with ",
                entries[0]["solver"] if entries else "cvxpy",
                ". A range is cut into pieces where no single Lyapunov matrix covers it; a row "
                "is proven when every piece is. What a certificate covers: ",
                {"b": "every constant J_L in the range"},
                " (time-invariant uncertainty; the continuous test also covers arbitrarily "
                "time-varying J_L), the loop named, the other plant parameters as the "
                "assumptions below say. The decay rate was not refined (the run's fast mode): "
                "stability is proven, its margin is not quantified.",
            ),
            _table(
                "certificate-table",
                ["The certificates (certificates/certificates.json)."],
                ["design", "loop", "J_L range", "proven", "pieces", "cond(P)"],
                rows,
                "lllcrr",
            ),
        ]
        pieces: list[Inline] = []
        for label, cert in c.certificates:
            spans = ", ".join(_range(p.J_L_lo, p.J_L_hi) for p in cert.pieces)
            pieces.append([f"{label}, {cert.method}: ", spans])
        blocks.append(_p({"b": "The pieces"}, " (J_L intervals, kg·m², each proven on its own):"))
        blocks.append(_ul(pieces))
        for method in ("continuous", "digital"):
            text = next((e["assumptions"] for e in entries if e["method"] == method), None)
            if text:
                blocks.append(_p({"b": f"Assumptions of the {method} test. "}, text))
        self.section("certificates", "Robust-stability certificates", blocks)

    # -- time responses -----------------------------------------------------------------------

    def build_simulation(self) -> None:
        from srcdob.reports.figures import (
            time_response_figure,
            tracking_error_figure,
            tracking_figure,
        )

        sim = self.r.simulation
        if sim is None:
            self.section("simulation", "Time responses", [_p("The simulate stage was not run.")])
            return
        tuned: dict[str, SimulationResult] = {}
        if self.x.simulation is not None:
            for scenario, results in self.x.simulation.runs:
                tuned[scenario.name] = results[0]
        blocks: list[Block] = [
            _p(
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
                    _fig(
                        ident, time_response_figure(all_results, caption.split(" (")[0]), [caption]
                    )
                )
            elif scenario.name == "tracking":
                blocks.append(
                    _fig(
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
                    _fig(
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
                        _cell(res.steady_state_error * 1e3, None, 3),
                        _cell(res.rms_error * 1e3, None, 3),
                        _cell(res.peak_error * 1e3, None, 3),
                    ]
                )
        blocks.append(
            _table(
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
            blocks.insert(
                0, _note("error", "Unstable on the true plant: ", ", ".join(sim.unstable))
            )
        self.section("simulation", "Time responses", blocks)

    # -- gain tables --------------------------------------------------------------------------

    def build_gains(self) -> None:
        r = self.r
        if r.tuning is None or self.gains is None:
            self.section(
                "gains", "Gain tables", [_p("No gain table: the tuning did not produce one.")]
            )
            return
        table = r.tuning.table
        gains_rows, robust_rows = [], []
        for k, row in enumerate(table.rows):
            src = f"gains:rows/{k}"
            name = "robust" if k == 0 else f"bin {k}"
            gains_rows.append(
                [
                    name,
                    _range(*row.J_L_range),
                    _cell(row.nominal_J_L, f"{src}/nominal_J_L"),
                    _cell(row.omega_C, f"{src}/omega_C", 6),
                    _cell(row.omega_Q, f"{src}/omega_Q", 6),
                    _cell(row.gamma, f"{src}/gamma"),
                    _cell(row.kp, f"{src}/kp", 6),
                    _cell(row.ki, f"{src}/ki", 6),
                    _cell(row.kd, f"{src}/kd", 6),
                    _cell(row.q_pole, f"{src}/q_pole", 6),
                ]
            )
            robust_rows.append(
                [
                    name,
                    "yes" if row.stable else "NO",
                    _cell(row.worst_disk_margin, f"{src}/worst_disk_margin"),
                    _cell(row.worst_Ms, f"{src}/worst_Ms"),
                    _cell(row.worst_gain_margin_dB, f"{src}/worst_gain_margin_dB"),
                    _cell(row.worst_phase_margin_deg, f"{src}/worst_phase_margin_deg"),
                    _cell(row.worst_decay_rate, f"{src}/worst_decay_rate"),
                    _cell(row.worst_damping, f"{src}/worst_damping"),
                    _binding_text(row.binding, row.binding_J_L).replace(" (interior optimum)", ""),
                ]
            )
        first = table.rows[0]
        blocks: list[Block] = [
            _p(
                f"Controller {table.controller}, sample time "
                f"{fmt(self.study.implementation.sample_time)} s; "
                f"the same for every row: α = {fmt(first.alpha)} kg·m², β = {fmt(first.beta)} "
                f"N·m·s/rad (B_Mn = 0 design), δ = {fmt(first.delta)} N·m·s/rad. As in "
                "tuning/gains.md; the C header tuning/gains.h holds the same rows with the "
                "difference equations."
            ),
            _table(
                "gain-table",
                [
                    "Gains of each row. γ in kg·m², k_p in 1/s², k_i in 1/s³, k_d in 1/s; a_Q = "
                    "exp(−ω_Q T_s) is the pole of the discretised Q filter."
                ],
                [
                    "row",
                    "J_L range (kg·m²)",
                    "J_Ln (kg·m²)",
                    "ω_C (rad/s)",
                    "ω_Q (rad/s)",
                    "γ",
                    "k_p",
                    "k_i",
                    "k_d",
                    "a_Q",
                ],
                gains_rows,
                "llrrrrrrrr",
                size="small",
            ),
            _table(
                "robustness-table",
                ["Worst-case robustness of each row over its J_L range."],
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
        blocks += self._schedule_blocks(table.meta.get("scheduled"))
        self.section("gains", "Gain tables", blocks)

    def _schedule_blocks(self, scheduled: Any) -> list[Block]:
        """The interpolating schedule: its form and coefficients, and a few of its rows."""
        if not isinstance(scheduled, dict):
            return []
        if "infeasible" in scheduled:
            return [_p(f"No interpolating schedule: {scheduled['infeasible']}")]
        table = scheduled["table"]
        step = max(1, (len(table) - 1) // 8)
        picks = sorted({*range(0, len(table), step), len(table) - 1})
        rows = []
        for k in picks:
            row = table[k]
            src = f"gains:meta/scheduled/table/{k}"
            rows.append(
                [
                    _cell(row["J_L"], f"{src}/J_L"),
                    _cell(row["omega_C"], f"{src}/omega_C", 6),
                    _cell(row["omega_Q"], f"{src}/omega_Q", 6),
                    _cell(row["kp"], f"{src}/kp", 6),
                    _cell(row["worst_Ms"], f"{src}/worst_Ms", 3),
                    _cell(row["worst_disk_margin"], f"{src}/worst_disk_margin", 3),
                    _cell(row["worst_decay_rate"], f"{src}/worst_decay_rate", 3),
                    _cell(row["objective_ratio"], f"{src}/objective_ratio", 3),
                ]
            )
        coefficients = "; ".join(
            f"{key}: " + ", ".join(fmt(c, 6) for c in scheduled[f"{key}_coefficients"])
            for key in ("omega_C", "omega_Q")
        )
        verdict = (
            f"It meets every constraint at each of the {len(table)} frozen J_L values checked."
            if scheduled["meets_constraints"]
            else f"It does NOT meet every constraint: {'; '.join(scheduled['violations'][:3])}."
        )
        return [
            _p(
                "Interpolating schedule (tuning/schedule.csv, gains.h, gains.json "
                f"meta.scheduled): ln ω = Σ c_i xⁱ with x = ln(J_L/{fmt(scheduled['center'])})"
                f"/{fmt(scheduled['half_span'])}, degree {scheduled['degree']}, the controller "
                "at each J_L designed with J_Ln = J_L; fitted to the best fixed designs of "
                f"narrow bins at {len(scheduled['anchors'])} anchors. Coefficients "
                f"{coefficients}. {verdict}"
            ),
            _table(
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
                    "k_p",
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

    # -- reproducibility ----------------------------------------------------------------------

    def build_reproducibility(self, study_text: str, source: str, command: str) -> None:
        digest = hashlib.sha256(study_text.encode("utf-8")).hexdigest()
        packages = [
            "srcdob",
            "numpy",
            "scipy",
            "sympy",
            "casadi",
            "cvxpy",
            "clarabel",
            "matplotlib",
            "control",
            "typst",
        ]
        rows = [["Python", sys.version.split()[0]]]
        for name in packages:
            try:
                version = metadata.version(name)
            except metadata.PackageNotFoundError:
                version = "not installed"
            rows.append([name, version])
        blocks: list[Block] = [
            _p("Command: ", {"code": command}),
            _p(
                "Study: ",
                source,
                "; SHA-256 of the study file's text (UTF-8): ",
                {"code": digest},
                ".",
            ),
            _table(
                "versions", ["Package versions of the run."], ["package", "version"], rows, "ll"
            ),
            _p("The study file:"),
            {"type": "pre", "text": study_text},
            _p(
                "Rebuild this report from the run's files without recomputing: ",
                {"code": "srcdob report --from DIR"},
                " (it reads DIR/report/report.json). Set SOURCE_DATE_EPOCH to fix the report's "
                "date; the rest of both files is a function of the study.",
            ),
        ]
        self.section("reproducibility", "Reproducibility", blocks)


def _canonical_toml(study: Any) -> str:
    """The study as TOML, when its file's text is not given."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v, ensure_ascii=False)
        if isinstance(v, list | tuple):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines = [f"name = {value(study.name)}", "", "[plant]"]
    lines += [f"{k} = {value(v)}" for k, v in study.plant.as_dict().items()]
    lines += ["", "[uncertainty]"]
    lines += [f"{k} = {value(list(v))}" for k, v in study.uncertainty.items()]
    lines += ["", "[implementation]"]
    lines += [
        f"{k} = {value(v)}" for k, v in study.implementation.as_dict().items() if v is not None
    ]
    lines += ["", "[tuning]"]
    lines += [f"{k} = {value(v)}" for k, v in study.tuning.items()]
    if study.source:
        lines += ["", "[source]"]
        for k, v in study.source.items():
            if isinstance(v, Mapping):
                inner = ", ".join(f"{a} = {value(b)}" for a, b in v.items())
                lines.append(f"{k} = {{ {inner} }}")
            else:
                lines.append(f"{k} = {value(v)}")
    return "\n".join(lines) + "\n"


def has_content(results: StudyResults) -> bool:
    """Whether a stage produced something to report (every stage skipped or failed: no)."""
    stages = (
        results.verification,
        results.derivation,
        results.analysis,
        results.simulation,
        results.tuning,
        results.certificates,
    )
    return any(stage is not None for stage in stages)


def report_data(
    results: StudyResults,
    extras: Extras | None = None,
    *,
    study_text: str | None = None,
    source: str | None = None,
    command: str = "srcdob run",
    date: _dt.datetime | None = None,
) -> dict[str, Any]:
    """The report's data (see :mod:`srcdob.reports.document`) from the pipeline's results.

    ``study_text``: the study file as read (default: the study as TOML); ``source``: where it
    came from (a path, or the built-in study); ``command``: the command line that made the run;
    ``date``: the report's date (default :func:`report_time`). ``extras`` defaults to
    :func:`complete`."""
    extras = extras if extras is not None else complete(results)
    date = date if date is not None else report_time()
    study = results.study
    text = study_text if study_text is not None else _canonical_toml(study)
    where = source if source is not None else "the study object given to the library"
    b = _Builder(results, extras)
    b.build_summary()
    b.build_plant(where)
    b.build_derivation()
    b.build_analysis()
    b.build_tuning()
    b.build_certificates()
    b.build_simulation()
    b.build_gains()
    b.build_reproducibility(text, where, command)
    stamp = date.astimezone(_dt.UTC)
    status = (
        "infeasible specification"
        if "tune" in results.failures
        else ("all checks hold" if results.exit_code == 0 else "see the warnings")
    )
    return {
        "format": FORMAT,
        "title": f"Design report: {study.name}",
        "subtitle": [
            [
                "Self Resonance Cancellation control with the SRC disturbance observer (SRC + "
                "SRCDOB) for a two-inertia servo joint, against PID + DOB"
            ],
            [
                f"Study “{study.name}” · {status} · srcdob {__version__} · "
                f"{stamp.strftime('%Y-%m-%d %H:%M UTC')}"
            ],
        ],
        "date": stamp.strftime("%Y-%m-%d"),
        "timestamp": [stamp.year, stamp.month, stamp.day, stamp.hour, stamp.minute, stamp.second],
        "generator": f"srcdob {__version__}",
        "footer": f"Generated by srcdob {__version__} on {stamp.strftime('%Y-%m-%d %H:%M:%S UTC')} "
        f"from the study “{study.name}”.",
        "sections": b.sections,
    }


# ---------------------------------------------------------------------------------------------
# printing and files


def render_html(data: Mapping[str, Any]) -> str:
    """The report as one self-contained HTML file."""
    _check(data)
    return to_html(data)


def render_pdf(data: Mapping[str, Any]) -> bytes:
    """The report as PDF (typst; fonts embedded, system fonts ignored for determinism)."""
    import typst

    _check(data)
    stamp = data["timestamp"]
    source, figures = to_typst_source(data, stamp)
    year, month, day, hour, minute, second = (int(v) for v in stamp)
    when = _dt.datetime(year, month, day, hour, minute, second, tzinfo=_dt.UTC)
    with tempfile.TemporaryDirectory(prefix="srcdob-report-") as tmp:
        root = Path(tmp)
        for name, svg in figures.items():
            (root / name).write_text(svg, encoding="utf-8")
        (root / "report.typ").write_text(source, encoding="utf-8")
        pdf = typst.compile(
            str(root / "report.typ"),
            root=str(root),
            format="pdf",
            ignore_system_fonts=True,
            timestamp=when,
        )
    if not isinstance(pdf, bytes):
        raise TypeError("typst returned no PDF")
    return pdf


def _check(data: Mapping[str, Any]) -> None:
    if not isinstance(data, Mapping) or data.get("format") != FORMAT:
        found = data.get("format") if isinstance(data, Mapping) else type(data).__name__
        raise InputError("report.json", found, f"not report data of format {FORMAT}")


def report_files(data: Mapping[str, Any], *, save_data: bool = True) -> dict[str, bytes]:
    """``report.html``, ``report.pdf`` and (``save_data``) ``report/report.json`` as bytes."""
    files = {"report.html": render_html(data).encode("utf-8"), "report.pdf": render_pdf(data)}
    if save_data:
        files[REPORT_DATA] = dumps_json(data).encode("utf-8")
    return files


def stage_report(stage: StagedOutput, data: Mapping[str, Any], *, save_data: bool = True) -> None:
    """Add the report's files (:func:`report_files`) to an output being staged."""
    for name, payload in report_files(data, save_data=save_data).items():
        stage.write_bytes(name, payload)


def write_report(out: str | Path, data: Mapping[str, Any], *, save_data: bool = True) -> list[Path]:
    """``out/report.html``, ``out/report.pdf`` and (``save_data``) ``out/report/report.json``
    written beside a finished run's other files (``srcdob report --from``), each replaced
    atomically. Both documents are printed before anything is written."""
    from srcdob.io import atomic_write_bytes

    root = Path(out)
    files = report_files(data, save_data=save_data)
    written = []
    for name, payload in sorted(files.items()):
        atomic_write_bytes(root / name, payload)
        written.append(root / name)
    return written


def load_report_data(run_dir: str | Path) -> dict[str, Any]:
    """The report data a run saved in ``run_dir/report/report.json``."""
    path = Path(run_dir) / REPORT_DATA
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise InputError(
            "--from",
            str(run_dir),
            f"no report data ({path.as_posix()}: "
            f"{err.strerror or 'cannot be read'}); run srcdob run first",
        ) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError("--from", path.as_posix(), f"not valid JSON ({err})") from None
    _check(data)
    return dict(data)


def roundtrip(data: Mapping[str, Any]) -> dict[str, Any]:
    """The data as ``report.json`` holds it (what ``--from`` reads back): printing from this
    makes a fresh build and a rebuild byte-identical."""
    return dict(json.loads(dumps_json(data)))


Progress = Callable[[str], None]
