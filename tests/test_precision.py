"""Tests of srcdob.precision: binary32 rounding, the single-precision controller, its margins."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from srcdob.controllers import paper_controllers
from srcdob.digital import ControllerParameters, controller_program
from srcdob.margins import margins
from srcdob.params import Implementation, knee_params
from srcdob.precision import program_margins, single, single_of_text, single_precision
from srcdob.reports.codegen.numbers import c_literal
from srcdob.simulate import builtin_scenario, simulate

KNEE = knee_params()
IMPL = Implementation()


def _struct_single(x: float) -> float:
    """The C library's conversion (round to nearest even), as the struct module packs it."""
    return float(struct.unpack("f", struct.pack("f", x))[0])


@settings(max_examples=400, deadline=None)
@given(st.floats(min_value=-3e38, max_value=3e38, allow_nan=False))
def test_single_is_the_binary32_rounding(x: float) -> None:
    assert single(x) == _struct_single(x) == float(np.float32(x))


@pytest.mark.parametrize(
    ("text", "want"),
    [
        ("0.1", 0.10000000149011612),
        ("1.00000005960464477539062500", 1.0),  # the midpoint of 1 and 1 + 2^-23: even
        ("1.00000017881393432617187500", 1.0000002384185791),  # the next midpoint: even up
        ("1.000000059604644775390625001", 1.0000001192092896),  # just above the midpoint
        ("1.4e-45", 1.401298464324817e-45),  # the least subnormal
        ("-2.5", -2.5),
        ("3.5e38", math.inf),
        ("0", 0.0),
    ],
)
def test_single_of_text_rounds_a_decimal_once(text: str, want: float) -> None:
    assert single_of_text(text) == want


@settings(max_examples=300, deadline=None)
@given(st.floats(min_value=1e-30, max_value=1e30))
def test_c_literals_read_back_in_both_types(x: float) -> None:
    text = c_literal(x)
    assert float(text) == x
    assert single_of_text(text) == single(x)


def test_a_double_at_a_float_midpoint_gets_the_digits_it_needs() -> None:
    x = 1.0 + 2.0**-24  # exactly between two floats: rounds to 1.0 (even)
    assert single(x) == 1.0
    assert single_of_text(repr(x)) != 1.0  # the shortest decimal lies just above it
    text = c_literal(x)
    assert float(text) == x
    assert single_of_text(text) == 1.0


@pytest.mark.parametrize("name", ["src+srcdob", "pid+dob"])
def test_the_single_precision_program(name: str) -> None:
    ctrl = paper_controllers(KNEE)[name]
    program = controller_program(ControllerParameters.of(ctrl, IMPL))
    rounded = single_precision(program)
    for number in program.number_names():
        assert rounded.number(number) == float(np.float32(program.number(number)))
    plant = KNEE.with_values(J_L=0.2)
    exact = margins(ctrl, plant, IMPL)
    assert program_margins(program, ctrl, plant, IMPL) == exact
    near = program_margins(rounded, ctrl, plant, IMPL)
    assert near.stable
    for attr in ("Ms", "disk_margin", "phase_margin_deg", "gain_margin_abs_dB"):
        assert getattr(near, attr) == pytest.approx(getattr(exact, attr), rel=1e-5)


def test_a_single_precision_closed_loop_stays_near_the_double_one() -> None:
    ctrl = paper_controllers(KNEE)["src+srcdob"]
    sc = builtin_scenario("load-step", 1e-4, 1.0)
    plant = KNEE.with_values(J_L=0.2)
    double = simulate(ctrl, plant, IMPL, sc)
    single_run = simulate(ctrl, plant, IMPL, sc, single_precision=True)
    assert np.max(np.abs(single_run.theta_L - double.theta_L)) < 1e-6
    assert single_run.peak_error == pytest.approx(double.peak_error, rel=1e-3)
