"""One design's numbers in C: the gain set, the tuned rows, the binned and the interpolating
schedule (``P_T_gains.h``, ``P_T_gains.c``).

The design formulas of ``P_T_design()`` are printed from srcdob's symbolic derivations: eq. (11)
as :func:`srcdob.symbolic.src.solve_src_parameters` solves it from P_SRCn = 1/s², the
multiple-root PID gains of :func:`srcdob.symbolic.placement.pid_multiple_root_gains`; Q's pole
and the observer gain as :func:`srcdob.digital.q_pole` and
:meth:`srcdob.params.Implementation.observer_gain` compute them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import sympy as sp
from sympy.printing.c import C99CodePrinter

from srcdob.optimise.tables import GainTable
from srcdob.params import Implementation
from srcdob.reports.codegen.common import (
    GAIN_FIELDS,
    Names,
    box,
    c_string,
    field,
    row_numbers,
)
from srcdob.reports.codegen.designs import Design

__all__ = ["gains_header", "gains_source"]


class _CPrinter(C99CodePrinter):  # type: ignore[misc]
    """sympy's C99 printer with powers as ``<P>_POW(x, k)`` (the chosen type's ``pow``; Python
    evaluates ``x**k`` of a float with the C library's ``pow`` too)."""

    def __init__(self, pow_macro: str, names: Mapping[str, str]) -> None:
        super().__init__({"strict": False})
        self._pow, self._names = pow_macro, names

    def _print_Pow(self, expr: sp.Pow) -> str:
        return f"{self._pow}({self._print(expr.base)}, {self._print(expr.exp)})"

    def _print_Symbol(self, expr: sp.Symbol) -> str:
        return self._names.get(expr.name, expr.name)


def _design_formulas(design: Design, n: Names, fields: Sequence[str]) -> list[str]:
    """The statements of ``design()``: eq. (11) (solved symbolically from P_SRCn = 1/s²), the
    rigid body J_t, the multiple-root PID gains (section IV), Q's pole and the observer gain."""
    from srcdob.symbolic.placement import pid_multiple_root_gains
    from srcdob.symbolic.src import solve_src_parameters

    P = n.P
    names = {
        "J_Mn": f"{P}_J_M",
        "B_Mn": f"{P}_B_M",
        "J_Ln": "J_L_nominal",
        "B_Ln": f"{P}_B_L",
        "n": f"{P}_GEAR_RATIO",
        "omega_C": "omega_C",
        "J": "J",
    }
    printer = _CPrinter(f"{P}_POW", names)
    src = design.controller in ("src", "src+srcdob")
    out: list[str] = []
    if src:
        solution, _ = solve_src_parameters()
        out.append("    /* eq. (11): the unique alpha..delta with P_SRCn = 1/s^2 */")
        for key in ("alpha", "beta", "gamma", "delta"):
            expr = solution[key]
            if key == "beta" and design.b_mn_zero:
                out.append(f"    g->beta = {n.R(0.0)}; /* the B_Mn = 0 design of section III-C */")
                continue
            out.append(f"    g->{key} = {printer.doprint(expr)};")
        out.append(f"    J = {n.R(1.0)}; /* C_FB is placed for P_SRCn = 1/s^2 */")
    else:
        J_Mn, J_Ln, nn = sp.symbols("J_Mn J_Ln n", positive=True)
        rigid = J_Mn + J_Ln / nn**2  # TwoInertiaParams.rigid_inertia
        out.append(f"    J = {printer.doprint(rigid)}; /* J_t: the rigid body */")
        if "J" in fields:  # the DOB's momentum J_t*omega_M (PID without observer: unused)
            out.append("    g->J = J;")
    out.append(
        "    /* section IV: C_FB = k_p + k_i/s + k_d s, three roots at -omega_C for 1/(J s^2) */"
    )
    for key, expr in pid_multiple_root_gains().items():
        out.append(f"    g->{key} = {printer.doprint(expr)};")
    if design.rows[0].controller.omega_Q is not None:
        out += [
            "    /* Q = omega_Q/(s + omega_Q), eq. (21), discretised exactly for a held input */",
            f"    g->a = {P}_EXP(-omega_Q * {P}_SAMPLE_TIME);",
            "    g->q_gain = 1 - g->a;",
            f"#if {P}_OBSERVER_MATCHED",
            f"    g->w = -{P}_EXPM1(-omega_Q * {P}_SAMPLE_TIME) / {P}_SAMPLE_TIME;",
            "#else",
            "    g->w = omega_Q;",
            "#endif",
            "    g->omega_Q = omega_Q;",
        ]
    out += ["    g->omega_C = omega_C;", "    g->J_L_nominal = J_L_nominal;"]
    return out


def _fields(design: Design, impl: Implementation) -> list[str]:
    return list(row_numbers(design, impl, 0))


