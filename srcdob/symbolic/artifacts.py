"""Derivation artifacts: the derived expressions, checks and errata as LaTeX, Markdown and JSON.

The texts are pure functions of the derivation (and of the study's nominal values for the
numeric section), so a rerun is byte-identical.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial

import sympy as sp

from srcdob.symbolic.checks import Check, corrected_srcdob_estimate, run_checks
from srcdob.symbolic.errata import Erratum
from srcdob.symbolic.errata import errata as find_errata
from srcdob.symbolic.model import NOMINAL, derive_plant
from srcdob.symbolic.placement import pid_multiple_root_gains
from srcdob.symbolic.src import (
    closed_loop,
    design_parameters,
    final_value,
    q_filter,
    resonance_frequencies,
    src_plant,
    srcdob_estimate,
    srcdob_nominalised_plant,
)

__all__ = ["Derivation", "DerivedExpression", "derivation", "to_json", "to_latex", "to_markdown"]


@dataclass(frozen=True)
class DerivedExpression:
    """One derived result: a name, the paper's equation number(s), a sentence, the expression."""

    name: str
    equations: tuple[str, ...]
    description: str
    expr: sp.Expr

    def latex(self) -> str:
        return str(sp.latex(self.expr))


@dataclass(frozen=True)
class Derivation:
    expressions: tuple[DerivedExpression, ...]
    checks: tuple[Check, ...]
    errata: tuple[Erratum, ...]
    study: dict[str, float]


def _expressions() -> list[DerivedExpression]:
    true, nominal = derive_plant(), derive_plant(nominal=True)
    params, Q = design_parameters(), q_filter()
    out = [
        DerivedExpression(name, (eq,), f"{name} from the equations of motion", tf.cancelled())
        for (name, tf), eq in zip(true.items(), ("1", "2", "3", "4"), strict=True)
    ]
    out.append(
        DerivedExpression(
            "D_M", ("5",), "common denominator (characteristic polynomial)", true.D_M.as_expr()
        )
    )
    for key, value in resonance_frequencies().items():
        out.append(DerivedExpression(key, ("1", "5"), "undamped, from P_MM", value))
    for key in ("alpha", "beta", "gamma", "delta"):
        out.append(
            DerivedExpression(key, ("11",), "SRC parameter", getattr(params, key).cancelled())
        )
    out.append(
        DerivedExpression(
            "P_SRCn",
            ("9", "10"),
            "nominal SRC plant with (11)",
            src_plant(nominal, params).cancelled(),
        )
    )
    out.append(
        DerivedExpression(
            "P_SRC",
            ("13",),
            "SRC plant on the true plant with (11)",
            src_plant(true, params).cancelled(),
        )
    )
    estimate = srcdob_estimate(nominal, params, Q)
    for key, value in estimate.items():
        out.append(
            DerivedExpression(
                f"dhat_SRC/{key} (nominal)",
                ("19",),
                "SRCDOB estimate without modelling error",
                value.cancelled(),
            )
        )
    corrected = corrected_srcdob_estimate(true, params, Q)
    for key, value in corrected.items():
        out.append(
            DerivedExpression(
                f"dhat_SRC/{key}",
                ("17",),
                "SRCDOB estimate with modelling errors (corrected (17))",
                value.factored_expr(),
            )
        )
    out.append(
        DerivedExpression(
            "thetadot_SRC/T_M'",
            ("20",),
            "plant nominalised by the SRCDOB",
            srcdob_nominalised_plant(true, params, Q).cancelled(),
        )
    )
    for b_mn_zero in (True, False):
        loop = closed_loop("src", true, design_parameters(b_mn_zero))
        value = final_value(loop.tf("e_L", "d_L"))
        label = "B_Mn = 0" if b_mn_zero else "B_Mn != 0"
        out.append(
            DerivedExpression(
                f"e_L(inf)/d_L, SRC+SRCDOB, {label}",
                ("III-C",),
                "final load-angle error per unit load step",
                sp.oo if value is None else value.cancelled(),
            )
        )
    pid_loop = closed_loop("pid", true, None)
    value = final_value(pid_loop.tf("e_L", "d_L"))
    out.append(
        DerivedExpression(
            "e_L(inf)/d_L, PID+DOB",
            ("V-B",),
            "final load-angle error per unit load step",
            sp.oo if value is None else value.cancelled(),
        )
    )
    for key, value in pid_multiple_root_gains().items():
        out.append(
            DerivedExpression(
                key, ("IV",), "PID gain, three roots at -omega_C for 1/(J s^2)", value
            )
        )
    return out


