"""Typeset mathematics for the design report: one small tree, two printers (MathML and typst).

The report shows equations in HTML (MathML, which browsers lay out without any script or font
from elsewhere) and in PDF (typst's math syntax).  Both are printed from one tree of
:data:`Node` values — plain JSON lists, so that the report's data can be saved and the report
rebuilt from it byte for byte:

* ``["i", name]`` an identifier (one letter in italic; several letters upright, as MathML does),
* ``["n", digits]`` a number, ``["o", op]`` an operator, ``["t", text]`` upright text,
* ``["row", [nodes]]``, ``["frac", num, den]``, ``["sub", base, sub]``, ``["sup", base, sup]``,
  ``["subsup", base, sub, sup]``, ``["paren", open, close, node]``, ``["acc", accent, base]``
  (accent ``"dot"``, ``"ddot"`` or ``"hat"``), ``["sp", em]`` a space.

Two sources make trees: :func:`from_sympy`, sympy expressions as the paper prints them
(rational functions as one fraction, polynomials in ``s`` collected in descending powers with
grouped coefficients, a known polynomial such as ``D_M`` by its name), and :func:`from_latex`,
the small LaTeX vocabulary in which :mod:`srcdob.symbolic.errata` transcribes the paper's
printed equations (parsed here, never evaluated; an unknown command is an error).  A long
equation is broken after a ``+`` or ``−`` into aligned lines by :func:`break_lines`.

Nothing here ever evaluates text: user-provided strings never become mathematics.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Mapping, Sequence
from typing import Any

import sympy as sp

__all__ = [
    "GREEK",
    "Node",
    "break_lines",
    "factored",
    "from_latex",
    "from_sympy",
    "identifier",
    "to_mathml",
    "to_typst",
    "width",
]

Node = list[Any]  # a JSON list: ["kind", ...] (module docstring)

GREEK = {
    "alpha": "α", "beta": "β", "gamma": "γ", "delta": "δ", "epsilon": "ε", "zeta": "ζ",
    "eta": "η", "theta": "θ", "lambda": "λ", "mu": "μ", "pi": "π", "rho": "ρ", "sigma": "σ",
    "tau": "τ", "phi": "φ", "omega": "ω", "Delta": "Δ", "Omega": "Ω", "Theta": "Θ",
}  # fmt: skip
_LATEX_SYMBOLS = {
    **GREEK,
    "infty": "∞",
    "ne": "≠",
    "neq": "≠",
    "to": "→",
    "times": "×",
    "cdot": "·",
    "leq": "≤",
    "geq": "≥",
    "approx": "≈",
    "pm": "±",
    "sum": "∑",
}
_OPERATORS = set("+−-=,;:/()[]{}|<>") | {"≠", "→", "×", "·", "≤", "≥", "≈", "±", "∈", "∑"}
_MINUS = "−"


# ---------------------------------------------------------------------------------------------
# building blocks


def identifier(name: str) -> Node:
    """A sympy-style name as a tree: ``J_Mn`` is J with subscript Mn, ``omega_Q`` is ω_Q.

    >>> identifier("omega_Q")
    ['sub', ['i', 'ω'], ['i', 'Q']]
    """
    base, _, sub = name.partition("_")
    node: Node = ["i", GREEK.get(base, base)]
    if sub:
        return ["sub", node, subscript(GREEK.get(sub, sub))]
    return node


def subscript(text: str) -> Node:
    """A subscript: letters in italic one by one (``Mn``, ``LM``), an abbreviation of three
    capitals or more upright (``SRC`` in ``SRCn``).

    >>> subscript("SRCn")
    ['row', [['i', 'SRC'], ['i', 'n']]]
    """
    parts: list[Node] = [["i", part] for part in re.findall(r"[A-Z]{3,}|\d+|.", text)]
    parts = [["n", p[1]] if p[1].isdigit() else p for p in parts]
    return parts[0] if len(parts) == 1 else ["row", parts]


def _row(nodes: Sequence[Node]) -> Node:
    flat: list[Node] = []
    for node in nodes:
        if node[0] == "row":
            flat.extend(node[1])
        else:
            flat.append(node)
    return flat[0] if len(flat) == 1 else ["row", flat]


def _paren(node: Node) -> Node:
    return ["paren", "(", ")", node]


def width(node: Node) -> float:
    """An estimate of the printed width in em-ish units (for line breaking)."""
    kind = node[0]
    if kind in ("i", "n", "t"):
        return 0.6 * len(node[1])
    if kind == "o":
        return 0.6 if node[1] in "(),[]" else 1.2
    if kind == "sp":
        return float(node[1])
    if kind == "row":
        return sum(width(n) for n in node[1])
    if kind == "frac":
        return max(width(node[1]), width(node[2])) * 0.85 + 0.4
    if kind in ("sub", "sup"):
        return width(node[1]) + 0.7 * width(node[2])
    if kind == "subsup":
        return width(node[1]) + 0.7 * max(width(node[2]), width(node[3]))
    if kind == "paren":
        return width(node[3]) + 1.0
    if kind == "acc":
        return width(node[2])
    raise ValueError(f"unknown node {kind!r}")


# ---------------------------------------------------------------------------------------------
# sympy -> tree


@functools.lru_cache(maxsize=256)
def factored(expr: sp.Expr) -> sp.Expr:
    """``factor(cancel(expr))``, remembered (the report asks for the same ones twice)."""
    return sp.factor(sp.cancel(expr))


def _number(value: sp.Expr) -> Node:
    if isinstance(value, sp.Integer):
        return ["n", str(abs(int(value)))]
    if isinstance(value, sp.Rational):
        return ["frac", ["n", str(abs(value.p))], ["n", str(value.q)]]
    if value is sp.oo:
        return ["i", "∞"]
    return ["n", f"{abs(float(value)):.6g}"]


def _is_negative(expr: sp.Expr) -> bool:
    coeff, _ = expr.as_coeff_Mul()
    return bool(coeff.is_number and coeff.is_negative)


class _Printer:
    """sympy expressions in the paper's layout (see :func:`from_sympy`)."""

    def __init__(self, var: sp.Symbol, names: Mapping[str, sp.Expr]) -> None:
        self.var = var
        self.names = {k: sp.expand(v) for k, v in names.items()}

    # a polynomial factor: by name, or collected in descending powers of s
    def polynomial(self, expr: sp.Expr) -> tuple[Node, bool]:
        """``(tree, is_sum)``."""
        expanded = sp.expand(expr)
        for name, value in self.names.items():
            if expanded == value:
                return identifier(name), False
            if expanded == -value:
                return _row([["o", _MINUS], identifier(name)]), True
        if not expanded.has(self.var) or not expanded.is_polynomial(self.var):
            return self.sum(expanded)
        poly = sp.Poly(expanded, self.var)
        terms: list[tuple[bool, Node]] = []
        for (k,), coeff in sorted(poly.terms(), key=lambda t: -t[0][0]):
            grouped = sp.factor(coeff)
            power: Node | None = None
            if k == 1:
                power = identifier(self.var.name)
            elif k > 1:
                power = ["sup", identifier(self.var.name), ["n", str(k)]]
            negative = _is_negative(grouped) and len(sp.Add.make_args(grouped)) == 1
            magnitude = -grouped if negative else grouped
            body, is_sum = self.product(magnitude) if not magnitude.is_Add else self.sum(magnitude)
            if power is None:
                node = _paren(body) if is_sum and len(poly.terms()) > 1 else body
            elif magnitude == 1:
                node = power
            else:
                node = _row([_paren(body) if is_sum else body, ["sp", 0.17], power])
            terms.append((negative, node))
        return self.join(terms), len(terms) > 1

    def join(self, terms: Sequence[tuple[bool, Node]]) -> Node:
        out: list[Node] = []
        for k, (negative, node) in enumerate(terms):
            if negative:
                out.append(["o", _MINUS])
            elif k:
                out.append(["o", "+"])
            out.append(node)
        return _row(out)

    def sum(self, expr: sp.Expr) -> tuple[Node, bool]:
        args = expr.as_ordered_terms() if expr.is_Add else [expr]
        terms = []
        for arg in args:
            negative = _is_negative(arg)
            node, _ = self.product(-arg if negative else arg)
            terms.append((negative, node))
        return self.join(terms), len(terms) > 1

    def product(self, expr: sp.Expr) -> tuple[Node, bool]:
        """A product of powers (a positive term); ``is_sum`` when it is a single sum."""
        if expr.is_Add:
            return self.polynomial(expr)
        coeff, rest = expr.as_coeff_Mul()
        factors: list[Node] = []
        if coeff != 1:
            factors.append(_number(coeff))
        if rest == 1:
            return factors[0] if factors else ["n", "1"], False
        args = rest.args if rest.is_Mul else (rest,)
        only_sum = len(args) == 1 and coeff == 1 and args[0].is_Add
        for arg in args:
            factors.append(self.power(arg, parenthesise=not only_sum))
        out: list[Node] = []
        for k, node in enumerate(factors):
            if k:
                out.append(["sp", 0.17])
            out.append(node)
        return _row(out), only_sum and len(sp.Add.make_args(args[0])) > 1

    def power(self, expr: sp.Expr, parenthesise: bool = True) -> Node:
        if expr.is_Symbol:
            return identifier(expr.name)
        if expr.is_Number or expr is sp.oo:
            return _number(expr)
        if expr.is_Pow and expr.exp.is_Integer and expr.exp > 0:
            base = self.power(expr.base)
            exponent: Node = ["n", str(int(expr.exp))]
            if base[0] == "sub":
                return ["subsup", base[1], base[2], exponent]
            return ["sup", base, exponent]
        if expr.is_Add:
            node, is_sum = self.polynomial(expr)
            return _paren(node) if parenthesise and is_sum else node
        raise ValueError(f"cannot typeset {expr!r}")

    def expression(self, expr: sp.Expr) -> Node:
        if expr is sp.oo:
            return ["i", "∞"]
        num, den = sp.fraction(factored(expr))
        negative = _is_negative(num)
        if negative:
            num = -num
        den_node: Node | None = None
        factors = sp.Mul.make_args(den)
        for name, value in self.names.items():
            # a named polynomial s^m·core whose core is a factor of the denominator: print
            # the rest times the name, with any missing power of s moved to the numerator
            m = min(sp.Poly(value, self.var).monoms())[0]
            core = sp.expand(value / self.var**m)
            match = next((f for f in factors if f.is_Add and sp.expand(f) == core), None)
            if match is None:
                continue
            rest = den / match
            power = min(sp.Poly(rest, self.var).monoms())[0] if rest.has(self.var) else 0
            if power >= m:
                rest = rest / self.var**m
            else:
                rest = rest / self.var**power
                num = num * self.var ** (m - power)
            den_node = identifier(name)
            if rest != 1:
                rest_node = self.factored(rest)
                if rest.is_Add:
                    rest_node = _paren(rest_node)
                den_node = _row([rest_node, ["sp", 0.17], den_node])
            break
        top = self.factored(num)
        if den == 1:
            node = top
        else:
            node = ["frac", top, den_node if den_node is not None else self.factored(den)]
        return _row([["o", _MINUS], node]) if negative else node

    def factored(self, expr: sp.Expr) -> Node:
        """A product of factors; each polynomial factor collected in s (or named)."""
        node, _ = self.product(expr)
        return node


