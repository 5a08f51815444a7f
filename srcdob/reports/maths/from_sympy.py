"""Sympy expressions as trees, as the paper prints them: rational functions as one fraction,
polynomials in ``s`` collected in descending powers with grouped coefficients, a known
polynomial by its name."""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence

import sympy as sp

from srcdob.reports.maths.nodes import MINUS, Node, identifier, paren, row

# ---------------------------------------------------------------------------------------------
# sympy -> tree


@functools.lru_cache(maxsize=256)
def factored(expr: sp.Expr) -> sp.Expr:
    """``factor(cancel(expr))``, remembered (the report asks for the same ones twice).

    sympy's multivariate factoring (Wang's algorithm) draws its evaluation points from
    ``sympy.core.random.rng``, seeded afresh in every process: an unlucky draw can take many
    minutes. The draw is made from a fixed seed here (the generator's state is restored
    after), so that the time, like the result, is the same on every run."""
    return seeded_factor(sp.cancel(expr))


_FACTOR_SEED = 0


def seeded_factor(expr: sp.Expr) -> sp.Expr:
    """``sp.factor(expr)`` with sympy's generator seeded by :data:`_FACTOR_SEED` (its state
    restored after): see :func:`factored`."""
    from sympy.core import random as sympy_random

    state = sympy_random.rng.getstate()
    sympy_random.rng.seed(_FACTOR_SEED)
    try:
        return sp.factor(expr)
    finally:
        sympy_random.rng.setstate(state)


def number_node(value: sp.Expr) -> Node:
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


class Printer:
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
                return row([["o", MINUS], identifier(name)]), True
        if not expanded.has(self.var) or not expanded.is_polynomial(self.var):
            return self.sum(expanded)
        poly = sp.Poly(expanded, self.var)
        terms: list[tuple[bool, Node]] = []
        for (k,), coeff in sorted(poly.terms(), key=lambda t: -t[0][0]):
            grouped = seeded_factor(coeff)
            power: Node | None = None
            if k == 1:
                power = identifier(self.var.name)
            elif k > 1:
                power = ["sup", identifier(self.var.name), ["n", str(k)]]
            negative = _is_negative(grouped) and len(sp.Add.make_args(grouped)) == 1
            magnitude = -grouped if negative else grouped
            body, is_sum = self.product(magnitude) if not magnitude.is_Add else self.sum(magnitude)
            if power is None:
                node = paren(body) if is_sum and len(poly.terms()) > 1 else body
            elif magnitude == 1:
                node = power
            else:
                node = row([paren(body) if is_sum else body, ["sp", 0.17], power])
            terms.append((negative, node))
        return self.join(terms), len(terms) > 1

    def join(self, terms: Sequence[tuple[bool, Node]]) -> Node:
        out: list[Node] = []
        for k, (negative, node) in enumerate(terms):
            if negative:
                out.append(["o", MINUS])
            elif k:
                out.append(["o", "+"])
            out.append(node)
        return row(out)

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
            factors.append(number_node(coeff))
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
        return row(out), only_sum and len(sp.Add.make_args(args[0])) > 1

    def power(self, expr: sp.Expr, parenthesise: bool = True) -> Node:
        if expr.is_Symbol:
            return identifier(expr.name)
        if expr.is_Number or expr is sp.oo:
            return number_node(expr)
        if expr.is_Pow and expr.exp.is_Integer and expr.exp > 0:
            base = self.power(expr.base)
            exponent: Node = ["n", str(int(expr.exp))]
            if base[0] == "sub":
                return ["subsup", base[1], base[2], exponent]
            return ["sup", base, exponent]
        if expr.is_Add:
            node, is_sum = self.polynomial(expr)
            return paren(node) if parenthesise and is_sum else node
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
                    rest_node = paren(rest_node)
                den_node = row([rest_node, ["sp", 0.17], den_node])
            break
        top = self.factored(num)
        if den == 1:
            node = top
        else:
            node = ["frac", top, den_node if den_node is not None else self.factored(den)]
        return row([["o", MINUS], node]) if negative else node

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
    printer = Printer(sp.Symbol(var), names or {})
    if expr.has(printer.var) and expr.is_polynomial(printer.var):
        node, _ = Printer(printer.var, {}).polynomial(expr)
        return node
    return printer.expression(expr)
