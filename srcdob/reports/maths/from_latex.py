"""The small LaTeX vocabulary of :mod:`srcdob.symbolic.errata` as trees: parsed, never
evaluated; an unknown command is an error."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

import sympy as sp

from srcdob.reports.maths.from_sympy import Printer
from srcdob.reports.maths.nodes import GREEK, LATEX_SYMBOLS, MINUS, OPERATORS, Node, row, subscript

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
            return row(nodes) if nodes else ["row", []]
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
            return ["o", MINUS]
        if token in OPERATORS or token in "'!.":
            return ["o", token]
        raise ValueError(f"unexpected {token!r}")

    def command(self, name: str) -> Node:
        if name in LATEX_SYMBOLS:
            char = LATEX_SYMBOLS[name]
            return ["o", char] if char in OPERATORS else ["i", char]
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
        if kind == "o" and node[1] in ("+", MINUS):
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
        return row(out) if out else node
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
    tree = Printer(s, chosen).polynomial(expr)[0]
    return [tree]


def from_latex(
    text: str, *, names: Mapping[str, sp.Expr] | None = None, collect: bool = True
) -> Node:
    """The errata's LaTeX as a tree: ``\\frac``, sub- and superscripts, ``\\dot``,
    ``\\hat``, ``\\text``, ``\\mathrm``, Greek letters and a few symbols; anything else raises
    :class:`ValueError`.  Expanded polynomials in ``s`` are collected in descending powers, and
    one equal to a polynomial of ``names`` is printed by its name (not when it is the whole
    side of an equation); ``collect=False`` prints the text as it is written (the paper's
    printed forms).

    >>> from_latex(r"\\hat d_{SRC} = Q")
    ['row', [['sub', ['acc', 'hat', ['i', 'd']], ['i', 'SRC']], ['o', '='], ['i', 'Q']]]
    """
    reader = _Latex(text)
    nodes = reader.sequence()
    if reader.peek() is not None:
        raise ValueError(f"unbalanced {reader.peek()!r} in {text!r}")
    tree = row(nodes) if nodes else ["row", []]
    return _collect(tree, names or {}, True) if collect else tree