def from_sympy(
    expr: sp.Expr, *, var: str = "s", names: Mapping[str, sp.Expr] | None = None
) -> Node:
    """A sympy expression as the paper prints it.

    A rational function becomes one fraction of factored numerator and denominator; every
    polynomial factor in ``var`` is collected in descending powers of ``var`` with each
    coefficient factored (``(J_M B_L + J_L B_M) s³``); a factor equal to one of ``names``
    (e.g. ``{"D_M": D_M}``) is printed by its name, and a denominator that it divides as the
    quotient times the name (``s D_M``).  A polynomial by itself is collected, not named.
    """
    printer = _Printer(sp.Symbol(var), names or {})
    if expr.has(printer.var) and expr.is_polynomial(printer.var):
        node, _ = _Printer(printer.var, {}).polynomial(expr)
        return node
    return printer.expression(expr)


# ---------------------------------------------------------------------------------------------
# the errata's LaTeX -> tree

_TOKEN = re.compile(r"\\[A-Za-z]+|\\.|[{}^_]|\s+|[0-9]+(?:\.[0-9]+)?|.", re.S)


class _Latex:
    """A recursive-descent reader of the LaTeX subset of :mod:`srcdob.symbolic.errata`."""

    def __init__(self, text: str) -> None:
        self.tokens = _TOKEN.findall(text)  # with the white space, which \\text keeps
        self.pos = 0

    def peek(self) -> str | None:
        while self.pos < len(self.tokens) and self.tokens[self.pos].isspace():
            self.pos += 1
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def take(self) -> str:
        token = self.peek()
        if token is None:
            raise ValueError("unexpected end of the LaTeX text")
        self.pos += 1
        return token

    def group(self) -> Node:
        """``{…}`` or a single atom."""
        if self.peek() == "{":
            self.take()
            nodes = self.sequence(stop="}")
            self.take()
            return _row(nodes) if nodes else ["row", []]
        return self.atom()

    def raw_group(self) -> str:
        """The text of ``{…}`` (for ``\\text`` and ``\\mathrm``), white space kept."""
        if self.take() != "{":
            raise ValueError("expected {")
        depth, parts = 1, list[str]()
        while True:
            if self.pos >= len(self.tokens):
                raise ValueError("unexpected end of the LaTeX text")
            token = self.tokens[self.pos]
            self.pos += 1
            if token == "{":
                depth += 1
            elif token == "}":
                depth -= 1
                if depth == 0:
                    return "".join(parts)
            parts.append(token)

    def atom(self) -> Node:
        token = self.take()
        if token.startswith("\\"):
            return self.command(token[1:])
        if token[0].isdigit():
            return ["n", token]
        if token.isalpha():
            return ["i", token]
        if token == "-":
            return ["o", _MINUS]
        if token in _OPERATORS or token in "'!.":
            return ["o", token]
        raise ValueError(f"unexpected {token!r}")

    def command(self, name: str) -> Node:
        if name in _LATEX_SYMBOLS:
            char = _LATEX_SYMBOLS[name]
            return ["o", char] if char in _OPERATORS else ["i", char]
        if name == "frac":
            return ["frac", self.group(), self.group()]
        if name in ("dot", "ddot", "hat"):
            return ["acc", name, self.group()]
        if name == "text":
            return ["t", self.raw_group()]
        if name == "mathrm":
            text = self.raw_group().replace("\\,", " ")
            return ["t", re.sub(r"\^\{?(\d)\}?", lambda m: "²³"[int(m[1]) - 2], text)]
        if name in (",", " ", "quad"):
            return ["sp", {",": 0.17, " ": 0.33, "quad": 1.0}[name]]
        if name in ("{", "}"):
            return ["o", name]
        if name == "max":
            return ["t", "max"]
        raise ValueError(f"unknown LaTeX command \\{name}")

    def sequence(self, stop: str | None = None) -> list[Node]:
        nodes: list[Node] = []
        while self.peek() is not None and self.peek() != stop:
            base = self.atom() if self.peek() not in ("{",) else self.group()
            sub: Node | None = None
            sup: Node | None = None
            while self.peek() in ("_", "^"):
                if self.take() == "_":
                    sub = _subscript(self.group())
                else:
                    sup = self.group()
            if sub is not None and sup is not None:
                base = ["subsup", base, sub, sup]
            elif sub is not None:
                base = ["sub", base, sub]
            elif sup is not None:
                base = ["sup", base, sup]
            nodes.append(base)
        return nodes


