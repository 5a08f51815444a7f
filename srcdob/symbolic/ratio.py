"""Exact rational functions as an expanded numerator over a *factored* denominator.

Every derivation of srcdob is a chain of +, −, ×, ÷ on transfer functions.  Letting sympy cancel
after each step costs a multivariate gcd each time; here nothing is ever cancelled.  A
denominator is kept as a product of named polynomial factors (``D_M``, ``s``, ``s + ω_Q``, …), so
a common denominator is the factor-wise maximum — no gcd at all — and an identity ``A = B``
holds exactly when the numerator of ``A − B`` is the zero polynomial.

>>> s, K = ring_gens("s", "K")
>>> x = Ratio.of(s) / Ratio.of(s + K)
>>> (x + Ratio.of(K) / Ratio.of(s + K)).equals(1)
True
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from typing import Any, Union

import sympy as sp
from sympy.polys.domains import QQ
from sympy.polys.rings import PolyElement, PolyRing, ring

__all__ = ["GENERATORS", "Ratio", "poly_ring", "ring_gens"]

# every symbol the derivations use, in one polynomial ring over ℚ (built once)
GENERATORS = (
    "s",
    "J_M",
    "B_M",
    "J_L",
    "B_L",
    "K",
    "n",  # true plant
    "J_Mn",
    "B_Mn",
    "J_Ln",
    "B_Ln",
    "K_n",  # nominal values (design)
    "alpha",
    "beta",
    "gamma",
    "delta",  # SRC parameters (eq. 11), when left free
    "omega_Q",
    "omega_C",
    "k_p",
    "k_i",
    "k_d",  # Q filter (21) and a PID C_FB
    "C_FB",  # an arbitrary feedback controller
    "c",  # a free gain (P_SRCn = c/s², erratum III-A)
)


@cache
def poly_ring() -> PolyRing:
    """The ring ℚ[s, J_M, …] of :data:`GENERATORS`."""
    R, *_ = ring(",".join(GENERATORS), QQ)
    return R


def ring_gens(*names: str) -> tuple[PolyElement, ...]:
    R = poly_ring()
    return tuple(R.gens[GENERATORS.index(name)] for name in names)


def _key(poly: PolyElement) -> tuple[Any, ...]:
    return tuple(sorted(poly.items()))


Operand = Union["Ratio", PolyElement, int]


@dataclass(frozen=True, eq=False)
class Ratio:
    """``numer / Π factor^power`` with ``numer`` expanded and the denominator factored."""

    numer: PolyElement
    factors: tuple[tuple[tuple[Any, ...], PolyElement, int], ...] = ()

    @classmethod
    def of(cls, value: Operand) -> Ratio:
        if isinstance(value, Ratio):
            return value
        return cls(poly_ring()(value))

    # -- the denominator --------------------------------------------------------------------
    def _powers(self) -> dict[tuple[Any, ...], tuple[PolyElement, int]]:
        return {key: (poly, power) for key, poly, power in self.factors}

    @staticmethod
    def _pack(powers: dict[tuple[Any, ...], tuple[PolyElement, int]]) -> tuple[Any, ...]:
        return tuple(sorted((k, p, m) for k, (p, m) in powers.items() if m > 0))

    @property
    def denom(self) -> PolyElement:
        value = poly_ring().one
        for _, poly, power in self.factors:
            value = value * poly**power
        return value

    def _scaled_to(self, target: dict[tuple[Any, ...], tuple[PolyElement, int]]) -> PolyElement:
        mine = self._powers()
        value = self.numer
        for key, (poly, power) in target.items():
            extra = power - mine.get(key, (poly, 0))[1]
            if extra:
                value = value * poly**extra
        return value

    # -- arithmetic ---------------------------------------------------------------------------
    def __add__(self, other: Operand) -> Ratio:
        other = Ratio.of(other)
        if self.factors == other.factors:
            return Ratio(self.numer + other.numer, self.factors)
        target = self._powers()
        for key, (poly, power) in other._powers().items():
            if power > target.get(key, (poly, 0))[1]:
                target[key] = (poly, power)
        numer = self._scaled_to(target) + other._scaled_to(target)
        return Ratio(numer, self._pack(target))

    __radd__ = __add__

    def __neg__(self) -> Ratio:
        return Ratio(-self.numer, self.factors)

    def __sub__(self, other: Operand) -> Ratio:
        return self + (-Ratio.of(other))

    def __rsub__(self, other: Operand) -> Ratio:
        return Ratio.of(other) - self

    def __mul__(self, other: Operand) -> Ratio:
        other = Ratio.of(other)
        powers = self._powers()
        for key, (poly, power) in other._powers().items():
            powers[key] = (poly, powers.get(key, (poly, 0))[1] + power)
        return Ratio(self.numer * other.numer, self._pack(powers))

    __rmul__ = __mul__

    def inverse(self) -> Ratio:
        if self.numer == 0:
            raise ZeroDivisionError("inverse of zero")
        unit = poly_ring().one
        numer = unit
        for _, poly, power in self.factors:
            numer = numer * poly**power
        coeff = self.numer.LC if self.numer.is_ground else None
        if coeff is not None:  # a constant: keep it in the numerator
            return Ratio(numer * (1 / coeff) if coeff != 1 else numer)
        return Ratio(numer, ((_key(self.numer), self.numer, 1),))

    def __truediv__(self, other: Operand) -> Ratio:
        return self * Ratio.of(other).inverse()

    def __rtruediv__(self, other: Operand) -> Ratio:
        return Ratio.of(other) * self.inverse()

    def __pow__(self, power: int) -> Ratio:
        if power < 0:
            return self.inverse() ** (-power)
        result = Ratio.of(1)
        for _ in range(power):
            result = result * self
        return result

    # -- questions ----------------------------------------------------------------------------
    def is_zero(self) -> bool:
        return bool(self.numer == 0)

    def equals(self, other: Operand) -> bool:
        """Exact identity: the numerator of the difference is the zero polynomial."""
        return (self - Ratio.of(other)).is_zero()

    def free_names(self) -> set[str]:
        names = GENERATORS
        used: set[str] = set()
        for poly in (self.numer, *(p for _, p, _ in self.factors)):
            for monom in poly.monoms():
                used.update(names[i] for i, e in enumerate(monom) if e)
        return used

    def cancelled(self) -> sp.Expr:
        """The reduced rational function as a sympy expression (one gcd, for output only)."""
        numer, denom = self.numer.cancel(self.denom)
        return sp.Mul(numer.as_expr(), sp.Pow(denom.as_expr(), -1), evaluate=True)

    def factored_expr(self) -> sp.Expr:
        """Numerator over the product of the named factors, without cancelling."""
        denom = sp.Mul(*(poly.as_expr() ** power for _, poly, power in self.factors))
        return self.numer.as_expr() / denom
