"""The C99 library of ``srcdob codegen``: the files, as text, from the designs of a gain table.

Files (``P`` is the prefix, ``T`` the controller: ``src_srcdob``, ``pid_dob``):

* ``P_real.h``: the number type, ``double`` or ``float`` (``-DP_USE_FLOAT``), from one source;
* ``P_study.h``: the study the designs are for (sample time, delay, gear ratio, plant, limit);
* ``P_T_gains.h``, ``P_T_gains.c``: one design's numbers (a gain set), the tuned rows of
  ``gains.json``, the binned schedule's row selection, the design formulas and the
  interpolating schedule at a J_L;
* ``P_T.h``, ``P_T.c``: the controller — state, ``init``, ``reset``, ``step``, ``switch`` —
  printed from its block description (:func:`srcdob.digital.controller_program`);
* ``P_delay.h``, ``P_delay.c``: an optional delay line reproducing the analysed timing;
* ``example_isr.c``: the integration example of the README; ``README.md``; ``codegen.json``.
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import sympy as sp
from sympy.printing.c import C99CodePrinter

from srcdob._version import __version__
from srcdob.digital import (
    CONSTANT_NUMBERS,
    ControllerParameters,
    ControllerProgram,
    controller_program,
)
from srcdob.errors import InputError
from srcdob.optimise.tables import GainTable
from srcdob.params import Implementation
from srcdob.reports.codegen.cprint import Printer, ascii_text
from srcdob.reports.codegen.designs import Design, designs_of
from srcdob.reports.codegen.numbers import c_literal

__all__ = ["GAIN_FIELDS", "Library", "generate", "program_of", "row_numbers"]

_PREFIX = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,30}")

# the numbers of a gain set, in the order of the struct; (description, unit per SRC / PID)
GAIN_FIELDS: dict[str, tuple[str, str, str]] = {
    "alpha": ("alpha = J_Mn, eq. (11)", "kg*m^2", ""),
    "beta": ("beta = B_Mn, eq. (11); 0 in the B_Mn = 0 design of section III-C", "N*m*s/rad", ""),
    "gamma": ("gamma = J_Ln/n, eq. (11)", "kg*m^2", ""),
    "delta": ("delta = B_Ln/n, eq. (11)", "N*m*s/rad", ""),
    "J": ("J_t = J_Mn + J_Ln/n^2: the rigid body the PID and the DOB are designed for", "",
          "kg*m^2"),
    "kp": ("k_p of C_FB: three closed-loop roots at -omega_C (section IV)", "1/s^2", "N*m/rad"),
    "ki": ("k_i of C_FB", "1/s^3", "N*m/(rad*s)"),
    "kd": ("k_d of C_FB", "1/s", "N*m*s/rad"),
    "a": ("a = exp(-omega_Q*T_s): the pole of Q, eq. (21), exact for a held input", "1", "1"),
    "q_gain": ("1 - a: the input gain of Q", "1", "1"),
    "w": ("w: the observer gain, omega_Q (velocity form) or (1 - a)/T_s (matched)", "rad/s",
          "rad/s"),
    "omega_C": ("omega_C: the triple root of C_FB (information; step does not read it)", "rad/s",
                "rad/s"),
    "omega_Q": ("omega_Q: the cut-off of Q (information)", "rad/s", "rad/s"),
    "J_L_nominal": ("J_Ln: the load inertia the gains are designed for (information)", "kg*m^2",
                    "kg*m^2"),
}  # fmt: skip
_INFO_FIELDS = ("omega_C", "omega_Q", "J_L_nominal")


def program_of(design: Design, impl: Implementation, index: int = 0) -> ControllerProgram:
    """The block description of a design's row ``index``."""
    ctrl = design.rows[index].controller
    return controller_program(ControllerParameters.of(ctrl, impl))