def _subscript(node: Node) -> Node:
    """Subscript letters as :func:`subscript` prints them (``_{Mn}`` like sympy's ``J_Mn``)."""
    if node[0] == "row" and node[1] and all(n[0] == "i" and n[1].isalpha() for n in node[1]):
        return subscript("".join(n[1] for n in node[1]))
    return node


def _as_sympy(nodes: Sequence[Node]) -> sp.Expr | None:
    """A run of monomials (identifiers, numbers, integer powers, + and −) as a sympy
    expression built from the tree (no parsing of text); ``None`` if it is anything else."""
    total: sp.Expr = sp.Integer(0)
    term: sp.Expr = sp.Integer(1)
    sign, empty = 1, True
    for node in nodes:
        kind = node[0]
        if kind == "o" and node[1] in ("+", _MINUS):
            if not empty:
                total += sign * term
            term, sign, empty = sp.Integer(1), (1 if node[1] == "+" else -1), True
            continue
        factor = _factor_sympy(node)
        if factor is None:
            return None
        term, empty = term * factor, False
    if empty:
        return None
    return total + sign * term


def _factor_sympy(node: Node) -> sp.Expr | None:
    kind = node[0]
    if kind == "n":
        return sp.Integer(int(node[1])) if node[1].isdigit() else None
    if kind == "i" and len(node[1]) == 1 and node[1] != "∞":
        name = next((k for k, v in GREEK.items() if v == node[1]), node[1])
        return sp.Symbol(name)
    if kind == "sub" and node[1][0] == "i":
        sub = _plain(node[2])
        if sub is None:
            return None
        base = next((k for k, v in GREEK.items() if v == node[1][1]), node[1][1])
        return sp.Symbol(f"{base}_{sub}")
    if kind in ("sup", "subsup"):
        exponent = node[-1]
        if exponent[0] != "n" or not exponent[1].isdigit():
            return None
        base = _factor_sympy(node[1] if kind == "sup" else ["sub", node[1], node[2]])
        return None if base is None else base ** int(exponent[1])
    return None


