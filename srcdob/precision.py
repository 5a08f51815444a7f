"""The digital controller in single precision, as a ``float`` build of the C library runs it.

A ``float`` build holds every number of the controller rounded to binary32 and computes every
signal in binary32. :func:`single_precision` is the block description with its numbers so
rounded (:attr:`srcdob.digital.ControllerProgram.overrides`); stepped by
:class:`srcdob.runtime.DriveController` with ``real=numpy.float32`` it is, operation for
operation, the ``float`` build (without fused multiply-adds). Two effects follow and are
measured separately:

* **the rounded numbers**: an LTI controller slightly different from the designed one; its
  margins on the true plant are :func:`program_margins` of :func:`single_precision`;
* **the rounded arithmetic**: noise of about one unit in the last place (2⁻²⁴ relative) on
  every signal, angles included (at 100 rad of motor angle, 7.6 µrad); what it does in closed
  loop is what ``simulate(..., single_precision=True)`` shows.
"""

from __future__ import annotations

import math
from dataclasses import replace
from decimal import Decimal
from fractions import Fraction

from srcdob.controllers import Controller
from srcdob.digital import ControllerProgram
from srcdob.errors import InputError
from srcdob.loops import interconnect
from srcdob.margins import Margins, analysis_grid, margins_of_loop
from srcdob.params import Implementation, TwoInertiaParams
from srcdob.plant import StateSpace, sampled_plant

__all__ = ["program_loop", "program_margins", "single", "single_of_text", "single_precision"]

_MANTISSA = 24  # binary32: 24 significant bits, exponents −126 … 127, subnormals to 2^−149
_MIN_EXP, _MAX_EXP = -126, 127


def single_of_text(text: str) -> float:
    """The binary32 value nearest the decimal ``text`` (ties to even), as a Python float —
    what a C compiler makes of the literal ``textf``.

    >>> single_of_text("0.1")
    0.10000000149011612
    """
    q = Fraction(Decimal(text))
    if q == 0:
        return 0.0
    sign = -1.0 if q < 0 else 1.0
    q = abs(q)
    e = q.numerator.bit_length() - q.denominator.bit_length()
    if Fraction(2) ** e > q:
        e -= 1
    e = max(e, _MIN_EXP)  # subnormals keep the least exponent
    m = q / Fraction(2) ** (e - (_MANTISSA - 1))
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
    """The double ``x`` rounded once to binary32 (ties to even), as a Python float (what
    ``numpy.float32(x)`` and a C cast give)."""
    if not math.isfinite(x) or x == 0:
        return float(x)
    return single_of_text(format(Decimal(float(x)), "f"))


def single_precision(program: ControllerProgram) -> ControllerProgram:
    """``program`` with every number rounded to binary32, as a ``float`` build holds them."""
    numbers = {name: single(float(program.number(name))) for name in program.number_names()}
    return replace(program, overrides=numbers)


def program_loop(
    program: ControllerProgram, plant: TwoInertiaParams, impl: Implementation, *, closed: bool
) -> StateSpace:
    """The digital loop of ``program`` around the true ``plant`` (:func:`srcdob.loops.
    interconnect`): closed, or broken at the motor torque (output ``L``)."""
    if not program.digital:
        raise InputError("program", program.parameters.name, "must be a digital controller")
    ctrl = program.state_space(extra_outputs=closed)
    return interconnect(
        sampled_plant(plant, impl.sample_time), ctrl, plant, impl.delay_samples, closed
    )


def program_margins(
    program: ControllerProgram, ctrl: Controller, plant: TwoInertiaParams, impl: Implementation
) -> Margins:
    """The margins of ``program`` on the true ``plant`` as :func:`srcdob.margins.margins`
    takes them (stability by the closed-loop eigenvalues first), on the grid it uses for
    ``ctrl`` (the controller the program was built from)."""
    stable = program_loop(program, plant, impl, closed=True).is_stable()
    loop = program_loop(program, plant, impl, closed=False)
    return margins_of_loop(loop, analysis_grid(ctrl, plant, impl), stable)