def gains_header(design: Design, table: GainTable, n: Names, provenance: list[str]) -> str:
    impl, M, real = table.implementation, n.M, n.real
    unit_index = 1 if design.controller in ("src", "src+srcdob") else 2
    struct = []
    for name in _fields(design, impl):
        doc, *units = GAIN_FIELDS[name]
        unit = units[unit_index - 1]
        struct += field(f"{real} {name}", doc + (f" [{unit}]" if unit else ""))
    rows = len(design.rows)
    bins = rows - design.first_bin
    schedule = design.schedule
    lines = box(
        [
            f"{n.base}_gains.h -- the numbers of {design.controller}: gain sets, the tuned rows,",
            "the schedules.",
            "",
            *provenance,
            "",
            f"Designs: {design.source}.",
            "",
            f"{n.type('gains')} is one design (one gain set) for {n.base}_step(). The tuned rows",
            f"of gains.json are {n.base}_rows[]: row {M}_ROBUST is the robust design for the",
            f"whole J_L range; rows {M}_FIRST_BIN .. {M}_ROWS - 1 are the binned schedule",
            f"({bins} bins), chosen for a J_L by {n.base}_select_bin(). Between rows, switch",
            f"with {n.base}_switch(): bumpless (see {n.base}.h).",
            "",
            f"{n.base}_design() computes a gain set from omega_C, omega_Q and the design load",
            "inertia J_Ln, as srcdob does (eq. (11), section IV, eq. (21)).",
            *(
                [
                    "",
                    f"{n.base}_schedule() is the interpolating schedule of gains.json",
                    "meta.scheduled: ln omega = sum_i c[i] x^i, x = ln(J_L/center)/half_span,",
                    "omega clipped to its search bounds, the gains designed with J_Ln = J_L. "
                    + (
                        "It meets every constraint at the J_L values srcdob checked (frozen J_L;"
                        if schedule.meets_constraints
                        else "It does NOT meet every constraint: see gains.json"
                        " meta.scheduled.violations ("
                    ),
                    "a J_L that changes while the drive runs is not covered by that check).",
                ]
                if schedule is not None
                else []
            ),
        ]
    )
    body = [
        *lines,
        f"#ifndef {M}_GAINS_H",
        f"#define {M}_GAINS_H",
        "",
        f'#include "{n.prefix}_study.h"',
        "",
        f"/* one gain set of {design.controller} */",
        "typedef struct {",
        *struct,
        f"}} {n.type('gains')};",
        "",
        "/* a tuned row of gains.json: the J_L range it covers and its gain set */",
        "typedef struct {",
        "    const char *label;",
        f"    {real} J_L_lo; /* [kg*m^2] */",
        f"    {real} J_L_hi; /* [kg*m^2] */",
        f"    {n.type('gains')} gains;",
        f"}} {n.type('row')};",
        "",
        f"#define {M}_ROWS {rows}",
        f"#define {M}_ROBUST 0 /* the robust design for the whole J_L range */",
        f"#define {M}_FIRST_BIN {design.first_bin} /* the first row of the binned schedule */",
        f"#define {M}_B_MN_ZERO {int(design.b_mn_zero)} /* designed with B_Mn = 0 (III-C) */",
        f"extern const {n.type('row')} {n.base}_rows[{M}_ROWS];",
        "",
        "/* The row of the binned schedule for J_L [kg*m^2]: the first bin whose upper end is",
        " * >= J_L (the last bin above every bin, the first below). The current row is kept",
        " * while J_L stays within its range widened by the relative hysteresis",
        " * ([lo/(1 + h), hi*(1 + h)]); pass current = -1 for none. Without bins: ROBUST. */",
        f"int {n.base}_select_bin({real} J_L, int current, {real} hysteresis);",
        "",
        "/* The gain set designed for omega_C, omega_Q [rad/s] and J_Ln [kg*m^2] */",
        f"void {n.base}_design({real} omega_C, {real} omega_Q, {real} J_L_nominal,",
        f"    {n.type('gains')} *gains);",
        "",
        f"#define {M}_SCHEDULED {int(schedule is not None)}",
    ]
    if schedule is not None:
        body += [
            "/* The interpolating schedule's gain set at J_L [kg*m^2] (see above) */",
            f"void {n.base}_schedule({real} J_L, {n.type('gains')} *gains);",
        ]
    body += ["", f"#endif /* {M}_GAINS_H */", ""]
    return "\n".join(body)