def _plain(node: Node) -> str | None:
    """The letters of a subscript tree, or ``None``."""
    if node[0] in ("i", "n"):
        return str(node[1])
    if node[0] == "row":
        parts = [_plain(n) for n in node[1]]
        return None if any(p is None for p in parts) else "".join(p for p in parts if p)
    return None


def _collect(node: Node, names: Mapping[str, sp.Expr], top: bool) -> Node:
    """Long expanded polynomials of the tree (3 terms or more, in s) re-printed collected;
    one equal to a named polynomial printed by its name, unless it is the whole equation."""
    kind = node[0]
    if kind == "row":
        parts = node[1]
        chunks: list[list[Node]] = [[]]
        for part in parts:  # split at "=" so that each side is looked at on its own
            if part[0] == "o" and part[1] in ("=", "→", ","):
                chunks.append([part])
                chunks.append([])
            else:
                chunks[-1].append(part)
        out: list[Node] = []
        for chunk in chunks:
            out.extend(_collect_run(chunk, names, top and len(chunks) == 1))
        return _row(out) if out else node
    if kind == "frac":
        return ["frac", _collect(node[1], names, False), _collect(node[2], names, False)]
    if kind == "paren":
        return ["paren", node[1], node[2], _collect(node[3], names, False)]
    return node