def row_numbers(design: Design, impl: Implementation, index: int) -> dict[str, float]:
    """The gain set of row ``index``: the program's numbers and the information fields."""
    program = program_of(design, impl, index)
    ctrl = design.rows[index].controller
    out = {
        name: float(program.number(name))
        for name in program.number_names()
        if name not in CONSTANT_NUMBERS
    }
    out["omega_C"] = float(ctrl.omega_C)
    if ctrl.omega_Q is not None:
        out["omega_Q"] = float(ctrl.omega_Q)
    out["J_L_nominal"] = float(ctrl.nominal.J_L)
    return {name: out[name] for name in GAIN_FIELDS if name in out}


@dataclass(frozen=True)
class _Names:
    prefix: str
    tag: str

    @property
    def P(self) -> str:
        return self.prefix.upper()

    @property
    def base(self) -> str:
        return f"{self.prefix}_{self.tag}"

    @property
    def M(self) -> str:
        return self.base.upper()

    @property
    def real(self) -> str:
        return f"{self.prefix}_real"

    def R(self, x: float) -> str:
        """A literal of the chosen type (the sign outside the macro)."""
        text = f"{self.P}_R({c_literal(x)})"
        return f"-{text}" if x < 0 or (x == 0 and str(x).startswith("-")) else text

    def type(self, what: str) -> str:
        return f"{self.base}_{what}"