def derivation(
    plant: dict[str, float] | None = None,
    *,
    checks: Sequence[Check] | None = None,
    errata: Sequence[Erratum] | None = None,
) -> Derivation:
    """Everything ``srcdob derive`` writes; ``plant`` (nominal SI values) adds the numbers,
    evaluated by the compiled formulas of :func:`srcdob.symbolic.compile.compiled_scalars`.
    ``checks`` and ``errata``, when given, are results of :func:`run_checks` and
    :func:`srcdob.symbolic.errata.errata` already computed (they are not run again)."""
    study: dict[str, float] = {}
    if plant is not None:
        from srcdob.symbolic.compile import compiled_scalars

        scalars = compiled_scalars()
        # the true-plant names and the nominal ones (J_Mn, …, K_n) both at the study's values
        values = {**plant, **{NOMINAL[k]: v for k, v in plant.items() if k in NOMINAL}}
        for key in ("omega_a_squared", "omega_r_squared"):
            c = scalars[key]
            omega = math.sqrt(float(c(**{p: values[p] for p in c.params})))
            name = key.replace("_squared", "")
            study[f"{name}_rad_s"] = omega
            study[f"{name.replace('omega', 'f')}_Hz"] = omega / (2 * math.pi)
        for key in ("alpha", "beta", "gamma", "delta"):
            c = scalars[key]
            study[key if key != "beta" else "beta (B_Mn design)"] = float(
                c(**{p: values[p] for p in c.params})
            )
        study["beta (B_Mn = 0 design, the default)"] = 0.0
    return Derivation(
        tuple(_expressions()),
        tuple(checks if checks is not None else run_checks()),
        tuple(errata if errata is not None else find_errata()),
        study,
    )


def to_json(d: Derivation) -> dict[str, object]:
    return {
        "expressions": [
            {
                "name": e.name,
                "equations": list(e.equations),
                "description": e.description,
                "sympy": sp.sstr(e.expr, order="lex"),
                "latex": e.latex(),
            }
            for e in d.expressions
        ],
        "checks": [c.as_dict() for c in d.checks],
        "errata": [e.as_dict() for e in d.errata],
        "study": d.study,
    }


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|")


def to_markdown(d: Derivation) -> str:
    lines = ["# srcdob derivation", "", "## Derived expressions", ""]
    for e in d.expressions:
        lines += [
            f"**{e.name}** (eq. {', '.join(e.equations)}): {e.description}",
            "",
            f"$$ {e.latex()} $$",
            "",
        ]
    lines += ["## Checks", "", "| id | equations | holds | claim |", "|---|---|---|---|"]
    for c in d.checks:
        lines.append(
            f"| {c.id} | {', '.join(c.equations)} | {'yes' if c.holds else 'NO'} | "
            f"{_md_escape(c.claim)} |"
        )
    lines += ["", "## Errata", "", "| equation | status | note |", "|---|---|---|"]
    for er in d.errata:
        lines.append(f"| {er.equation} | {er.status} | {_md_escape(er.note)} |")
    lines += ["", "### Printed and derived forms", ""]
    for er in d.errata:
        if er.status != "holds":
            lines += [
                f"**({er.equation})** printed:",
                "",
                f"$$ {er.printed} $$",
                "",
                "derived:",
                "",
                f"$$ {er.derived} $$",
                "",
            ]
    if d.study:
        lines += ["## The study's numbers", "", "| quantity | value |", "|---|---|"]
        lines += [f"| {k} | {v:.6g} |" for k, v in sorted(d.study.items())]
    return "\n".join(lines) + "\n"


