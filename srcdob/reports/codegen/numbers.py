"""Numbers in the generated C: literals that read back exactly in ``double`` and in ``float``.

Every constant of the library is written once, as ``<P>_R(text)``: the decimal ``text`` as a
``double`` literal, or with an ``f`` pasted on as a ``float`` literal. A C compiler rounds a
decimal literal to its type correctly, so ``text`` is chosen such that both roundings are the
ones the Python side uses: the shortest decimal that reads back to the double (``repr``), and,
in the rare case where rounding that decimal to single precision differs from rounding the
double once (a double very near the midpoint of two floats), more digits until they agree.
"""

from __future__ import annotations

import math

from srcdob.precision import single, single_of_text

__all__ = ["c_literal"]


def _decimal(x: float, digits: int | None) -> str:
    text = repr(x) if digits is None else format(x, f".{digits}e")
    if not any(c in text for c in ".eE"):
        text += ".0"
    return text


def c_literal(x: float) -> str:
    """The decimal text of ``|x|`` for ``<P>_R(...)``: it reads back to ``|x|`` as a double
    and to ``single(|x|)`` as a float (a minus sign goes outside the macro).

    >>> c_literal(120.0), c_literal(1e-4)
    ('120.0', '0.0001')
    """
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
