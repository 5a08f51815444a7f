"""The tree of :data:`Node` values (see :mod:`srcdob.reports.maths`) and its building blocks:
identifiers, subscripts, rows, parentheses and the width a printed node takes."""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

__all__ = [
    "GREEK",
    "LATEX_SYMBOLS",
    "MINUS",
    "OPERATORS",
    "Node",
    "identifier",
    "paren",
    "row",
    "subscript",
    "width",
]

Node = list[Any]  # a JSON list: ["kind", ...] (module docstring)

GREEK = {
    "alpha": "α", "beta": "β", "gamma": "γ", "delta": "δ", "epsilon": "ε", "zeta": "ζ",
    "eta": "η", "theta": "θ", "lambda": "λ", "mu": "μ", "pi": "π", "rho": "ρ", "sigma": "σ",
    "tau": "τ", "phi": "φ", "omega": "ω", "Delta": "Δ", "Omega": "Ω", "Theta": "Θ",
}  # fmt: skip
LATEX_SYMBOLS = {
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
OPERATORS = set("+−-=,;:/()[]{}|<>") | {"≠", "→", "×", "·", "≤", "≥", "≈", "±", "∈", "∑"}
MINUS = "−"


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


def row(nodes: Sequence[Node]) -> Node:
    flat: list[Node] = []
    for node in nodes:
        if node[0] == "row":
            flat.extend(node[1])
        else:
            flat.append(node)
    return flat[0] if len(flat) == 1 else ["row", flat]


def paren(node: Node) -> Node:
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
