"""Gain-table writers: CSV, Markdown, LaTeX (booktabs) and a C99 header, all from one column list.

Every writer takes a :class:`srcdob.optimise.tables.GainTable` and returns a string (the caller
does the I/O).  Columns are listed once (``_COLUMNS``) and every writer walks that list, so the
formats cannot drift apart; ``gains.json`` and its reader live in :mod:`srcdob.optimise.tables`.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

from srcdob.errors import InputError
from srcdob.optimise.goals import GOAL_COLUMNS
from srcdob.optimise.metrics import WORST_KEYS
from srcdob.optimise.tables import SRC_TYPES, GainRow, GainTable
from srcdob.reports.escape import c_comment, c_string, latex_text, md_text

__all__ = ["to_c_header", "to_csv", "to_latex", "to_markdown"]

# ---------------------------------------------------------------------------------------------
# Columns: (record key, Markdown head, LaTeX head, unit key, description); the unit key is
# looked up per controller because the C_FB gains act on e_SRC (SRC) or on e_M (PID).


@dataclass(frozen=True)
class _Column:
    key: str
    md: str
    tex: str
    unit: str
    doc: str


_COLUMNS = (
    _Column("J_L_lo", "J_L low", r"$J_{L,\mathrm{lo}}$", "inertia", "low end of the J_L range"),
    _Column("J_L_hi", "J_L high", r"$J_{L,\mathrm{hi}}$", "inertia", "high end of the J_L range"),
    _Column("nominal_J_L", "J_Ln", r"$J_{Ln}$", "inertia", "design (nominal) load inertia"),
    _Column("b_mn_zero", "B_Mn = 0", r"$B_{Mn}=0$", "bool", "designed with B_Mn = 0 (1 = yes)"),
    _Column("omega_C", "ω_C", r"$\omega_C$", "rad/s", "triple root of C_FB (section IV)"),
    _Column("omega_Q", "ω_Q", r"$\omega_Q$", "rad/s", "Q-filter cut-off, eq. (21)"),
    _Column("alpha", "α", r"$\alpha$", "inertia", "SRC alpha = J_Mn, eq. (11)"),
    _Column("beta", "β", r"$\beta$", "damping", "SRC beta = B_Mn, eq. (11)"),
    _Column("gamma", "γ", r"$\gamma$", "inertia", "SRC gamma = J_Ln/n, eq. (11)"),
    _Column("delta", "δ", r"$\delta$", "damping", "SRC delta = B_Ln/n, eq. (11)"),
    _Column("kp", "k_p", r"$k_p$", "kp", "proportional gain of C_FB"),
    _Column("ki", "k_i", r"$k_i$", "ki", "integral gain of C_FB"),
    _Column("kd", "k_d", r"$k_d$", "kd", "derivative gain of C_FB"),
    _Column("q_pole", "a_Q", r"$a_Q$", "1", "Q pole a = exp(-omega_Q T_s)"),
    _Column("q_gain", "1 − a_Q", r"$1-a_Q$", "1", "Q input gain 1 - a"),
    _Column(
        "stable", "stable", "stable", "bool", "closed loop stable over the whole range (1 = yes)"
    ),
    _Column("objective", "objective", "objective", "objective", "objective value"),
    _Column("worst_Ms", "Ms", r"$M_s$", "1", "worst peak sensitivity ||S||_inf"),
    _Column("worst_Ms_J_L", "at J_L", r"at $J_L$", "inertia", "J_L of that worst case"),
    _Column(
        "worst_disk_margin",
        "disk margin",
        r"$\alpha_{\mathrm{disk}}$",
        "1",
        "worst symmetric disk margin 1/||S - 1/2||_inf",
    ),
    _Column("worst_disk_margin_J_L", "at J_L", r"at $J_L$", "inertia", "J_L of that worst case"),
    _Column(
        "worst_gain_margin_dB",
        "GM",
        r"GM",
        "dB",
        "worst classical gain margin, either direction: min(upper, -lower) in dB",
    ),
    _Column("worst_gain_margin_J_L", "at J_L", r"at $J_L$", "inertia", "J_L of that worst case"),
    _Column("worst_phase_margin_deg", "PM", r"PM", "deg", "worst classical phase margin"),
    _Column("worst_phase_margin_J_L", "at J_L", r"at $J_L$", "inertia", "J_L of that worst case"),
    _Column(
        "worst_decay_rate",
        "decay rate",
        r"$\sigma_{\min}$",
        "1/s",
        "slowest closed-loop decay rate -ln|z|/T_s",
    ),
    _Column("worst_decay_rate_J_L", "at J_L", r"at $J_L$", "inertia", "J_L of that worst case"),
    _Column("worst_damping", "ζ_min", r"$\zeta_{\min}$", "1", "smallest closed-loop damping"),
    _Column("worst_damping_J_L", "at J_L", r"at $J_L$", "inertia", "J_L of that worst case"),
    _Column("binding", "binding", "binding", "text", "constraint active at the optimum"),
    _Column("binding_J_L", "at J_L", r"at $J_L$", "inertia", "J_L where it binds"),
)
_GAIN_KEYS = (
    "nominal_J_L",
    "omega_C",
    "omega_Q",
    "alpha",
    "beta",
    "gamma",
    "delta",
    "kp",
    "ki",
    "kd",
    "q_pole",
)
_ROBUST_KEYS = ("stable", *WORST_KEYS, "binding", "objective")

# unit key -> (ASCII for CSV heads and C comments, Markdown, LaTeX)
_UNITS = {
    "inertia": ("kg*m^2", "kg·m²", r"kg\,m$^2$"),
    "damping": ("N*m*s/rad", "N·m·s/rad", r"N\,m\,s/rad"),
    "rad/s": ("rad/s", "rad/s", "rad/s"),
    "1/s": ("1/s", "1/s", r"s$^{-1}$"),
    "dB": ("dB", "dB", "dB"),
    "deg": ("deg", "°", r"$^\circ$"),
    "1": ("1", "", ""),
    "bool": ("bool", "", ""),
    "text": ("text", "", ""),
    "objective": ("see meta", "", ""),
}
_GAIN_UNITS = {  # T_M = C_FB e_SRC with e_SRC in kg*m^2*rad (eq. (12)); PID: T_M = C_PID e_M
    "src": {
        "kp": ("1/s^2", "1/s²", r"s$^{-2}$"),
        "ki": ("1/s^3", "1/s³", r"s$^{-3}$"),
        "kd": ("1/s", "1/s", r"s$^{-1}$"),
    },
    "pid": {
        "kp": ("N*m/rad", "N·m/rad", r"N\,m/rad"),
        "ki": ("N*m/(rad*s)", "N·m/(rad·s)", r"N\,m/(rad\,s)"),
        "kd": ("N*m*s/rad", "N·m·s/rad", r"N\,m\,s/rad"),
    },
}


def _unit(column: _Column, controller: str) -> tuple[str, str, str]:
    if column.unit in ("kp", "ki", "kd"):
        return _GAIN_UNITS["src" if controller in SRC_TYPES else "pid"][column.unit]
    return _UNITS[column.unit]


def _record(row: GainRow) -> dict[str, Any]:
    out = {f.name: getattr(row, f.name) for f in fields(row) if f.name != "J_L_range"}
    out["J_L_lo"], out["J_L_hi"] = row.J_L_range
    return out


def _used(table: GainTable, keys: Sequence[str]) -> list[_Column]:
    """The columns among ``keys`` that some row fills (PID tables have no α…δ)."""
    records = [_record(r) for r in table.rows]
    by_key = {c.key: c for c in _COLUMNS}
    return [by_key[k] for k in keys if any(rec[k] is not None for rec in records)]


def _coefficient_heads(table: GainTable) -> list[tuple[str, str, int]]:
    """(block, "b" or "a", length) for every block, padded to the longest row."""
    heads = []
    for name in table.rows[0].difference_equations:
        for part in ("b", "a"):
            size = max(len(getattr(r.difference_equations[name], part)) for r in table.rows)
            heads.append((name, part, size))
    return heads


# ---------------------------------------------------------------------------------------------
# Cell formatting, one function per output format


def _csv_cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # shortest text that reads back to the same double
    return str(value)


def _md_cell(value: object) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "n/a" if math.isnan(value) else f"{value:.6g}"
    return md_text(str(value))


def _tex_cell(value: object) -> str:
    if value is None:
        return "---"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return "n/a"
        if math.isinf(value):
            return r"$\infty$" if value > 0 else r"$-\infty$"
        mantissa, _, exponent = f"{value:.4g}".partition("e")
        if not exponent:
            return f"${mantissa}$"
        power = f"10^{{{int(exponent)}}}"
        return f"${power}$" if mantissa == "1" else rf"${mantissa}\times {power}$"
    return latex_text(str(value))


def _c_number(value: float | None) -> str:
    if value is None or math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    return format(value, ".17g")  # 17 significant digits read back to the same double


def _c_identifier(text: str) -> str:
    name = re.sub(r"\W", "_", text, flags=re.ASCII)
    return f"b_{name}" if name[0].isdigit() else name


# ---------------------------------------------------------------------------------------------
# Writers (strings; the caller writes files)


def to_csv(table: GainTable) -> str:
    """One line per row: every scalar column (unit in the head), then the coefficients.

    Coefficients are ``<block>.b<i>`` and ``<block>.a<i>``; cells of a shorter row are empty.
    """
    columns = list(_COLUMNS)
    heads = [f"{c.key} [{_unit(c, table.controller)[0]}]" for c in columns]
    coefficient_heads = _coefficient_heads(table)
    heads += [f"{n}.{p}{i}" for n, p, size in coefficient_heads for i in range(size)]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(heads)
    for row in table.rows:
        record = _record(row)
        cells = [_csv_cell(record[c.key]) for c in columns]
        for name, part, size in coefficient_heads:
            values = getattr(row.difference_equations[name], part)
            cells += [_csv_cell(values[i]) if i < len(values) else "" for i in range(size)]
        writer.writerow(cells)
    return buffer.getvalue()


def _binding_text(row: GainRow) -> str:
    if row.binding_J_L is None:
        return str(row.binding)
    return f"{row.binding} @ J_L = {row.binding_J_L:.4g}"


def _grouped(table: GainTable) -> list[tuple[str, list[_Column]]]:
    return [("Gains", _used(table, _GAIN_KEYS)), ("Robustness", _used(table, _ROBUST_KEYS))]


def to_markdown(table: GainTable) -> str:
    """Two pipe tables (gains; worst-case robustness), one line per row of the table."""
    ts = table.implementation.sample_time
    lines = [f"Controller `{table.controller}`, sample time {ts:g} s."]
    for title, columns in _grouped(table):
        heads = ["J_L range (kg·m²)"]
        for c in columns:
            unit = _unit(c, table.controller)[1]
            heads.append(f"{c.md} ({unit})" if unit else c.md)
        lines += [
            "",
            f"**{title}**",
            "",
            "| " + " | ".join(heads) + " |",
            "|" + "|".join("---" for _ in heads) + "|",
        ]
        for row in table.rows:
            record = _record(row)
            cells = [f"[{row.J_L_range[0]:.6g}, {row.J_L_range[1]:.6g}]"]
            for c in columns:
                value = _binding_text(row) if c.key == "binding" else record[c.key]
                cells.append(_md_cell(value))
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def to_latex(table: GainTable) -> str:
    """Two booktabs ``tabular`` environments (gains; robustness) to place in a table float."""
    parts = [
        f"% srcdob gain table: controller {table.controller}, "
        f"sample time {table.implementation.sample_time:g} s (needs \\usepackage{{booktabs}})"
    ]
    for title, columns in _grouped(table):
        heads = [r"$J_L$ range / kg\,m$^2$"]
        for c in columns:
            unit = _unit(c, table.controller)[2]
            heads.append(f"{c.tex} / {unit}" if unit else c.tex)
        parts += [
            f"% {title}",
            r"\begin{tabular}{" + "l" + "r" * len(columns) + "}",
            r"\toprule",
            " & ".join(heads) + r" \\",
            r"\midrule",
        ]
        for row in table.rows:
            record = _record(row)
            cells = ["[" + ", ".join(_tex_cell(v) for v in row.J_L_range) + "]"]
            for c in columns:
                value = _binding_text(row) if c.key == "binding" else record[c.key]
                cells.append(_tex_cell(value))
            parts.append(" & ".join(cells) + r" \\")
        parts += [r"\bottomrule", r"\end{tabular}", ""]
    return "\n".join(parts)


def to_c_header(table: GainTable, prefix: str = "srcdob_gains") -> str:
    """A C99 header: one ``static const`` array per column, indexed by row.

    Numbers with ``%.17g`` (they read back to the same doubles); booleans as ``int``;
    ``NAN`` where a value does not exist; the binding constraint as strings; the
    difference-equation coefficients as ``[rows][length]`` arrays padded with zeros (a trailing
    zero coefficient leaves the filter unchanged).  Columns no row uses are left out.
    """
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", prefix):
        raise InputError("prefix", prefix, "must be a C identifier starting with a letter")
    macro = prefix.upper()
    count = f"{macro}_ROWS"
    records = [_record(r) for r in table.rows]
    body: list[str] = []
    for column in _used(table, [c.key for c in _COLUMNS]):
        unit = _unit(column, table.controller)[0]
        values = [rec[column.key] for rec in records]
        body.append(f"/* {column.doc} [{unit}] */")
        if column.unit == "text":
            items = ", ".join(c_string(str(v)) for v in values)
            body.append(f"static const char *const {prefix}_{column.key}[{count}] = {{{items}}};")
        elif column.unit == "bool":
            items = ", ".join("1" if v else "0" for v in values)
            body.append(f"static const int {prefix}_{column.key}[{count}] = {{{items}}};")
        else:
            items = ", ".join(_c_number(v) for v in values)
            body.append(f"static const double {prefix}_{column.key}[{count}] = {{{items}}};")
    blocks = {name: _c_identifier(name) for name in table.rows[0].difference_equations}
    if len(set(blocks.values())) != len(blocks):
        raise InputError("difference_equations", sorted(blocks), "names collide as C identifiers")
    for name, part, size in _coefficient_heads(table):
        ident = f"{prefix}_{blocks[name]}_{part}"
        length = f"{macro}_{blocks[name].upper()}_N{part.upper()}"
        body.append(f"/* block {c_comment(name)}: {part}[0..{size - 1}], powers of z^-1 */")
        body.append(f"#define {length} {size}")
        rows = []
        for row in table.rows:
            values = list(getattr(row.difference_equations[name], part))
            values += [0.0] * (size - len(values))
            rows.append("{" + ", ".join(_c_number(v) for v in values) + "}")
        body.append(f"static const double {ident}[{count}][{length}] = {{")
        body.append(",\n".join(f"    {r}" for r in rows))
        body.append("};")
    body += _schedule_c_block(table.meta.get("scheduled"), prefix)
    text = "\n".join(body)
    lo, hi = table.uncertainty.get("J_L", (table.plant.J_L, table.plant.J_L))
    head = [
        f"/* Gain table of srcdob: controller {c_comment(table.controller)}.",
        f" * Row k covers {prefix}_J_L_lo[k] <= J_L <= {prefix}_J_L_hi[k] (kg*m^2); "
        f"the table spans [{lo!r}, {hi!r}].",
        " * Nominal plant: "
        + ", ".join(f"{k} = {v!r}" for k, v in table.plant.as_dict().items())
        + ".",
        " * Generated file: regenerate with `srcdob tune` rather than editing. */",
        f"#ifndef {macro}_H",
        f"#define {macro}_H",
        "",
    ]
    if "NAN" in text or "INFINITY" in text:
        head.append("#include <math.h> /* NAN, INFINITY */")
        head.append("")
    head += [
        f"#define {count} {len(table.rows)}",
        f"#define {macro}_SAMPLE_TIME {_c_number(table.implementation.sample_time)} /* s */",
        f"#define {macro}_DELAY_SAMPLES {table.implementation.delay_samples}",
        "/* observer velocity-form gain w: d_hat = z - w*p, v = T_M + w*p; w = omega_Q, or",
        " * q_gain/SAMPLE_TIME when OBSERVER_MATCHED is 1 (srcdob Implementation.observer) */",
        f"#define {macro}_OBSERVER_MATCHED {int(table.implementation.observer == 'matched')}",
        "",
    ]
    return "\n".join([*head, text, "", f"#endif /* {macro}_H */", ""])


# the columns of the interpolating schedule's dense table in the header and schedule.csv
SCHEDULE_COLUMNS = (
    "J_L", "omega_C", "omega_Q", "alpha", "beta", "gamma", "delta", "kp", "ki", "kd",
    *WORST_KEYS, *GOAL_COLUMNS, "objective", "objective_ratio",
)  # fmt: skip


def schedule_rows(scheduled: object) -> list[dict[str, Any]]:
    """The dense table of ``meta.scheduled`` (empty when there is none), numeric columns of
    :data:`SCHEDULE_COLUMNS` that its controller has."""
    if not isinstance(scheduled, Mapping) or not isinstance(scheduled.get("table"), list):
        return []
    rows = [r for r in scheduled["table"] if isinstance(r, Mapping)]
    used = [c for c in SCHEDULE_COLUMNS if rows and all(r.get(c) is not None for r in rows)]
    # gains.json writes NaN and ±∞ as the strings "nan", "inf", "-inf"
    return [{c: _special(r[c]) for c in used} for r in rows]


def _special(value: Any) -> Any:
    return float(value) if isinstance(value, str) and value in ("nan", "inf", "-inf") else value


def _schedule_unit(key: str, controller: str) -> str:
    """The ASCII unit of a column of ``schedule.csv`` (as in ``gains.csv``'s heads)."""
    from srcdob.optimise.goals import GOALS

    by_key = {c.key: c for c in _COLUMNS}
    if key == "J_L":
        return _UNITS["inertia"][0]
    if key in by_key:
        return _unit(by_key[key], controller)[0]
    goals = {g.column: g for g in GOALS.values()}
    if key in goals:
        return goals[key].unit.replace("·", "*")
    if key == "objective_ratio":
        return "1"
    raise KeyError(key)


def schedule_csv(scheduled: object) -> str:
    """``schedule.csv``: the interpolating schedule's dense table, one row per J_L; each head
    the column's key and its unit, as ``gains.csv``'s (``omega_C [rad/s]``)."""
    rows = schedule_rows(scheduled)
    if not rows:
        return ""
    assert isinstance(scheduled, Mapping)  # schedule_rows found its table
    controller = str(scheduled.get("controller", ""))
    columns = list(rows[0])
    lines = [",".join(f"{c} [{_schedule_unit(c, controller)}]" for c in columns)]
    lines += [",".join(_csv_number(r[c]) for c in columns) for r in rows]
    return "\n".join(lines) + "\n"


def _csv_number(value: object) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int | float):
        return repr(float(value))
    return str(value)


