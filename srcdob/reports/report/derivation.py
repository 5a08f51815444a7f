"""Section 3, the derivation as typeset mathematics, the verification table and the errata."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from srcdob.reports.document import Block
from srcdob.reports.maths import Node, break_lines, factored, from_latex, from_sympy, identifier
from srcdob.reports.report import text as t
from srcdob.reports.report.context import Context

if TYPE_CHECKING:
    from srcdob.symbolic.artifacts import Derivation

# the width of a displayed equation in the errata table (em): the table's other columns take
# the rest of the page
ERRATA_LINE = 24.0


def build_derivation(ctx: Context) -> None:
    """Section 3 and its subsections: the shipped display of this derivation when it is the
    one it was made from (:func:`shipped_sections`), else typeset here."""
    d = ctx.r.derivation
    if d is None:
        ctx.section("derivation", "Derivation", [t.p("The derive stage was not run.")])
        return
    sections = shipped_sections(d)
    ctx.sections.extend(sections if sections is not None else derivation_sections(d))


def derivation_sections(d: Derivation) -> list[dict[str, Any]]:
    """The derivation's sections, typeset from its expressions, checks and errata (about a
    second of sympy factoring: the rational functions are printed factored)."""
    import sympy as sp

    sections: list[dict[str, Any]] = []

    def section(ident: str, title: str, blocks: list[Block], level: int = 1) -> None:
        sections.append({"id": ident, "title": title, "level": level, "blocks": blocks})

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
        return t.eq(t.eqn(name, from_sympy(expr)), tag)

    corrected_17 = next(e.derived for e in d.errata if e.equation == "17")
    hat = ["acc", "hat", ["i", "d"]]
    dhat = ["sub", hat, ["i", "SRC"]]

    def ratio(num: Node, den: str) -> Node:
        return ["frac", num, identifier(den)]

    blocks: list[Block] = [
        t.p(
            "Exact derivation (sympy, polynomial arithmetic on cleared denominators), "
            "printed with the paper's equation numbers; polynomials in s are collected in "
            "descending powers with grouped coefficients. Equations of motion:"
        ),
        t.eq(
            from_latex(
                r"J_M \ddot\theta_M + B_M \dot\theta_M = T_M - d_M - K(\theta_M - n\theta_L)"
            )
        ),
        t.eq(from_latex(r"J_L \ddot\theta_L + B_L \dot\theta_L = n K(\theta_M - n\theta_L) - d_L")),
    ]
    tf = [
        ("P_MM", "1", "θ_M/T_M"),
        ("P_LM", "2", "θ_L/T_M"),
        ("P_ML", "3", "θ_M/d_L, sign of a torque on the load"),
        ("P_LL", "4", "θ_L/d_L, same sign"),
    ]
    sub: list[Block] = [
        t.p("The plant's transfer functions, with the common denominator D_M (5):"),
    ]
    for name, tag, _what in tf:
        sub.append(t.eq(t.eqn(name, rhs(name)), f"({tag})"))
    sub.append(poly("D_M", D_M, "(5)"))
    sub.append(
        t.p("Undamped (B_M = B_L = 0) anti-resonance and resonance, the zeros and poles of P_MM:")
    )
    for name in ("a", "r"):
        square = ["subsup", ["i", "ω"], ["i", name], ["n", "2"]]
        sub.append(t.eq(t.eqn(square, rhs(f"omega_{name}_squared"))))
    blocks_plant = sub
    src: list[Block] = [
        t.p(
            "The SRC error e_SRC = (α + β/s) e_M + (γ + δ/s) e_L (12) makes the apparent "
            "plant P_SRC = P_MM (α + β/s) + P_LM (γ + δ/s) (13); the unique parameters for "
            "which the nominal apparent plant is a double integrator (10) are (11):"
        ),
        t.eq(
            [
                "row",
                [
                    t.eqn("alpha", rhs("alpha")),
                    ["o", ","],
                    ["sp", 1.0],
                    t.eqn("beta", rhs("beta")),
                    ["o", ","],
                    ["sp", 1.0],
                    t.eqn("gamma", rhs("gamma")),
                    ["o", ","],
                    ["sp", 1.0],
                    t.eqn("delta", rhs("delta")),
                ],
            ],
            "(11)",
        ),
        t.eq(t.eqn("P_SRCn", rhs("P_SRCn")), "(10)"),
        t.p("On the true plant (parameters J_M … K, design values J_Mn … B_Ln):"),
        t.eq(t.eqn("P_SRC", rhs("P_SRC")), "(13)"),
        poly("N_SRC", N_SRC),
        t.p(
            "SRC cancels the resonance from its apparent plant; it does not damp it: the "
            "closed-loop characteristic polynomial with exact nominal values is "
            "(D_Mn/s)(s³ + k_d s² + k_p s + k_i)(s + ω_Q), so the plant's own resonance "
            "poles stay closed-loop poles. The PID places three roots at −ω_C (section IV):"
        ),
        t.eq(
            [
                "row",
                [
                    t.eqn("k_d", rhs("kd")),
                    ["o", ","],
                    ["sp", 1.0],
                    t.eqn("k_p", rhs("kp")),
                    ["o", ","],
                    ["sp", 1.0],
                    t.eqn("k_i", rhs("ki")),
                ],
            ],
            "(IV)",
        ),
        t.p("with J = 1 for SRC (P_SRCn = 1/s²) and J = J_Mn + J_Ln/n² for PID+DOB."),
    ]
    Q_node = from_latex(r"Q = \frac{\omega_Q}{s+\omega_Q}")
    dob: list[Block] = [
        t.p(
            "The SRCDOB (16) with the Q filter (21) estimates the disturbance from the SRC "
            "momentum:"
        ),
        t.eq(from_latex(r"\hat d_{SRC} = Q(T_M - s\dot\theta_{SRC})"), "(16)"),
        t.eq(Q_node, "(21)"),
        t.p("Without modelling error it sees exactly the disturbances, filtered by Q (19):"),
        t.eq(
            t.eqn(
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
        t.p(
            "With modelling errors ΔP_XY = P_XY − P_XYn (18) the estimate is the corrected "
            "(17) (erratum (17)):"
        ),
        t.eq(from_latex(corrected_17), "(17)"),
        t.p("that is, input by input, with the polynomials N given below:"),
        t.eq(t.eqn(ratio(dhat, "T_M"), rhs("dhat_SRC/T_M"))),
        t.eq(t.eqn(ratio(dhat, "d_M"), rhs("dhat_SRC/d_M"))),
        t.eq(t.eqn(ratio(dhat, "d_L"), rhs("dhat_SRC/d_L"))),
        poly("N_Δ", N_T),
        poly("N_L", N_L),
        t.p("With T_M = T′ + d̂_SRC the SRCDOB nominalises the plant seen by C_FB (20):"),
        t.eq(
            t.eqn(
                ["frac", ["sub", ["acc", "dot", ["i", "θ"]], ["i", "SRC"]], ["i", "T′"]],
                rhs("thetadot_SRC/T_M'"),
            ),
            "(20)",
        ),
        poly("D_20", D_20),
        t.p(
            "which tends to 1/s (the nominal P_SRCn·s) as Q → 1. The final-value theorem on "
            "the true plant gives the steady load-angle error after a load step:"
        ),
        t.table(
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
        [str(k), ", ".join(c.equations), "yes" if c.holds else "NO", c.claim]
        for k, c in enumerate(d.checks, start=1)
    ]
    verification = [
        t.p(
            "Each identity is proven by polynomial arithmetic on cleared denominators (no "
            "simplification heuristics, no sampling):"
        ),
        t.table(
            "checks",
            [
                f"The verification table: {sum(c.holds for c in d.checks)} of {len(d.checks)} "
                "checks hold."
            ],
            ["", "eq.", "holds", "claim"],
            checks,
            "rlcl",
            size="small",
        ),
    ]
    errata_rows = [[e.equation, e.status, e.note] for e in d.errata]
    errata: list[Block] = [
        t.table(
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
        printed = break_lines(from_latex(e.printed, collect=False), ERRATA_LINE)
        # D_M itself is printed out, not by its name
        own = {} if e.derived.startswith("D_M") else names
        derived = break_lines(from_latex(e.derived, names=own), ERRATA_LINE)
        kind = "corrected" if e.derived_kind == "corrected" else "what differs"
        forms.append([f"({e.equation})", e.status, "printed", [{"dm": printed}]])
        forms.append(["", "", kind, [{"dm": derived}]])
    errata.append(
        t.table(
            "errata-forms",
            [
                "The equations and statements that do not hold as printed: as the paper "
                "prints them, and the corrected (derived) form — or, where there is nothing to "
                "correct, what differs; D_M is the denominator (5)."
            ],
            ["where", "status", "form", ""],
            forms,
            "lllc",
        )
    )
    section("derivation", "Derivation", blocks)
    section("transfer-functions", "The plant's transfer functions", blocks_plant, 2)
    section("src-plant", "The SRC plant", src, 2)
    section("srcdob", "The SRCDOB estimate", dob, 2)
    section("verification", "Verification", verification, 2)
    section("errata", "Errata of the paper", errata, 2)
    return sections


# The derivation is symbolic: the same for every study (its checks and errata are of the
# paper), so its display, a second of sympy factoring, ships typeset in this file, with the
# digest of what it was made from; a derivation with another digest (other symbolic code, other
# printers, another sympy) is typeset afresh. :func:`regenerate` rewrites the file;
# tests/test_report.py checks that it is current.
SHIPPED = Path(__file__).parents[2] / "data" / "derivation_report.json"
_PRINTERS = ("reports/report/derivation.py", "reports/report/text.py", "reports/maths")


def derivation_digest(d: Derivation) -> str:
    """SHA-256 of the derivation (expressions, checks, errata), the code that prints it and
    the sympy version."""
    import sympy as sp

    root = Path(__file__).parents[2]
    sources = []
    for name in _PRINTERS:
        path = root / name
        files = sorted(path.glob("*.py")) if path.is_dir() else [path]
        sources += [f.read_text(encoding="utf-8") for f in files]
    payload = {
        "expressions": [(e.name, sp.srepr(e.expr)) for e in d.expressions],
        "checks": [c.as_dict() for c in d.checks],
        "errata": [e.as_dict() | {"kind": e.derived_kind} for e in d.errata],
        "printers": [hashlib.sha256(text.encode()).hexdigest() for text in sources],
        "sympy": sp.__version__,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def shipped_sections(d: Derivation) -> list[dict[str, Any]] | None:
    """The shipped display of ``d`` (``None`` when the file is missing or made from another
    derivation)."""
    try:
        shipped = json.loads(SHIPPED.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(shipped, dict) or shipped.get("digest") != derivation_digest(d):
        return None
    sections = shipped.get("sections")
    return sections if isinstance(sections, list) else None


def write_shipped(d: Derivation, path: Path = SHIPPED) -> None:
    """Typeset ``d`` and write its display with its digest (``SHIPPED``)."""
    data = {"digest": derivation_digest(d), "sections": derivation_sections(d)}
    path.write_text(json.dumps(data, ensure_ascii=False, sort_keys=True) + "\n", encoding="utf-8")


def regenerate() -> Path:
    """Rewrite the shipped display from the default study's derivation (after a change to the
    symbolic code or the printers): ``python -c "import srcdob.reports.report.derivation as d;
    d.regenerate()"``."""
    from srcdob.params import default_study
    from srcdob.pipeline import derive_study

    write_shipped(derive_study(default_study()))
    return SHIPPED
