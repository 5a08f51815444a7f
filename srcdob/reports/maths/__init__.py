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

from srcdob.reports.maths.from_latex import from_latex
from srcdob.reports.maths.from_sympy import factored, from_sympy
from srcdob.reports.maths.nodes import GREEK, Node, identifier, subscript, width
from srcdob.reports.maths.printers import break_lines, to_mathml, to_typst

__all__ = [
    "GREEK",
    "Node",
    "break_lines",
    "factored",
    "from_latex",
    "from_sympy",
    "identifier",
    "subscript",
    "to_mathml",
    "to_typst",
    "width",
]
