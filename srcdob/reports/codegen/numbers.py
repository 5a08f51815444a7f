"""Numbers in the generated C: literals that read back exactly in ``double`` and in ``float``.

Every constant of the library is written once, as ``<P>_R(text)``: the decimal ``text`` as a
``double`` literal, or with an ``f`` pasted on as a ``float`` literal. A C compiler rounds a
decimal literal to its type correctly, so ``text`` is chosen such that both roundings are the
ones the Python side uses: the shortest decimal that reads back to the double (``repr``), and,
in the rare case where rounding that decimal to single precision differs from rounding the
double (a double very near the midpoint of two floats), more digits until they agree.
:func:`single` is that single-precision value, computed exactly with rationals.
"""

from __future__ import annotations

import math
from decimal import Decimal
from fractions import Fraction

__all__ = ["c_literal", "single", "single_of_text"]

_MANTISSA = 24  # binary32: 24 significant bits, exponents −126 … 127, subnormals to 2^−149
_MIN_EXP, _MAX_EXP = -126, 127


def single_of_text(text: str) -> float:
    """The binary32 value nearest the decimal ``text`` (ties to even), as a Python float:
    what a C compiler makes of the literal ``textf``."""
    q = Fraction(Decimal(text))
    if q == 0:
        return 0.0
    sign = -1.0 if q < 0 else 1.0
    q = abs(q)
    e = q.numerator.bit_length() - q.denominator.bit_length()
    if Fraction(2) ** e > q:
        e -= 1
    e = max(e, _MIN_EXP)  # subnormals keep the least exponent
    scale = Fraction(2) ** (e - (_MANTISSA - 1))
    m = q / scale
    whole = m.numerator // m.denominator
    rest = m - whole
    if rest > Fraction(1, 2) or (rest == Fraction(1, 2) and whole % 2 == 1):
        whole += 1
    if whole >= 2**_MANTISSA:  # rounded up into the next binade
        whole //= 2
        e += 1
    if e > _MAX_EXP:
        return sign * math.inf
    return sign * math.ldexp(whole, e - (_MANTISSA - 1))


def single(x: float) -> float:
    """The double ``x`` rounded to binary32 (ties to even), as a Python float: its exact
    binary value rounded once (as ``numpy.float32(x)`` and a C cast do)."""
    if not math.isfinite(x) or x == 0:
        return float(x)
    return single_of_text(format(Decimal(float(x)), "f"))


def _decimal(x: float, digits: int | None) -> str:
    text = repr(x) if digits is None else format(x, f".{digits}e")
    if not any(c in text for c in ".eE"):
        text += ".0"
    return text


def c_literal(x: float) -> str:
    """The decimal text of ``x`` for ``<P>_R(...)``: reads back to ``x`` as a double and to
    ``single(x)`` as a float (the magnitude only: a minus sign goes outside the macro)."""
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"not a finite number: {x!r}")
    x = abs(x)
    want = single(x)
    for digits in (None, 20, 30, 40, 60, 800):
        text = _decimal(x, digits)
        if float(text) == x and single_of_text(text) == want:
            return text
    raise ValueError(f"no literal for {x!r}")  # pragma: no cover (800 digits are exact)