def _schedule_c_block(scheduled: object, prefix: str) -> list[str]:
    """The interpolating schedule in C: its coefficients (evaluate
    ``exp(sum c[i] x^i)``, ``x = log(J_L/center)/half_span``, clip to the bounds) and the
    dense table of gains at frozen J_L."""
    rows = schedule_rows(scheduled)
    if not rows or not isinstance(scheduled, Mapping):
        return []
    macro = f"{prefix.upper()}_SCHED"
    name = f"{prefix}_sched"
    degree = int(scheduled["degree"])
    out = [
        "/* Interpolating schedule (srcdob optimise.schedule): omega = exp(sum_i c[i] x^i),",
        f" * x = log(J_L / {name}_center) / {name}_half_span, clipped to the bounds; the",
        " * controller at J_L is designed with nominal J_L = J_L. "
        + (
            "Meets every constraint at the checked J_L."
            if scheduled.get("meets_constraints")
            else "Does NOT meet every constraint: see gains.json meta.scheduled.violations."
        ),
        " */",
        f"#define {macro}_DEGREE {degree}",
        f"static const double {name}_center = {_c_number(scheduled['center'])}; /* kg*m^2 */",
        f"static const double {name}_half_span = {_c_number(scheduled['half_span'])};",
    ]
    for key in ("omega_C", "omega_Q"):
        coefficients = ", ".join(_c_number(c) for c in scheduled[f"{key}_coefficients"])
        lo, hi = scheduled[f"{key}_bounds"]
        out.append(
            f"static const double {name}_{key}_coef[{macro}_DEGREE + 1] = {{{coefficients}}};"
        )
        out.append(
            f"static const double {name}_{key}_bounds[2] = {{{_c_number(lo)}, {_c_number(hi)}}};"
            " /* rad/s */"
        )
    out.append(f"#define {macro}_POINTS {len(rows)}")
    for column in rows[0]:
        items = ", ".join(_c_number(r[column]) for r in rows)
        out.append(f"static const double {name}_{column}[{macro}_POINTS] = {{{items}}};")
    return out