def _c_string(text: str) -> str:
    out = []
    for byte in text.encode("utf-8"):
        char = chr(byte)
        if char in '"\\':
            out.append("\\" + char)
        elif 32 <= byte < 127 and char != "?":  # "?" could start a trigraph
            out.append(char)
        else:
            out.append(f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


def _guard(name: str) -> str:
    return re.sub(r"\W", "_", name).upper()


def _plain(text: str) -> str:
    """A user's text (a study name) in a C comment: ASCII, anything else as '?'."""
    return "".join(ch if 32 <= ord(ch) < 127 else "?" for ch in text).replace("*/", "* /")


def _box(lines: Sequence[str]) -> list[str]:
    """A block comment of ASCII lines."""
    body = [ascii_text(line) for line in lines]
    return ["/* " + body[0], *[(" * " + line).rstrip() for line in body[1:]], " */"]


# ---------------------------------------------------------------------------------------------
# the common files


def _real_header(n: _Names, provenance: list[str]) -> str:
    P = n.P
    lines = _box(
        [
            f"{n.prefix}_real.h -- the number type of the generated controllers.",
            "",
            *provenance,
            "",
            f"Double precision by default; compile every file with -D{P}_USE_FLOAT for single",
            f"precision (one source for both). Every constant is written {P}_R(decimal), a",
            "literal of the chosen type whose decimal reads back to the same double, and to the",
            "single-precision rounding of that double, in either build.",
        ]
    )
    return "\n".join(
        [
            *lines,
            f"#ifndef {P}_REAL_H",
            f"#define {P}_REAL_H",
            "",
            "#include <math.h>",
            "",
            f"#ifdef {P}_USE_FLOAT",
            f"typedef float {n.real};",
            f"#define {P}_R(x) x##f",
            f"#define {P}_EXP expf",
            f"#define {P}_EXPM1 expm1f",
            f"#define {P}_LOG logf",
            f"#define {P}_POW powf",
            "#else",
            f"typedef double {n.real};",
            f"#define {P}_R(x) x",
            f"#define {P}_EXP exp",
            f"#define {P}_EXPM1 expm1",
            f"#define {P}_LOG log",
            f"#define {P}_POW pow",
            "#endif",
            "",
            "/* torque_limit of a controller state: no limit */",
            f"#define {P}_NO_TORQUE_LIMIT (({n.real})INFINITY)",
            "",
            f"#endif /* {P}_REAL_H */",
            "",
        ]
    )


def _study_header(n: _Names, table: GainTable, provenance: list[str]) -> str:
    P, impl, plant = n.P, table.implementation, table.plant
    lo, hi = table.uncertainty.get("J_L", (plant.J_L, plant.J_L))
    limit = f"{P}_NO_TORQUE_LIMIT" if impl.torque_limit is None else n.R(impl.torque_limit)
    observer = int(impl.observer == "matched")
    lines = _box(
        [
            f"{n.prefix}_study.h -- the study the controllers are designed for.",
            "",
            *provenance,
            "",
            "Timing (as the analysis models it): the angles are sampled every SAMPLE_TIME; the",
            "torque computed from the samples taken at t_k acts on the motor, held, from",
            "t_(k+DELAY_SAMPLES) to t_(k+DELAY_SAMPLES+1). With DELAY_SAMPLES = 1 that is the",
            "usual control interrupt: sample at the start of the period, compute, and write the",
            "torque so that it takes effect at the start of the next period. step() itself adds",
            f"no delay; {n.prefix}_delay.h holds a delay line for a drive that applies the torque",
            "at once. A drive with another latency needs a study with its delay_samples.",
        ]
    )
    defs = [
        (f"{P}_SAMPLE_TIME", n.R(impl.sample_time), "T_s [s]: call step() once per T_s"),
        (f"{P}_DELAY_SAMPLES", str(impl.delay_samples), "samples from sampling to torque"),
        (f"{P}_OBSERVER_MATCHED", str(observer), "1: w = (1 - a)/T_s; 0: w = omega_Q"),
        (f"{P}_GEAR_RATIO", n.R(plant.n), "n"),
        (f"{P}_J_M", n.R(plant.J_M), "J_Mn, nominal motor inertia [kg*m^2]"),
        (f"{P}_B_M", n.R(plant.B_M), "B_Mn, nominal motor damping [N*m*s/rad]"),
        (f"{P}_J_L", n.R(plant.J_L), "J_Ln, nominal load inertia [kg*m^2]"),
        (f"{P}_B_L", n.R(plant.B_L), "B_Ln, nominal load damping [N*m*s/rad]"),
        (f"{P}_K", n.R(plant.K), "K, stiffness at the motor [N*m/rad]"),
        (f"{P}_J_L_MIN", n.R(lo), "the J_L range the designs cover [kg*m^2]"),
        (f"{P}_J_L_MAX", n.R(hi), ""),
        (f"{P}_TORQUE_LIMIT", limit, "the study's torque limit [N*m], the default of init()"),
    ]
    body = [
        f"#define {name} {value}" + (f" /* {doc} */" if doc else "") for name, value, doc in defs
    ]
    return "\n".join(
        [
            *lines,
            f"#ifndef {P}_STUDY_H",
            f"#define {P}_STUDY_H",
            "",
            f'#include "{n.prefix}_real.h"',
            "",
            *body,
            "",
            f"#endif /* {P}_STUDY_H */",
            "",
        ]
    )


def _delay_files(n: _Names, provenance: list[str]) -> dict[str, str]:
    P, real, d = n.P, n.real, f"{n.prefix}_delay"
    header = "\n".join(
        [
            *_box(
                [
                    f"{d}.h -- the analysed computation delay as a delay line (optional).",
                    "",
                    *provenance,
                    "",
                    "The analysis applies the torque computed at sample k at sample",
                    f"k + {P}_DELAY_SAMPLES. A drive whose output takes effect at once gets that",
                    f"timing from {d}_push(): it returns the torque computed",
                    f"{P}_DELAY_SAMPLES calls earlier (0 N*m until then).",
                ]
            ),
            f"#ifndef {P}_DELAY_H",
            f"#define {P}_DELAY_H",
            "",
            f'#include "{n.prefix}_study.h"',
            "",
            "typedef struct {",
            f"    {real} slot[{P}_DELAY_SAMPLES > 0 ? {P}_DELAY_SAMPLES : 1]; /* [N*m] */",
            "    int next; /* the oldest slot */",
            f"}} {d};",
            "",
            f"void {d}_init({d} *line);",
            f"{real} {d}_push({d} *line, {real} torque);",
            "",
            f"#endif /* {P}_DELAY_H */",
            "",
        ]
    )
    source = "\n".join(
        [
            *_box([f"{d}.c -- the delay line of {d}.h.", "", *provenance]),
            f'#include "{d}.h"',
            "",
            f"void {d}_init({d} *line)",
            "{",
            "    int i;",
            f"    for (i = 0; i < {P}_DELAY_SAMPLES; ++i) {{",
            f"        line->slot[i] = {n.R(0.0)};",
            "    }",
            "    line->next = 0;",
            "}",
            "",
            f"{real} {d}_push({d} *line, {real} torque)",
            "{",
            f"    {real} oldest;",
            f"    if ({P}_DELAY_SAMPLES == 0) {{",
            "        return torque;",
            "    }",
            "    oldest = line->slot[line->next];",
            "    line->slot[line->next] = torque;",
            f"    line->next = (line->next + 1) % ({P}_DELAY_SAMPLES > 0 ? {P}_DELAY_SAMPLES : 1);",
            "    return oldest;",
            "}",
            "",
        ]
    )
    return {f"{d}.h": header, f"{d}.c": source}


# ---------------------------------------------------------------------------------------------
# one design: its numbers, rows and schedule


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


def _design_formulas(design: Design, n: _Names) -> list[str]:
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
        out.append(
            f"    J = {printer.doprint(rigid)}; /* J_t, the rigid body seen from the motor */"
        )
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


def _gains_header(design: Design, table: GainTable, n: _Names, provenance: list[str]) -> str:
    impl, M, real = table.implementation, n.M, n.real
    unit_index = 1 if design.controller in ("src", "src+srcdob") else 2
    struct = []
    for name in _fields(design, impl):
        doc, *units = GAIN_FIELDS[name]
        unit = units[unit_index - 1]
        struct.append(f"    {real} {name}; /* {doc}" + (f" [{unit}]" if unit else "") + " */")
    rows = len(design.rows)
    bins = rows - design.first_bin
    schedule = design.schedule
    lines = _box(
        [
            f"{n.base}_gains.h -- the numbers of {design.controller}: gain sets, the tuned rows,",
            "the schedules.",
            "",
            *provenance,
            f"Designs: {design.source}.",
            "",
            f"{n.type('gains')} is one design (one gain set) for {n.base}_step(). The tuned rows",
            f"of gains.json are {n.base}_rows[]: row {M}_ROBUST is the robust design for the",
            f"whole J_L range; rows {M}_FIRST_BIN .. {M}_ROWS - 1 are the binned schedule",
            f"({bins} bins), chosen for a J_L by {n.base}_select_bin(). Between rows, switch",
            f"with {n.base}_switch(): bumpless (see {n.base}.h).",
            f"{n.base}_design() computes a gain set from omega_C, omega_Q and the design load",
            "inertia J_Ln, as srcdob does (eq. (11), section IV, eq. (21)).",
            *(
                [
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


def _gains_source(design: Design, table: GainTable, n: _Names, provenance: list[str]) -> str:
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
                    f"        {_c_string(row.label)},",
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
        *_box([f"{n.base}_gains.c -- the numbers of {design.controller}.", "", *provenance]),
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
        *_design_formulas(design, n),
        "}",
    ]
    schedule = design.schedule
    if schedule is not None:
        (lo_C, hi_C), (lo_Q, hi_Q) = schedule.bounds

        def poly(coefficients: Sequence[float]) -> str:
            parts = []
            for i, c in enumerate(coefficients):
                power = "" if i == 0 else (" * x" if i == 1 else f" * {P}_POW(x, {i})")
                parts.append(f"{n.R(c)}{power}")
            return " + ".join(parts).replace("+ -", "- ")

        out += [
            "",
            f"void {n.base}_schedule({real} J_L, {n.type('gains')} *g)",
            "{",
            f"    const {real} center = {n.R(schedule.center)}; /* sqrt(J_lo*J_hi) [kg*m^2] */",
            f"    const {real} half_span = {n.R(schedule.half_span)}; /* ln(J_hi/J_lo)/2 */",
            f"    const {real} x = half_span > 0 ? {P}_LOG(J_L / center) / half_span : {n.R(0.0)};",
            f"    {real} omega_C = {P}_EXP({poly(schedule.omega_C_coefficients)});",
            f"    {real} omega_Q = {P}_EXP({poly(schedule.omega_Q_coefficients)});",
            f"    omega_C = omega_C < {n.R(lo_C)} ? {n.R(lo_C)} : omega_C; /* the search bounds */",
            f"    omega_C = omega_C > {n.R(hi_C)} ? {n.R(hi_C)} : omega_C;",
            f"    omega_Q = omega_Q < {n.R(lo_Q)} ? {n.R(lo_Q)} : omega_Q;",
            f"    omega_Q = omega_Q > {n.R(hi_Q)} ? {n.R(hi_Q)} : omega_Q;",
            f"    {n.base}_design(omega_C, omega_Q, J_L, g);",
            "}",
        ]
    out.append("")
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------
# one design: the controller


def _controller_files(
    design: Design, table: GainTable, n: _Names, provenance: list[str]
) -> dict[str, str]:
    impl, P, M, real = table.implementation, n.P, n.M, n.real
    program = program_of(design, impl)
    for index in range(1, len(design.rows)):
        other = program_of(design, impl, index)
        if (other.states, other.number_names()) != (program.states, program.number_names()):
            raise InputError(
                f"rows[{index}]", design.rows[index].label, "has other blocks than row 0"
            )
    signals = list(program.signal_equations)
    updates = program.updates
    for eq in updates:
        read = {s for s in eq.signals() if s in program.states}
        if read - {eq.target}:
            raise InputError("program", eq.target, "an update reads another state")
    constants = {"n": f"{P}_GEAR_RATIO", "sample_time": f"{P}_SAMPLE_TIME"}

    def number(prefix: str) -> Callable[[str], str]:
        return lambda name: constants.get(name, f"{prefix}{name}")

    def refs(states: str, sig: str) -> dict[str, str]:
        out = {name: f"in->{name}" for name in program.inputs}
        out |= {name: f"{states}{name}" for name in program.states}
        out |= {eq.target: f"{sig}{eq.target}" for eq in signals}
        return out

    G, S, X, IN, SIG = (n.type(t) for t in ("gains", "state", "states", "inputs", "signals"))
    observer = "z" in program.states
    unit_of = {eq.target: ascii_text(eq.unit) for eq in program.equations}
    header = "\n".join(
        [
            *_box(
                [
                    f"{n.base}.h -- the {design.controller} controller of srcdob, for the drive.",
                    "",
                    *provenance,
                    "",
                    "One sample: T_M = step(state, {r, theta_M, theta_L}) with r the load-angle",
                    "reference theta_L^ref and theta_M, theta_L the sampled motor and load angles",
                    f"[rad]; the torque [N*m] is to be applied as {n.prefix}_study.h describes.",
                    "The equations are srcdob's block description of the digital controller",
                    "(srcdob.digital.controller_program), in its order: velocities by backward",
                    "difference, integrators by forward Euler, Q exact for a held input, the",
                    f"observer in {impl.observer} form; they are the controller that srcdob's",
                    "margins, tables and simulations analyse. No allocation, recursion or global",
                    "state.",
                    "",
                    "init(state, gains): the analysed initial state, everything 0 (at rest at",
                    "  zero angles), the study's torque limit, anti-windup on.",
                    "reset(state, inputs, torque): start at the present samples instead: no",
                    "  velocity or derivative kick at the first step, the SRC integral 0, the",
                    "  disturbance estimate d_hat = torque (observer types) and the first torque",
                    "  equal to torque [N*m] (e.g. the torque holding the joint); set r to the",
                    "  measured load angle to start without motion. A pending switch is dropped.",
                    "switch(state, gains): new gains from the next step on, bumpless: at that",
                    "  step the new gains give the torque the old ones would have given (the",
                    "  limited torque with anti-windup); the angle memory and the SRC integral",
                    "  I_SRC carry over, e_prev is re-expressed in the new weights (no",
                    "  derivative kick), d_hat keeps its value (z = d_hat + w*p) and the",
                    "  integral I_e takes the rest (solved from T' = T_M - d_hat); from the next",
                    "  sample on the new gains act from there.",
                    "Torque limit (state.torque_limit [N*m]; NO_TORQUE_LIMIT for none): step()",
                    "  returns T_M limited to +/-torque_limit. With state.anti_windup = 1 (the",
                    "  default) the observer is fed the limited torque (v = T_M,applied + w*p) and",
                    "  each integrator (I_SRC with input e_I, I_e with input e_SRC or e_M) holds",
                    "  its value while T_M is beyond the limit and its input would push it further",
                    "  (conditional integration; every integrator raises the torque for a",
                    "  positive input). anti_windup = 0: the states ignore the limit (the linear",
                    "  model inside, as srcdob simulate without --anti-windup).",
                    "state.signals holds the signals of the last step (for logging).",
                ]
            ),
            f"#ifndef {M}_H",
            f"#define {M}_H",
            "",
            f'#include "{n.base}_gains.h"',
            "",
            "/* the samples of one step */",
            "typedef struct {",
            f"    {real} r; /* theta_L^ref, the load-angle reference [rad] */",
            f"    {real} theta_M; /* the sampled motor angle [rad] */",
            f"    {real} theta_L; /* the sampled load angle [rad] */",
            f"}} {IN};",
            "",
            "/* the signals of one step, in the order step() computes them */",
            "typedef struct {",
            *[
                f"    {real} {eq.target}; /* [{unit_of[eq.target]}] {ascii_text(eq.source)} */"
                for eq in signals
            ],
            f"}} {SIG};",
            "",
            "/* the controller's memory x[k] (srcdob ControllerProgram.states) */",
            "typedef struct {",
            *[f"    {real} {name}; /* [{unit_of.get(name, 'rad')}] */" for name in program.states],
            f"}} {X};",
            "",
            "typedef struct {",
            f"    {G} gains; /* in use */",
            f"    {G} next; /* taken over at the next step when switch_pending */",
            "    int switch_pending;",
            f"    {real} torque_limit; /* [N*m], {P}_NO_TORQUE_LIMIT for none */",
            "    int anti_windup; /* 1: anti-windup under the torque limit (default) */",
            f"    {X} x;",
            f"    {IN} previous; /* the samples of the last step */",
            f"    {SIG} signals; /* the signals of the last step */",
            f"}} {S};",
            "",
            f"void {n.base}_init({S} *state, const {G} *gains);",
            f"void {n.base}_reset({S} *state, const {IN} *inputs, {real} torque);",
            f"{real} {n.base}_step({S} *state, const {IN} *inputs);",
            f"void {n.base}_switch({S} *state, const {G} *gains);",
            "",
            f"#endif /* {M}_H */",
            "",
        ]
    )
    pr_compute = Printer(program, number("g->"))
    r_compute = refs("x->", "sig->")
    compute = []
    for eq in signals:
        compute.append(f"    {pr_compute.comment(eq)}")
        rhs = pr_compute.expression(eq, r_compute)
        if eq.kind == "limit":
            rhs = f"anti_windup ? limited({rhs}, torque_limit) : {rhs}"
        compute.append(f"    sig->{eq.target} = {rhs};")
    pr_step = Printer(program, number("g->"))
    r_step = refs("s->x.", "sig->")
    steps = []
    for eq in updates:
        steps.append(f"    {pr_step.comment(eq)}")
        rhs = pr_step.expression(eq, r_step)
        if eq.integrates is not None:
            steps += [
                f"    if (!held(s, sig->T_M, sig->{eq.integrates})) {{",
                f"        s->x.{eq.target} = {rhs};",
                "    }",
            ]
        else:
            steps.append(f"    s->x.{eq.target} = {rhs};")
    pr_match = Printer(program, number("g->"))
    r_match = refs("s->x.", "now.")
    match = []
    for kept, solved in program.bumpless:
        match.append("    compute(g, &s->x, in, s->torque_limit, s->anti_windup, &now);")
        if kept == "T_fb":
            target = pr_match.solved(program.equation("T_M"), "T_fb", "torque", r_match)
            match.append(f"    /* the torque continues: T' = T_M - d_hat, {solved} from T' */")
            match.append("    {")
            match.append(f"        const {real} T_fb = {target};")
            r_inner = dict(r_match, T_fb="T_fb")
            expr = pr_match.solved(program.equation(kept), solved, "T_fb", r_inner)
            match.append(f"        s->x.{solved} = {expr};")
            match.append("    }")
        else:
            eq_kept = program.equation(kept)
            expr = pr_match.solved(eq_kept, solved, kept, r_match)  # the argument of match()
            why = ascii_text(eq_kept.text)
            match.append(f"    /* {kept} keeps its value: {solved} from {why} */")
            match.append(f"    s->x.{solved} = {expr};")
    memory = []
    for state, signal in program.memory:
        memory += [
            f"    /* {state}: the previous {signal} re-expressed in the new gains (states 0) */",
            "    compute(&s->next, &zero, &s->previous, s->torque_limit, s->anti_windup, &a);",
            "    compute(&s->gains, &zero, &s->previous, s->torque_limit, s->anti_windup, &b);",
            f"    s->x.{state} = s->x.{state} + (a.{signal} - b.{signal});",
        ]
    prev_inputs = [
        f"    s->x.{name} = in->{name[: -len('_prev')]};"
        for name in program.states
        if name.endswith("_prev") and name[: -len("_prev")] in program.inputs
    ]
    remember = [f"    s->x.{state} = a.{signal};" for state, signal in program.memory]
    zero_states = [f"    x->{name} = {n.R(0.0)};" for name in program.states]
    zero_signals = [f"    sig->{eq.target} = {n.R(0.0)};" for eq in signals]
    d_hat_before = "before.d_hat" if observer else n.R(0.0)
    source = "\n".join(
        [
            *_box(
                [
                    f"{n.base}.c -- the {design.controller} controller (see {n.base}.h).",
                    "",
                    *provenance,
                ]
            ),
            f'#include "{n.base}.h"',
            "",
            f"static {real} limited({real} torque, {real} limit)",
            "{",
            "    return torque > limit ? limit : (torque < -limit ? -limit : torque);",
            "}",
            "",
            "/* conditional integration: hold while the limit acts and the input pushes further */",
            f"static int held(const {S} *s, {real} command, {real} rate)",
            "{",
            "    return s->anti_windup",
            f"        && ((command > s->torque_limit && rate > {n.R(0.0)})",
            f"            || (command < -s->torque_limit && rate < {n.R(0.0)}));",
            "}",
            "",
            f"static void zero_states({X} *x)",
            "{",
            *zero_states,
            "}",
            "",
            f"static void zero_signals({SIG} *sig)",
            "{",
            *zero_signals,
            "}",
            "",
            "/* the signals of one sample, from the gains, the memory x[k] and the samples */",
            f"static void compute(const {G} *g, const {X} *x, const {IN} *in,",
            f"    {real} torque_limit, int anti_windup, {SIG} *sig)",
            "{",
            *compute,
            "}",
            "",
            "/* solve the bumpless states so that, with the gains g, d_hat and the torque at this",
            " * sample take the given values */",
            f"static void match(const {G} *g, {S} *s, const {IN} *in, {real} torque, {real} d_hat)",
            "{",
            f"    {SIG} now;",
            *([] if observer else ["    (void)d_hat; /* no observer */"]),
            *match,
            "}",
            "",
            "/* the bumpless switch to s->next at this sample */",
            f"static void transfer({S} *s, const {IN} *in)",
            "{",
            f"    {SIG} before, a, b;",
            f"    {X} zero;",
            "    zero_states(&zero);",
            "    /* the old gains at this sample: the torque and d_hat to continue */",
            "    compute(&s->gains, &s->x, in, s->torque_limit, s->anti_windup, &before);",
            *memory,
            f"    match(&s->next, s, in, before.T_M_applied, {d_hat_before});",
            "    s->gains = s->next;",
            "    s->switch_pending = 0;",
            "}",
            "",
            f"void {n.base}_init({S} *s, const {G} *gains)",
            "{",
            "    s->gains = *gains;",
            "    s->next = *gains;",
            "    s->switch_pending = 0;",
            f"    s->torque_limit = {P}_TORQUE_LIMIT;",
            "    s->anti_windup = 1;",
            "    zero_states(&s->x);",
            f"    s->previous.r = {n.R(0.0)};",
            f"    s->previous.theta_M = {n.R(0.0)};",
            f"    s->previous.theta_L = {n.R(0.0)};",
            "    zero_signals(&s->signals);",
            "}",
            "",
            f"void {n.base}_reset({S} *s, const {IN} *in, {real} torque)",
            "{",
            f"    {SIG} a;",
            f"    {X} zero;",
            "    zero_states(&zero);",
            "    zero_states(&s->x);",
            "    s->switch_pending = 0;",
            "    s->next = s->gains;",
            *prev_inputs,
            "    s->previous = *in;",
            "    compute(&s->gains, &zero, in, s->torque_limit, s->anti_windup, &a);",
            *remember,
            "    match(&s->gains, s, in, torque, torque);",
            "}",
            "",
            f"void {n.base}_switch({S} *s, const {G} *gains)",
            "{",
            "    s->next = *gains;",
            "    s->switch_pending = 1;",
            "}",
            "",
            f"{real} {n.base}_step({S} *s, const {IN} *in)",
            "{",
            f"    {SIG} *sig = &s->signals;",
            f"    const {G} *g;",
            "    if (s->switch_pending) {",
            "        transfer(s, in);",
            "    }",
            "    g = &s->gains;",
            "    compute(g, &s->x, in, s->torque_limit, s->anti_windup, sig);",
            "    /* the memory at k + 1 (each update reads only its own state) */",
            *steps,
            "    s->previous = *in;",
            "    return limited(sig->T_M, s->torque_limit);",
            "}",
            "",
        ]
    )
    return {f"{n.base}.h": header, f"{n.base}.c": source}


# ---------------------------------------------------------------------------------------------
# the library


@dataclass(frozen=True)
class Library:
    """The generated files (name → text) and what they hold."""

    files: Mapping[str, str]
    designs: tuple[Design, ...]
    prefix: str

    def names(self) -> list[str]:
        return sorted(self.files)


def _provenance(table: GainTable, source: str, digest: str) -> list[str]:
    return [
        f"Generated by srcdob {__version__} (srcdob codegen) from {source}",
        f"(sha256 {digest}), study {_plain(str(table.meta.get('study', '?')))};",
        "regenerate rather than edit.",
    ]


def generate(
    table: GainTable,
    *,
    prefix: str = "srcdob",
    source: str = "gains.json",
    digest: str | None = None,
    extra: Callable[[Library], Mapping[str, str]] | None = None,
) -> Library:
    """The C library of the table's designs (see the module docstring). ``prefix``: the
    identifier in front of every file, type, function and macro; ``source`` and ``digest``
    (the SHA-256 of the gains file; default: of the table's JSON) name where the numbers come
    from in every file's head. ``extra`` adds files computed from the library."""
    from srcdob.optimise.tables import to_json

    if not isinstance(prefix, str) or not _PREFIX.fullmatch(prefix):
        raise InputError(
            "prefix",
            prefix,
            "must be a C identifier: a letter, then letters, digits or '_' (at most 31)",
        )
    if digest is None:
        digest = hashlib.sha256(to_json(table).encode("utf-8")).hexdigest()
    provenance = _provenance(table, source, digest)
    designs = designs_of(table)
    common = _Names(prefix, "")
    files: dict[str, str] = {
        f"{prefix}_real.h": _real_header(common, provenance),
        f"{prefix}_study.h": _study_header(common, table, provenance),
        **_delay_files(common, provenance),
    }
    for design in designs:
        n = _Names(prefix, design.tag)
        files[f"{n.base}_gains.h"] = _gains_header(design, table, n, provenance)
        files[f"{n.base}_gains.c"] = _gains_source(design, table, n, provenance)
        files.update(_controller_files(design, table, n, provenance))
    library = Library(files, designs, prefix)
    if extra is not None:
        files.update(extra(library))
    return Library(dict(sorted(files.items())), designs, prefix)