def _collect_run(nodes: list[Node], names: Mapping[str, sp.Expr], whole: bool) -> list[Node]:
    if len(nodes) == 1 and nodes[0][0] in ("o",):
        return nodes
    expr = _as_sympy(nodes) if sum(n[0] == "o" for n in nodes) >= 2 else None
    s = sp.Symbol("s")
    if expr is None or not expr.has(s):
        return [_collect(n, names, False) for n in nodes]
    chosen = {} if whole else names
    tree = _Printer(s, chosen).polynomial(expr)[0]
    return [tree]


def from_latex(text: str, *, names: Mapping[str, sp.Expr] | None = None) -> Node:
    """The errata's LaTeX as a tree: ``\\frac``, sub- and superscripts, ``\\dot``,
    ``\\hat``, ``\\text``, ``\\mathrm``, Greek letters and a few symbols; anything else raises
    :class:`ValueError`.  Expanded polynomials in ``s`` are collected in descending powers, and
    one equal to a polynomial of ``names`` is printed by its name (not when it is the whole
    side of an equation).

    >>> from_latex(r"\\hat d_{SRC} = Q")
    ['row', [['sub', ['acc', 'hat', ['i', 'd']], ['i', 'SRC']], ['o', '='], ['i', 'Q']]]
    """
    reader = _Latex(text)
    nodes = reader.sequence()
    if reader.peek() is not None:
        raise ValueError(f"unbalanced {reader.peek()!r} in {text!r}")
    tree = _row(nodes) if nodes else ["row", []]
    return _collect(tree, names or {}, True)


# ---------------------------------------------------------------------------------------------
# line breaking


