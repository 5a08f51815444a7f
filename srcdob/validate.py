"""Checks of user and file input: one small function per kind of value.

Each function returns the value converted (a ``float``, an ``int``, a pair of floats, a read-only
float array …) or raises :class:`srcdob.errors.InputError` naming the field, the value as it was
given and the reason.  The default reasons are the wording used throughout srcdob ("must be a
number", "must be finite", "must be > 0", "low end exceeds high end" …); a caller whose message
says more (a unit, the formula behind a bound) passes ``reason=``.

Two rules hold everywhere:

* a ``bool`` is never a number (Python treats ``True`` as the integer 1; a user who writes
  ``true`` for an inertia made a mistake), and neither is a string;
* for numbers (:func:`number`, :func:`within`, :func:`positive`, :func:`nonnegative`,
  :func:`interval`), ``reason=`` replaces the message for a value of the right type that is out
  of range or not finite, while the type error keeps "must be a number"; in :func:`integer` it
  replaces every message, since its callers state the whole requirement in one ("must be an
  integer >= 2"); :func:`pair`, :func:`choice` and :func:`boolean` have one message each, which
  ``reason=`` replaces.

A core module: it imports only :mod:`srcdob.errors`, numpy and the standard library.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from typing import Literal, TypeVar

import numpy as np

from srcdob.arrays import FloatArray
from srcdob.errors import InputError

__all__ = [
    "array",
    "boolean",
    "choice",
    "epoch_seconds",
    "integer",
    "interval",
    "nonnegative",
    "number",
    "pair",
    "positive",
    "within",
]

Choice = TypeVar("Choice")

NOT_A_NUMBER = "must be a number"
NOT_FINITE = "must be finite"
_DIMENSIONS = {0: "zero", 1: "one", 2: "two", 3: "three"}


def _real(value: object) -> float | None:
    """``value`` as a float if it is a real number other than a bool (may be inf or nan)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    try:
        return float(value)
    except OverflowError:  # an int beyond the float range
        return -math.inf if value < 0 else math.inf


def _as_float(field: str, value: object) -> float:
    result = _real(value)
    if result is None:
        raise InputError(field, value, NOT_A_NUMBER)
    return result


