"""The controller program printed as C: one statement per equation, in the program's order.

Every statement does the arithmetic of :meth:`srcdob.digital.Equation.evaluate` in the same
order (a sum of terms left to right, then the divisor), and every solved state the arithmetic
of :func:`srcdob.runtime.solve_for`, so that a ``double`` build computes what
:class:`srcdob.runtime.DriveController` computes, bit for bit, on an IEEE 754 machine that does
not contract ``a*b + c`` into fused multiply-adds (the C99 default of GCC and Clang in
``-std=c99`` mode, ``-ffp-contract=off``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

from srcdob.digital import ControllerProgram, Equation

__all__ = ["WIDTH", "Printer", "ascii_text", "statement"]

_ASCII = {
    "±": "+/-",
    "²": "^2",
    "·": "*",
    "\u0302": "_hat",
    "\u0307": "_dot",
    "α": "alpha",
    "β": "beta",
    "γ": "gamma",
    "δ": "delta",
    "θ": "theta",
    "ω": "omega",
    "−": "-",
    "≈": "~",
    "→": "->",
}


def ascii_text(text: str) -> str:
    """``text`` for a C comment: the project's Greek and maths signs written out in ASCII."""
    out = "".join(_ASCII.get(ch, ch) for ch in text)
    bad = sorted({ch for ch in out if ord(ch) > 126 or (ord(ch) < 32 and ch != "\n")})
    if bad:
        raise ValueError(f"no ASCII form for {bad!r} in {text!r}")
    return out.replace("*/", "* /")


@dataclass(frozen=True)
class Printer:
    """C expressions of one program: ``number`` maps a number's name to its C text (a gains
    field or a constant macro); ``refs`` maps a signal, state or input name to its C text."""

    program: ControllerProgram
    number: Callable[[str], str]

    def _term_sum(
        self, eq: Equation, ref: Mapping[str, str], skip: str | None = None
    ) -> str | None:
        text: str | None = None
        for term in eq.terms:
            if term.signal == skip:
                continue
            x = ref[term.signal]
            if term.coefficient is not None:
                x = f"{self.number(term.coefficient)} * {x}"
            if text is None:
                text = f"-({x})" if term.negative else x
            else:
                text = f"{text} - {x}" if term.negative else f"{text} + {x}"
        return text

    def expression(self, eq: Equation, ref: Mapping[str, str]) -> str:
        """The right-hand side of ``eq`` (as :meth:`Equation.evaluate`)."""
        text = self._term_sum(eq, ref)
        if text is None:
            raise ValueError(f"equation {eq.target} has no terms")
        if eq.scale is not None:
            text = f"{self.number(eq.scale)} * ({text})"
        if eq.divisor is not None:
            text = f"({text}) / {self.number(eq.divisor)}"
        return text

    def solved(self, eq: Equation, unknown: str, target: str, ref: Mapping[str, str]) -> str:
        """The value of the term ``unknown`` that makes ``eq`` equal ``target`` (as
        :func:`srcdob.runtime.solve_for`)."""
        if eq.scale is not None or eq.divisor is not None:
            raise ValueError(f"equation {eq.target} is not a plain sum")
        (term,) = (t for t in eq.terms if t.signal == unknown)
        rest = self._term_sum(eq, ref, skip=unknown)
        if rest is None:
            gap = f"-({target})" if term.negative else target
        else:
            gap = f"({rest}) - {target}" if term.negative else f"{target} - ({rest})"
        if term.coefficient is None:
            return gap
        return f"({gap}) / {self.number(term.coefficient)}"

    def comment(self, eq: Equation, indent: str = "    ") -> list[str]:
        """``/* text: source [unit] */`` in ASCII, on two lines when long."""
        text, rest = ascii_text(eq.text), f"{ascii_text(eq.source)} [{ascii_text(eq.unit)}]"
        one = f"{indent}/* {text}: {rest} */"
        if len(one) <= WIDTH:
            return [one]
        return [f"{indent}/* {text}:", f"{indent} * {rest} */"]


WIDTH = 100  # the generated lines' width where a break is possible


def statement(target: str, rhs: str, indent: str = "    ") -> list[str]:
    """``target = rhs;`` broken before a top-level ``+`` or ``-`` when longer than WIDTH."""
    line = f"{indent}{target} = {rhs};"
    if len(line) <= WIDTH:
        return [line]
    pieces, depth, start = [], 0, 0
    for i, ch in enumerate(rhs):
        depth += (ch == "(") - (ch == ")")
        if depth == 0 and rhs[i : i + 3] in (" + ", " - ") and i > start:
            pieces.append(rhs[start:i])
            start = i + 1
    pieces.append(rhs[start:])
    lines = [f"{indent}{target} = {pieces[0]}"]
    lines += [f"{indent}    {piece}" for piece in pieces[1:]]
    lines[-1] += ";"
    return lines