def break_lines(node: Node, limit: float) -> list[Node]:
    """A long equation as lines: the first up to and including its first ``=``, the right
    side broken before a ``+`` or ``−`` outside brackets where the width passes ``limit``.
    Lines after the first start with the operator.  A short equation is one line."""
    if width(node) <= limit or node[0] != "row":
        return [node]
    parts = node[1]
    eq = next((k for k, p in enumerate(parts) if p == ["o", "="]), -1)
    head, rest = parts[: eq + 1], parts[eq + 1 :]
    if len(rest) == 1 and rest[0][0] == "row":
        rest = rest[0][1]
    lines: list[list[Node]] = [list(head)]
    used, depth = sum(width(p) for p in head), 0
    for k, part in enumerate(rest):
        if part[0] == "o" and part[1] in "([{":
            depth += 1
        elif part[0] == "o" and part[1] in ")]}":
            depth -= 1
        if (
            depth == 0
            and part[0] == "o"
            and part[1] in ("+", _MINUS)
            and used + _next_term(rest, k) > limit
            and lines[-1]
        ):
            lines.append([])
            used = 2.0  # the indent of a continuation line
        lines[-1].append(part)
        used += width(part)
    return [_row(line) for line in lines if line]


def _next_term(parts: Sequence[Node], start: int) -> float:
    """The width of the term that starts at ``parts[start]`` (to the next top-level + or −)."""
    total, depth = width(parts[start]), 0
    for part in parts[start + 1 :]:
        if part[0] == "o" and part[1] in "([{":
            depth += 1
        elif part[0] == "o" and part[1] in ")]}":
            depth -= 1
        elif depth == 0 and part[0] == "o" and part[1] in ("+", _MINUS):
            break
        total += width(part)
    return total


# ---------------------------------------------------------------------------------------------
# printers