# the Unicode of the notes and claims, as LaTeX (so that plain pdflatex compiles the file)
_TEX_UNICODE = {
    "θ": r"\theta", "ω": r"\omega", "α": r"\alpha", "β": r"\beta", "γ": r"\gamma",
    "δ": r"\delta", "ζ": r"\zeta", "π": r"\pi", "λ": r"\lambda", "Δ": r"\Delta",
    "²": r"^2", "³": r"^3", "−": r"-", "·": r"\cdot", "×": r"\times", "≠": r"\neq",
    "≤": r"\leq", "≥": r"\geq", "≈": r"\approx", "→": r"\to", "∞": r"\infty",
    "±": r"\pm", "∈": r"\in", "—": "---", "–": "--", "…": r"\ldots",
}  # fmt: skip
_TEX_ACCENTS = {"\u0307": "dot", "\u0302": "hat"}  # combining dot and hat: θ̇, d̂


def _accented(command: str, match: re.Match[str]) -> str:
    return rf"\ensuremath{{\{command}{{{_TEX_UNICODE.get(match[1], match[1])}}}}}"


def _tex_text(text: str) -> str:
    for char, repl in (
        ("\\", r"\textbackslash{}"),
        ("&", r"\&"),
        ("%", r"\%"),
        ("_", r"\_"),
        ("#", r"\#"),
        ("$", r"\$"),
        ("{", r"\{"),
        ("}", r"\}"),
    ):
        text = text.replace(char, repl)
    for accent, command in _TEX_ACCENTS.items():  # before the letters they sit on
        text = re.sub(f"(.){accent}", partial(_accented, command), text)
    for char, repl in _TEX_UNICODE.items():
        if repl.startswith("-") or repl in ("", r"\ldots"):
            text = text.replace(char, repl)
        else:
            text = text.replace(char, rf"\ensuremath{{{repl}}}")
    return text


def to_latex(d: Derivation) -> str:
    lines = [
        r"\documentclass{article}",
        r"\usepackage{amsmath,amssymb,booktabs,longtable,breqn}",
        r"\usepackage[margin=2cm]{geometry}",
        r"\allowdisplaybreaks",
        r"\begin{document}",
        r"\section*{srcdob derivation}",
        r"\subsection*{Derived expressions}",
    ]
    for e in d.expressions:
        lines += [
            rf"\paragraph{{{_tex_text(e.name)} (eq.~{', '.join(e.equations)})}}",
            _tex_text(e.description),
            r"\begin{dmath*}",  # breqn breaks the long expressions across lines
            e.latex(),
            r"\end{dmath*}",
        ]
    lines += [
        r"\subsection*{Checks}",
        r"\begin{longtable}{p{4cm}p{1.6cm}lp{8cm}}",
        r"\toprule",
        r"check & equations & holds & claim \\",
        r"\midrule",
    ]
    for c in d.checks:
        lines.append(
            rf"{_tex_text(c.id)} & {_tex_text(', '.join(c.equations))} & "
            rf"{'yes' if c.holds else 'NO'} & {_tex_text(c.claim)} \\"
        )
    lines += [r"\bottomrule", r"\end{longtable}"]
    lines += [
        r"\subsection*{Errata}",
        r"\begin{longtable}{llp{10cm}}",
        r"\toprule",
        r"equation & status & note \\",
        r"\midrule",
    ]
    for er in d.errata:
        lines.append(rf"{_tex_text(er.equation)} & {er.status} & {_tex_text(er.note)} \\")
    lines += [r"\bottomrule", r"\end{longtable}", r"\subsection*{Printed and derived forms}"]
    for er in d.errata:
        if er.status != "holds":
            lines += [
                rf"\paragraph{{({_tex_text(er.equation)}) printed:}}",
                rf"\begin{{dmath*}}{{}}{er.printed}\end{{dmath*}}",  # {{}}: not breqn's [options]
                "derived:",
                rf"\begin{{dmath*}}{{}}{er.derived}\end{{dmath*}}",
            ]
    lines.append(r"\end{document}")
    return "\n".join(lines) + "\n"