def gains_source(design: Design, table: GainTable, n: Names, provenance: list[str]) -> str:
    impl, P, M, real = table.implementation, n.P, n.M, n.real
    rows = []
    for index, row in enumerate(design.rows):
        values = row_numbers(design, impl, index)
        fields = ",\n".join(f"            .{k} = {n.R(v)}" for k, v in values.items())
        lo, hi = row.J_L_range
        rows.append(
            "\n".join(
                [
                    "    {",
                    f"        {c_string(row.label)},",
                    f"        {n.R(lo)},",
                    f"        {n.R(hi)},",
                    "        {",
                    fields,
                    "        }",
                    "    }",
                ]
            )
        )
    out = [
        *box([f"{n.base}_gains.c -- the numbers of {design.controller}.", "", *provenance]),
        f'#include "{n.base}_gains.h"',
        "",
        f"const {n.type('row')} {n.base}_rows[{M}_ROWS] = {{",
        ",\n".join(rows),
        "};",
        "",
        f"int {n.base}_select_bin({real} J_L, int current, {real} hysteresis)",
        "{",
        "    int k;",
        f"    if ({M}_FIRST_BIN >= {M}_ROWS) {{",
        f"        return {M}_ROBUST;",
        "    }",
        f"    if (current >= {M}_FIRST_BIN && current < {M}_ROWS) {{",
        f"        const {n.type('row')} *row = &{n.base}_rows[current];",
        f"        if (row->J_L_lo / ({n.R(1.0)} + hysteresis) <= J_L",
        f"            && J_L <= row->J_L_hi * ({n.R(1.0)} + hysteresis)) {{",
        "            return current;",
        "        }",
        "    }",
        f"    for (k = {M}_FIRST_BIN; k < {M}_ROWS; ++k) {{",
        f"        if ({n.base}_rows[k].J_L_hi >= J_L) {{",
        "            return k;",
        "        }",
        "    }",
        f"    return {M}_ROWS - 1;",
        "}",
        "",
        f"void {n.base}_design({real} omega_C, {real} omega_Q, {real} J_L_nominal,",
        f"    {n.type('gains')} *g)",
        "{",
        f"    {real} J;",
        *(["    (void)omega_Q; /* no observer */"] * (design.rows[0].controller.omega_Q is None)),
        *_design_formulas(design, n, list(row_numbers(design, impl, 0))),
        "}",
    ]
    schedule = design.schedule
    if schedule is not None:
        (lo_C, hi_C), (lo_Q, hi_Q) = schedule.bounds

        def poly(coefficients: Sequence[float]) -> list[str]:
            """``sum_i c[i] x^i`` left to right, as Python's ``sum(c * x**i ...)``."""
            parts = []
            for i, c in enumerate(coefficients):
                power = "" if i == 0 else (" * x" if i == 1 else f" * {P}_POW(x, {i})")
                term = f"{n.R(abs(c))}{power}"
                parts.append(term if i == 0 and c >= 0 else f"{'-' if c < 0 else '+'} {term}")
            if coefficients[0] < 0:
                parts[0] = f"-{parts[0][2:]}"
            return parts

        def assign(name: str, coefficients: Sequence[float]) -> list[str]:
            parts = poly(coefficients)
            lines = [f"    const {real} ln_{name} = {parts[0]}"]
            lines += [f"        {part}" for part in parts[1:]]
            lines[-1] += ";"
            return lines

        constant = max(len(schedule.omega_C_coefficients), len(schedule.omega_Q_coefficients)) == 1
        where = (
            ["    /* degree 0: one omega_C, omega_Q at every J_L (the gains follow J_L) */"]
            if constant
            else [
                f"    const {real} center = {n.R(schedule.center)}; /* sqrt(J_lo*J_hi) [kg*m^2] */",
                f"    const {real} half_span = {n.R(schedule.half_span)}; /* ln(J_hi/J_lo)/2 */",
                f"    const {real} x = half_span > 0 ? {P}_LOG(J_L / center) / half_span : "
                f"{n.R(0.0)};",
            ]
        )
        out += [
            "",
            f"void {n.base}_schedule({real} J_L, {n.type('gains')} *g)",
            "{",
            *where,
            *assign("omega_C", schedule.omega_C_coefficients),
            *assign("omega_Q", schedule.omega_Q_coefficients),
            f"    {real} omega_C = {P}_EXP(ln_omega_C);",
            f"    {real} omega_Q = {P}_EXP(ln_omega_Q);",
            "    /* clipped to the search bounds [rad/s] */",
            f"    omega_C = omega_C < {n.R(lo_C)} ? {n.R(lo_C)} : omega_C;",
            f"    omega_C = omega_C > {n.R(hi_C)} ? {n.R(hi_C)} : omega_C;",
            f"    omega_Q = omega_Q < {n.R(lo_Q)} ? {n.R(lo_Q)} : omega_Q;",
            f"    omega_Q = omega_Q > {n.R(hi_Q)} ? {n.R(hi_Q)} : omega_Q;",
            f"    {n.base}_design(omega_C, omega_Q, J_L, g);",
            "}",
        ]
    out.append("")
    return "\n".join(out)