def _esc(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def _mathml(node: Node) -> str:
    kind = node[0]
    if kind == "i":
        name = node[1]
        variant = ' mathvariant="normal"' if len(name) == 1 and not name.isalpha() else ""
        return f"<mi{variant}>{_esc(name)}</mi>"
    if kind == "n":
        return f"<mn>{_esc(node[1])}</mn>"
    if kind == "o":
        stretchy = "" if node[1] in "()[]{}|" else ' stretchy="false"'
        return f"<mo{stretchy}>{_esc(node[1])}</mo>"
    if kind == "t":
        return f"<mtext>{_esc(node[1])}</mtext>"
    if kind == "sp":
        return f'<mspace width="{node[1]:g}em"></mspace>'
    if kind == "row":
        return "<mrow>" + "".join(_mathml(n) for n in node[1]) + "</mrow>"
    if kind == "frac":
        return f"<mfrac>{_mathml(node[1])}{_mathml(node[2])}</mfrac>"
    if kind == "sub":
        return f"<msub>{_mathml(node[1])}{_mathml(node[2])}</msub>"
    if kind == "sup":
        return f"<msup>{_mathml(node[1])}{_mathml(node[2])}</msup>"
    if kind == "subsup":
        return f"<msubsup>{_mathml(node[1])}{_mathml(node[2])}{_mathml(node[3])}</msubsup>"
    if kind == "paren":
        return f"<mrow><mo>{_esc(node[1])}</mo>{_mathml(node[3])}<mo>{_esc(node[2])}</mo></mrow>"
    if kind == "acc":
        mark = {"dot": "˙", "ddot": "¨", "hat": "^"}[node[1]]
        return f'<mover accent="true">{_mathml(node[2])}<mo>{mark}</mo></mover>'
    raise ValueError(f"unknown node {kind!r}")


def _split_at_equals(line: Node) -> tuple[Node, Node] | None:
    """``(left side, "=" and right side)`` of a row with an ``=``."""
    if line[0] != "row":
        return None
    parts = line[1]
    k = next((i for i, p in enumerate(parts) if p == ["o", "="]), None)
    if k is None or k == 0:
        return None
    return _row(parts[:k]), _row(parts[k:])


def to_mathml(node: Node, *, display: bool = False, lines: Sequence[Node] | None = None) -> str:
    """MathML (Core) of the tree; ``lines`` (from :func:`break_lines`) as a table aligned at
    the first line's ``=``, later lines indented after it."""
    attrs = ' display="block"' if display else ""
    if lines is not None and len(lines) > 1:
        split = _split_at_equals(lines[0])
        rows = []
        for k, line in enumerate(lines):
            if k == 0 and split is not None:
                left, right = split
                cells = f'<mtd class="lhs">{_mathml(left)}</mtd><mtd>{_mathml(right)}</mtd>'
            else:
                indent = '<mspace width="2em"></mspace>' if k else ""
                first = '<mtd class="lhs"></mtd>' if split is not None else ""
                cells = f"{first}<mtd>{indent}{_mathml(line)}</mtd>"
            rows.append(f"<mtr>{cells}</mtr>")
        body = '<mtable class="lines">' + "".join(rows) + "</mtable>"
        return f"<math{attrs}>{body}</math>"
    return f"<math{attrs}>{_mathml(node)}</math>"


def _typst_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


_TYPST_OPERATORS = {
    "(": "(",
    ")": ")",
    "[": "[",
    "]": "]",
    "{": "\\{",
    "}": "\\}",
    "/": "\\/",
    "|": "|",
    ",": ",",
    ";": ";",
    ":": ":",
    "=": "=",
    "+": "+",
    _MINUS: "-",
    "-": "-",
    "<": "<",
    ">": ">",
    "'": "'",
    "!": "!",
    ".": ".",
}


def _typst(node: Node) -> str:
    kind = node[0]
    if kind == "i":
        name = node[1]
        if len(name) == 1:
            return name if name.isalpha() or name == "∞" else _typst_string(name)
        return _typst_string(name)
    if kind == "n":
        return str(node[1])
    if kind == "o":
        op = str(node[1])
        return _TYPST_OPERATORS.get(op, op)
    if kind == "t":
        return _typst_string(node[1])
    if kind == "sp":
        return {0.17: "thin", 0.33: "med", 1.0: "quad"}.get(node[1], "thin")
    if kind == "row":
        out, previous = "", ""
        for part in (_typst(n) for n in node[1]):
            # a string and a letter touch: typst spaces "SRC" n, not "SRC"n
            touch = (previous.endswith('"') and part.isalpha() and len(part) == 1) or (
                part.startswith('"') and previous.isalpha() and len(previous) == 1
            )
            out += ("" if not out or touch else " ") + part
            previous = part
        return out
    if kind == "frac":
        return f"frac({_typst(node[1])}, {_typst(node[2])})"
    if kind == "sub":
        return f"{_typst_base(node[1])}_({_typst(node[2])})"
    if kind == "sup":
        return f"{_typst_base(node[1])}^({_typst(node[2])})"
    if kind == "subsup":
        return f"{_typst_base(node[1])}_({_typst(node[2])})^({_typst(node[3])})"
    if kind == "paren":
        opening = _TYPST_OPERATORS.get(node[1], node[1])
        closing = _TYPST_OPERATORS.get(node[2], node[2])
        return f"lr({opening} {_typst(node[3])} {closing})"
    if kind == "acc":
        accent = {"dot": "dot", "ddot": "dot.double", "hat": "hat"}[node[1]]
        return f"{accent}({_typst(node[2])})"
    raise ValueError(f"unknown node {kind!r}")


def _typst_base(node: Node) -> str:
    text = _typst(node)
    atomic = node[0] in ("i", "n", "t", "acc", "paren", "sub") or node == ["o", "∑"]
    return text if atomic else f"({text})"


def to_typst(node: Node, *, display: bool = False, lines: Sequence[Node] | None = None) -> str:
    """typst math of the tree (``$ … $`` for display, ``$…$`` inline); ``lines`` aligned at
    the first line's ``=``, later lines indented after it."""
    if lines is not None and len(lines) > 1:
        split = _split_at_equals(lines[0])
        out = []
        for k, line in enumerate(lines):
            if k == 0 and split is not None:
                out.append(f"{_typst(split[0])} & {_typst(split[1])}")
            else:
                out.append(("& quad " if k else "& ") + _typst(line))
        body = " \\\n  ".join(out)
        return f"$ {body} $"
    text = _typst(node)
    return f"$ {text} $" if display else f"${text}$"