def _bounded(
    field: str,
    value: object,
    low: float,
    high: float,
    *,
    reason: str | None,
    default: str,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """The shared body of :func:`within`, :func:`positive` and :func:`nonnegative`."""
    result = _as_float(field, value)
    if not math.isfinite(result):
        raise InputError(field, value, reason or NOT_FINITE)
    below = result < low or (low_open and result == low)
    above = result > high or (high_open and result == high)
    if below or above:
        raise InputError(field, value, reason or default)
    return result


def number(
    field: str,
    value: object,
    *,
    allow_inf: bool = False,
    allow_nan: bool = False,
    reason: str | None = None,
) -> float:
    """``value`` as a float: a real number, not a bool nor a string, finite unless allowed.

    numpy scalars are accepted.  ``reason`` replaces "must be finite".

    >>> number("K", 1)
    1.0
    >>> number("worst_Ms", float("inf"), allow_inf=True)
    inf
    >>> number("K", True)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: K = True: must be a number
    >>> number("K", "1.05")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: K = '1.05': must be a number
    >>> number("K", float("nan"))
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: K = nan: must be finite
    """
    result = _as_float(field, value)
    if (math.isnan(result) and not allow_nan) or (math.isinf(result) and not allow_inf):
        raise InputError(field, value, reason or NOT_FINITE)
    return result


def within(
    field: str,
    value: object,
    low: float,
    high: float,
    *,
    low_open: bool = False,
    high_open: bool = False,
    reason: str | None = None,
) -> float:
    """``value`` as a finite float in ``[low, high]`` (an end excluded when ``*_open``).

    The default reason names the interval; ``reason`` replaces it and "must be finite".

    >>> within("mix_weight", 0.25, 0.0, 1.0)
    0.25
    >>> within("worst_disk_margin", 2.5, 0.0, 2.0)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: worst_disk_margin = 2.5: must be in [0, 2]
    >>> within("q_pole", 1.0, 0.0, 1.0, low_open=True, high_open=True)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: q_pole = 1.0: must be in (0, 1)
    """
    opening, closing = "(" if low_open else "[", ")" if high_open else "]"
    text = f"must be in {opening}{low:g}, {high:g}{closing}"
    ends = {"low_open": low_open, "high_open": high_open}
    return _bounded(field, value, low, high, reason=reason, default=text, **ends)


def positive(field: str, value: object, *, reason: str | None = None) -> float:
    """``value`` as a finite float > 0; ``reason`` replaces "must be > 0" and "must be finite".

    >>> positive("J_M", 4e-5)
    4e-05
    >>> positive("J_M", 0)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: J_M = 0: must be > 0
    >>> positive("omega_C", float("inf"), reason="must be > 0 and finite")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: omega_C = inf: must be > 0 and finite
    """
    return _bounded(field, value, 0, math.inf, reason=reason, default="must be > 0", low_open=True)


def nonnegative(field: str, value: object, *, reason: str | None = None) -> float:
    """``value`` as a finite float >= 0; ``reason`` replaces "must be >= 0" and "must be finite".

    >>> nonnegative("B_M", 0)
    0.0
    >>> nonnegative("B_M", -1e-5)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: B_M = -1e-05: must be >= 0
    """
    return _bounded(field, value, 0, math.inf, reason=reason, default="must be >= 0")


def integer(
    field: str,
    value: object,
    *,
    minimum: int | None = None,
    maximum: int | None = None,
    reason: str | None = None,
) -> int:
    """``value`` as an int in ``[minimum, maximum]``; ``reason`` replaces every message.

    A bool is refused, and so is every float, even ``4.0``: TOML reads ``4`` and ``4.0`` as
    different types, and a count written ``4.0`` is a typo worth reporting.  numpy integers are
    accepted.

    >>> integer("bins", 4, minimum=1)
    4
    >>> integer("bins", 4.0)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: bins = 4.0: must be an integer
    >>> integer("bins", 0, minimum=1)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: bins = 0: must be >= 1
    >>> integer("points", True, minimum=2, reason="must be an integer >= 2")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: points = True: must be an integer >= 2
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(field, value, reason or "must be an integer")
    result = int(value)
    if minimum is not None and result < minimum:
        raise InputError(field, value, reason or f"must be >= {minimum}")
    if maximum is not None and result > maximum:
        raise InputError(field, value, reason or f"must be <= {maximum}")
    return result


def pair(
    field: str, value: object, *, reason: str = "must be a range [low, high]"
) -> tuple[float, float]:
    """``value``, a list or tuple of two finite numbers, as two floats (in the given order).

    ``reason`` is the message for anything but a sequence of length two (not a string); each end
    is checked by :func:`number`.  :func:`interval` checks the order.

    >>> pair("uncertainty.J_L", [0.05, 0.3])
    (0.05, 0.3)
    >>> pair("uncertainty.J_L", 0.3)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: uncertainty.J_L = 0.3: must be a range [low, high]
    >>> pair("uncertainty.J_L", [0.05, float("nan")])
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: uncertainty.J_L = nan: must be finite
    """
    if isinstance(value, str | bytes) or not isinstance(value, Sequence) or len(value) != 2:
        raise InputError(field, value, reason)
    return number(field, value[0]), number(field, value[1])


def interval(
    field: str,
    low: object,
    high: object,
    *,
    sign: Literal["any", "positive", "nonnegative"] = "any",
    reason: str | None = None,
    sign_reason: str | None = None,
    shown: object = None,
) -> tuple[float, float]:
    """The range ``[low, high]`` as two finite floats with ``low <= high``.

    ``sign`` asks both ends to be > 0 (``"positive"``) or >= 0 (``"nonnegative"``).  Errors
    show ``shown`` (default ``[low, high]`` as given).  ``reason`` replaces the messages for a
    non-finite end, a wrong sign ("must be > 0", "must be >= 0") and a low end above the high end
    ("low end exceeds high end"); ``sign_reason`` replaces the sign message alone.

    >>> interval("uncertainty.J_L", 0.05, 0.3, sign="positive")
    (0.05, 0.3)
    >>> interval("uncertainty.J_L", 0.3, 0.05)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: uncertainty.J_L = [0.3, 0.05]: low end exceeds high end
    >>> interval("J_L_range", 0.0, 0.3, sign="positive", reason="must satisfy 0 < low <= high")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: J_L_range = [0.0, 0.3]: must satisfy 0 < low <= high
    >>> interval("uncertainty.B_L", -1, 2, sign="nonnegative")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: uncertainty.B_L = [-1, 2]: must be >= 0
    """
    where = [low, high] if shown is None else shown
    lo, hi = _real(low), _real(high)
    if lo is None or hi is None:
        raise InputError(field, where, NOT_A_NUMBER)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(field, where, reason or NOT_FINITE)
    if sign != "any" and (min(lo, hi) < 0 or (sign == "positive" and min(lo, hi) == 0)):
        default = "must be > 0" if sign == "positive" else "must be >= 0"
        raise InputError(field, where, sign_reason or reason or default)
    if lo > hi:
        raise InputError(field, where, reason or "low end exceeds high end")
    return lo, hi


def array(
    field: str,
    value: object,
    *,
    ndim: int | None = None,
    shape: tuple[int, ...] | None = None,
    finite: bool = True,
) -> FloatArray:
    """``value`` copied into a read-only float array, checked for ``ndim``, ``shape``, finiteness.

    The copy is what makes the result safe to keep: the caller's array is neither shared nor
    frozen.  An empty ``value`` takes the wanted ``shape`` when that shape is empty too (``[]``
    for a 0×2 matrix).  Booleans, strings and complex numbers are refused.

    >>> a = array("r", [0.0, 1.0], ndim=1)
    >>> a.tolist(), a.flags.writeable
    ([0.0, 1.0], False)
    >>> array("A", [[1.0, 2.0]], shape=(2, 2))
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: A = (1, 2): must have shape (2, 2)
    >>> array("r", [[0.0]], ndim=1)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: r = (1, 1): must be one-dimensional
    >>> array("r", [0.0, float("inf")])
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: r = 'non-finite entries': must be finite
    """
    given = np.asarray(value)
    if given.dtype.kind not in "iufO":  # bool, str, bytes, complex, datetime …
        raise InputError(field, f"{given.dtype} entries", "must be an array of real numbers")
    try:
        result = np.array(given, dtype=float, copy=True)
    except (TypeError, ValueError):  # an object array holding something that is no number
        raise InputError(field, "non-numeric entries", "must be an array of real numbers") from None
    if shape is not None and result.size == 0 and math.prod(shape) == 0:
        result = result.reshape(shape)
    if ndim is not None and result.ndim != ndim:
        words = _DIMENSIONS.get(ndim, str(ndim))
        raise InputError(field, result.shape, f"must be {words}-dimensional")
    if shape is not None and result.shape != shape:
        raise InputError(field, result.shape, f"must have shape {shape}")
    if finite and not np.all(np.isfinite(result)):
        raise InputError(field, "non-finite entries", NOT_FINITE)
    result.setflags(write=False)
    return result


# SOURCE_DATE_EPOCH as the reproducible-builds convention has it: decimal seconds since
# 1970-01-01 UTC, here up to the last second of the year 9999 (Python's datetime, typst's
# dates and PDF dates all end there)
MAX_EPOCH_SECONDS = 253_402_300_799


def epoch_seconds(field: str, value: str) -> int:
    """``value``, the text of an environment variable such as ``SOURCE_DATE_EPOCH``, as whole
    seconds since 1970-01-01 UTC, from 0 to :data:`MAX_EPOCH_SECONDS` (9999-12-31 23:59:59).

    Surrounding blanks are allowed; signs, fractions, exponents, digit separators and an
    empty value are not (numpy, which scipy loads, reads the same variable with ``int()`` and
    fails on an empty or non-integer one).

    >>> epoch_seconds("SOURCE_DATE_EPOCH", " 1700000000\\n")
    1700000000
    >>> epoch_seconds("SOURCE_DATE_EPOCH", "abc")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: SOURCE_DATE_EPOCH = 'abc': must be whole seconds since \
1970-01-01 UTC (digits only), from 0 to 253402300799; unset it for the current time
    """
    text = value.strip()
    digits = text.isascii() and text.isdigit() and len(text) <= len(str(MAX_EPOCH_SECONDS))
    if not digits or int(text) > MAX_EPOCH_SECONDS:
        raise InputError(
            field,
            value if len(value) <= 40 else value[:40] + "…",
            "must be whole seconds since 1970-01-01 UTC (digits only), from 0 to "
            f"{MAX_EPOCH_SECONDS}; unset it for the current time",
        )
    return int(text)


def choice(
    field: str,
    value: object,
    choices: Sequence[Choice],
    *,
    reason: str = "must be one of {choices}",
) -> Choice:
    """``value`` if it is one of ``choices`` (the matching choice is returned).

    ``{choices}`` in ``reason`` stands for the choices, separated by commas.

    >>> choice("observer", "matched", ("velocity", "matched"))
    'matched'
    >>> choice("observer", "fast", ("velocity", "matched"))
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: observer = 'fast': must be one of velocity, matched
    >>> choice("scenario", "jump", ("load-step", "tracking"), reason="unknown; from {choices}")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: scenario = 'jump': unknown; from load-step, tracking
    >>> choice("solver", "MOSEK", ("CLARABEL", "SCS"), reason="must be CLARABEL or SCS")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: solver = 'MOSEK': must be CLARABEL or SCS
    """
    for option in choices:
        if value == option:
            return option
    raise InputError(field, value, reason.replace("{choices}", ", ".join(map(str, choices))))


def boolean(field: str, value: object, *, reason: str = "must be true or false") -> bool:
    """``value`` if it is a bool (``0`` and ``1`` are not: they are numbers).

    >>> boolean("b_mn_zero", False)
    False
    >>> boolean("b_mn_zero", 0)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: b_mn_zero = 0: must be true or false
    """
    if not isinstance(value, bool):
        raise InputError(field, value, reason)
    return value
