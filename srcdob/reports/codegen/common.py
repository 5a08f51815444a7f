"""What every generated file shares: names, comments, literals, and the common headers.

``P_real.h`` (the number type, ``double`` or ``float`` from one source), ``P_study.h`` (the
study: sample time, delay, gear ratio, nominal plant, torque limit) and ``P_delay.h/.c`` (an
optional delay line with the analysed computation delay); the gain-set fields and their units.
"""

from __future__ import annotations

import re
import textwrap
from collections.abc import Sequence
from dataclasses import dataclass

from srcdob.digital import (
    CONSTANT_NUMBERS,
    ControllerParameters,
    ControllerProgram,
    controller_program,
)
from srcdob.optimise.tables import GainTable
from srcdob.params import Implementation
from srcdob.reports import escape
from srcdob.reports.codegen.cprint import WIDTH, ascii_text
from srcdob.reports.codegen.designs import Design
from srcdob.reports.codegen.numbers import c_literal

__all__ = [
    "GAIN_FIELDS",
    "PREFIX",
    "Names",
    "box",
    "c_string",
    "delay_files",
    "field",
    "plain",
    "program_of",
    "prototype",
    "real_header",
    "row_numbers",
    "study_header",
]

PREFIX = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,30}")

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
class Names:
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


# a user's text in a C string literal or comment: the one escaping of srcdob.reports.escape
c_string = escape.c_string
plain = escape.c_comment


def _paragraphs(lines: Sequence[str]) -> list[tuple[str, bool]]:
    """Lines as paragraphs ``(text, hanging)``: an empty line ends one; a line indented by
    two spaces continues the one before as a hanging item; an unindented line continues an
    unindented paragraph and starts a new one after a hanging item."""
    out: list[tuple[str, bool]] = []
    open_ = False
    for line in lines:
        if not line.strip():
            out.append(("", False))
            open_ = False
        elif line.startswith("  ") and open_:
            text, _ = out[-1]
            out[-1] = (f"{text} {line.strip()}", True)
        elif open_ and not out[-1][1]:
            out[-1] = (f"{out[-1][0]} {line}", False)
        else:
            out.append((line, False))
            open_ = True
    return out


def box(lines: Sequence[str]) -> list[str]:
    """A block comment of ASCII text: the lines reflowed as paragraphs (:func:`_paragraphs`)
    to the width, hanging items indented by two spaces."""
    body: list[str] = []
    for text, hanging in _paragraphs([ascii_text(line) for line in lines]):
        if not text:
            body.append("")
            continue
        body += textwrap.wrap(
            text,
            WIDTH - 3,
            subsequent_indent="  " if hanging else "",
            break_on_hyphens=False,
            break_long_words=False,
        )
    return ["/* " + body[0], *[(" * " + line).rstrip() for line in body[1:]], " */"]


def prototype(head: str, params: Sequence[str], tail: str = "") -> list[str]:
    """``head(params)tail`` on one line, or its parameters packed onto continuation lines."""
    line = f"{head}({', '.join(params)}){tail}"
    if len(line) <= WIDTH:
        return [line]
    lines, current = [], f"{head}("
    for index, param in enumerate(params):
        piece = param + (", " if index + 1 < len(params) else f"){tail}")
        if len(current) + len(piece.rstrip()) > WIDTH and current.strip() not in ("", f"{head}("):
            lines.append(current.rstrip())
            current = "    "
        current += piece
    lines.append(current.rstrip())
    return lines


def field(declaration: str, doc: str, indent: str = "    ") -> list[str]:
    """``declaration; /* doc */``, the comment on the line above when too long."""
    line = f"{indent}{declaration}; /* {doc} */"
    if len(line) <= WIDTH:
        return [line]
    above = f"{indent}/* {ascii_text(doc)} */"
    if len(above) <= WIDTH:
        return [above, f"{indent}{declaration};"]
    return [*[indent + part for part in box([doc])], f"{indent}{declaration};"]


# ---------------------------------------------------------------------------------------------
# the common files


def real_header(n: Names, provenance: list[str]) -> str:
    P = n.P
    lines = box(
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


def study_header(n: Names, table: GainTable, provenance: list[str]) -> str:
    P, impl, plant = n.P, table.implementation, table.plant
    lo, hi = table.uncertainty.get("J_L", (plant.J_L, plant.J_L))
    limit = f"{P}_NO_TORQUE_LIMIT" if impl.torque_limit is None else n.R(impl.torque_limit)
    observer = int(impl.observer == "matched")
    lines = box(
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
    body = []
    for name, value, doc in defs:
        line = f"#define {name} {value}"
        if doc and len(f"{line} /* {doc} */") <= WIDTH:
            body.append(f"{line} /* {doc} */")
        else:
            body += [f"/* {doc} */"] * bool(doc) + [line]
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


def delay_files(n: Names, provenance: list[str]) -> dict[str, str]:
    P, real, d = n.P, n.real, f"{n.prefix}_delay"
    header = "\n".join(
        [
            *box(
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
            *box([f"{d}.c -- the delay line of {d}.h.", "", *provenance]),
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
