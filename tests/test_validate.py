"""srcdob.validate: what each check accepts, returns and refuses, and with which message."""

from __future__ import annotations

import math
from collections.abc import Callable
from fractions import Fraction
from functools import partial
from typing import Any, Literal

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from srcdob import validate
from srcdob.errors import InputError

NAN, INF = math.nan, math.inf
Sign = Literal["any", "positive", "nonnegative"]


def _refused(check: Callable[[], object]) -> InputError:
    with pytest.raises(InputError) as err:
        check()
    return err.value


# --- number ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "expected"),
    [(1, 1.0), (-2.5, -2.5), (0, 0.0), (np.float32(0.5), 0.5), (np.int64(3), 3.0)],
)
def test_number_accepts_real_numbers_as_float(value: object, expected: float) -> None:
    result = validate.number("x", value)
    assert result == expected
    assert type(result) is float


@pytest.mark.parametrize(
    ("value", "problem"),
    [
        (True, "must be a number"),
        (False, "must be a number"),
        (np.bool_(True), "must be a number"),
        ("1.0", "must be a number"),
        (None, "must be a number"),
        ([1.0], "must be a number"),
        (1 + 0j, "must be a number"),
        (NAN, "must be finite"),
        (INF, "must be finite"),
        (-INF, "must be finite"),
        (10**400, "must be finite"),  # beyond the float range
    ],
)
def test_number_refuses(value: object, problem: str) -> None:
    err = _refused(lambda: validate.number("plant.K", value))
    assert (err.field, err.problem) == ("plant.K", problem)
    assert err.value is value  # the value as given, not as converted


def test_number_allow_inf_and_nan_separately() -> None:
    assert validate.number("x", -INF, allow_inf=True) == -INF
    assert math.isnan(validate.number("x", NAN, allow_nan=True))
    assert _refused(lambda: validate.number("x", NAN, allow_inf=True)).problem == "must be finite"
    assert _refused(lambda: validate.number("x", INF, allow_nan=True)).problem == "must be finite"
    # allowing inf does not make a bool or a string a number
    assert _refused(lambda: validate.number("x", True, allow_inf=True)).problem == (
        "must be a number"
    )


def test_number_reason_replaces_the_finite_message_only() -> None:
    why = "must be finite for a stable row"
    assert _refused(lambda: validate.number("worst_Ms", INF, reason=why)).problem == why
    assert _refused(lambda: validate.number("worst_Ms", "x", reason=why)).problem == (
        "must be a number"
    )


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_number_returns_every_finite_float_unchanged(x: float) -> None:
    assert validate.number("x", x) == x


# --- positive, nonnegative, within ----------------------------------------------------------


def test_positive_and_nonnegative_accept() -> None:
    assert validate.positive("J_M", 4e-5) == 4e-5
    assert validate.positive("n", 120) == 120.0
    assert validate.positive("J_L", Fraction(1, 10)) == 0.1
    assert validate.nonnegative("B_M", 0) == 0.0
    assert validate.nonnegative("B_M", 1e-5) == 1e-5


@pytest.mark.parametrize(
    ("check", "value", "problem"),
    [
        (validate.positive, 0, "must be > 0"),
        (validate.positive, 0.0, "must be > 0"),
        (validate.positive, -1e-9, "must be > 0"),
        (validate.positive, NAN, "must be finite"),
        (validate.positive, INF, "must be finite"),
        (validate.positive, True, "must be a number"),
        (validate.positive, "1", "must be a number"),
        (validate.nonnegative, -1e-5, "must be >= 0"),
        (validate.nonnegative, -INF, "must be finite"),
        (validate.nonnegative, NAN, "must be finite"),
        (validate.nonnegative, False, "must be a number"),
    ],
)
def test_positive_and_nonnegative_refuse(
    check: Callable[[str, object], float], value: object, problem: str
) -> None:
    err = _refused(lambda: check("B_M", value))
    assert (err.field, err.problem) == ("B_M", problem)
    assert err.value is value


@pytest.mark.parametrize("value", [0, -1.0, INF, NAN])
def test_positive_reason_covers_sign_and_finiteness_not_type(value: float) -> None:
    why = "must be > 0 and finite"
    assert _refused(lambda: validate.positive("omega_C", value, reason=why)).problem == why
    assert _refused(lambda: validate.positive("omega_C", None, reason=why)).problem == (
        "must be a number"
    )


def test_within_closed_and_open_ends() -> None:
    assert validate.within("mix_weight", 0, 0.0, 1.0) == 0.0
    assert validate.within("mix_weight", 1, 0.0, 1.0) == 1.0
    assert validate.within("q_pole", 0.5, 0.0, 1.0, low_open=True, high_open=True) == 0.5
    for value in (0.0, 1.5):
        err = _refused(partial(validate.within, "q", value, 0.0, 1.0, low_open=True))
        assert err.problem == "must be in (0, 1]"
    err = _refused(lambda: validate.within("q", 1.0, 0.0, 1.0, high_open=True))
    assert err.problem == "must be in [0, 1)"
    err = _refused(lambda: validate.within("q", -0.1, 0.0, 2.0))
    assert (err.value, err.problem) == (-0.1, "must be in [0, 2]")


def test_within_messages() -> None:
    why = "must be a weight in [0, 1]"
    assert _refused(lambda: validate.within("w", 2, 0, 1, reason=why)).problem == why
    assert _refused(lambda: validate.within("w", NAN, 0, 1, reason=why)).problem == why
    assert _refused(lambda: validate.within("w", NAN, 0, 1)).problem == "must be finite"
    assert _refused(lambda: validate.within("w", True, 0, 1, reason=why)).problem == (
        "must be a number"
    )


# --- integer --------------------------------------------------------------------------------


def test_integer_accepts() -> None:
    assert validate.integer("bins", 4) == 4
    assert validate.integer("bins", 1, minimum=1, maximum=1) == 1
    result = validate.integer("delay_samples", np.int64(2), minimum=0)
    assert (result, type(result)) == (2, int)


@pytest.mark.parametrize(
    ("value", "problem"),
    [
        (True, "must be an integer"),
        (False, "must be an integer"),
        (1.5, "must be an integer"),  # non-integral
        (4.0, "must be an integer"),  # integral, still a float: a typo in a TOML count
        (NAN, "must be an integer"),
        ("4", "must be an integer"),
        (None, "must be an integer"),
        (0, "must be >= 1"),
        (-3, "must be >= 1"),
        (11, "must be <= 10"),
    ],
)
def test_integer_refuses(value: object, problem: str) -> None:
    err = _refused(lambda: validate.integer("bins", value, minimum=1, maximum=10))
    assert (err.field, err.problem) == ("bins", problem)


@pytest.mark.parametrize("value", [True, 2.0, 1])
def test_integer_reason_replaces_every_message(value: object) -> None:
    why = "must be an integer >= 2"
    err = _refused(lambda: validate.integer("points", value, minimum=2, reason=why))
    assert (err.value, err.problem) == (value, why)


# --- pair and interval ----------------------------------------------------------------------


def test_pair_accepts_two_numbers() -> None:
    assert validate.pair("u", [1, 2]) == (1.0, 2.0)
    assert validate.pair("u", (0.3, 0.05)) == (0.3, 0.05)  # the order is interval's business


@pytest.mark.parametrize(
    ("value", "shown", "problem"),
    [
        (0.3, 0.3, "must be a range [low, high]"),
        ([0.1], [0.1], "must be a range [low, high]"),
        ([0.1, 0.2, 0.3], [0.1, 0.2, 0.3], "must be a range [low, high]"),
        ("ab", "ab", "must be a range [low, high]"),
        (b"ab", b"ab", "must be a range [low, high]"),
        ({"lo": 1, "hi": 2}, {"lo": 1, "hi": 2}, "must be a range [low, high]"),
        ([0.1, NAN], NAN, "must be finite"),
        ([-INF, 1.0], -INF, "must be finite"),
        ([True, 1], True, "must be a number"),
        (["a", 1], "a", "must be a number"),
    ],
)
def test_pair_refuses(value: object, shown: object, problem: str) -> None:
    err = _refused(lambda: validate.pair("uncertainty.J_L", value))
    assert err.field == "uncertainty.J_L"
    assert err.problem == problem
    assert err.value is shown or err.value == shown


def test_pair_reason() -> None:
    why = "must be a range [low, high] in rad/s"
    assert _refused(lambda: validate.pair("b", 5, reason=why)).problem == why


def test_interval_accepts() -> None:
    assert validate.interval("u", 0.05, 0.3) == (0.05, 0.3)
    assert validate.interval("u", 1, 1, sign="positive") == (1.0, 1.0)
    assert validate.interval("u", 0, 2, sign="nonnegative") == (0.0, 2.0)
    assert validate.interval("u", -2, -1) == (-2.0, -1.0)


@pytest.mark.parametrize(
    ("low", "high", "sign", "problem"),
    [
        (0.3, 0.05, "any", "low end exceeds high end"),  # inverted
        (0.0, 0.3, "positive", "must be > 0"),
        (0.1, 0.0, "positive", "must be > 0"),  # a sign error is reported before the order
        (-1, 2, "nonnegative", "must be >= 0"),
        (0.1, INF, "any", "must be finite"),
        (NAN, 1.0, "positive", "must be finite"),
        (True, 1.0, "any", "must be a number"),
        (0.1, "1", "any", "must be a number"),
    ],
)
def test_interval_refuses(low: object, high: object, sign: Sign, problem: str) -> None:
    err = _refused(lambda: validate.interval("J_L", low, high, sign=sign))
    assert (err.field, err.problem) == ("J_L", problem)
    assert err.value == [low, high]  # the pair as given (a nan in it is the same object)


@pytest.mark.parametrize(("low", "high"), [(0.0, 1.0), (1.0, 0.5), (0.1, INF), (NAN, 1.0)])
def test_interval_reason_and_shown(low: float, high: float) -> None:
    why = "must satisfy 0 < low <= high"
    err = _refused(
        lambda: validate.interval("J_L_range", low, high, sign="positive", reason=why, shown="x")
    )
    assert (err.value, err.problem) == ("x", why)


def test_interval_sign_reason_leaves_the_order_message() -> None:
    bounds = partial(validate.interval, "b", sign="positive", sign_reason="must be > 0 (rad/s)")
    assert _refused(lambda: bounds(0, 5)).problem == "must be > 0 (rad/s)"
    assert _refused(lambda: bounds(5, 1)).problem == "low end exceeds high end"


# --- array ----------------------------------------------------------------------------------


def test_array_is_a_read_only_float_copy() -> None:
    given_values = np.array([1, 2, 3])
    result = validate.array("r", given_values, ndim=1)
    assert result.dtype == np.float64
    assert result.tolist() == [1.0, 2.0, 3.0]
    assert not result.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        result[0] = 5.0
    assert given_values.flags.writeable  # the caller's array is neither frozen nor shared
    given_values[0] = 9
    assert result[0] == 1.0


def test_array_shape_and_empty_matrices() -> None:
    assert validate.array("A", [[1, 2], [3, 4]], shape=(2, 2)).shape == (2, 2)
    assert validate.array("B", [], shape=(0, 3)).shape == (0, 3)
    assert not validate.array("B", [], shape=(0, 3)).flags.writeable
    assert validate.array("x", 2.5).shape == ()
    kept = validate.array("x", [1.0, NAN, INF], finite=False)
    assert np.isnan(kept[1])
    assert np.isinf(kept[2])
    assert not kept.flags.writeable


@pytest.mark.parametrize(
    ("value", "kwargs", "shown", "problem"),
    [
        ([[0.0, 1.0]], {"ndim": 1}, (1, 2), "must be one-dimensional"),
        ([0.0, 1.0], {"ndim": 2}, (2,), "must be two-dimensional"),
        ([[1.0, 2.0]], {"shape": (2, 2)}, (1, 2), "must have shape (2, 2)"),
        ([], {"shape": (2, 0), "ndim": 1}, (2, 0), "must be one-dimensional"),
        ([1.0, NAN], {}, "non-finite entries", "must be finite"),
        ([[1.0], [INF]], {"shape": (2, 1)}, "non-finite entries", "must be finite"),
        (["1", "2"], {}, "<U1 entries", "must be an array of real numbers"),
        ([True, False], {}, "bool entries", "must be an array of real numbers"),
        ([1 + 2j], {}, "complex128 entries", "must be an array of real numbers"),
        (
            np.array([1.0, "x"], dtype=object),
            {},
            "non-numeric entries",
            "must be an array of real numbers",
        ),
    ],
)
def test_array_refuses(value: object, kwargs: dict[str, Any], shown: object, problem: str) -> None:
    err = _refused(lambda: validate.array("A", value, **kwargs))
    assert (err.field, err.value, err.problem) == ("A", shown, problem)


# --- choice and boolean ---------------------------------------------------------------------


def test_choice_returns_the_matching_choice() -> None:
    assert validate.choice("observer", "matched", ("velocity", "matched")) == "matched"
    assert validate.choice("n", 2, (1, 2, 3)) == 2


@pytest.mark.parametrize("value", ["fast", "Matched", None, 1, ["velocity"]])
def test_choice_refuses_what_is_not_a_choice(value: object) -> None:
    err = _refused(lambda: validate.choice("observer", value, ("velocity", "matched")))
    assert (err.field, err.value) == ("observer", value)
    assert err.problem == "must be one of velocity, matched"


def test_choice_reason_with_and_without_the_list() -> None:
    names = ("motor-step", "tracking")
    err = _refused(
        lambda: validate.choice("s", "x", names, reason="unknown; choose from {choices}")
    )
    assert err.problem == "unknown; choose from motor-step, tracking"
    err = _refused(lambda: validate.choice("solver", "X", ("A", "B"), reason="must be A or B"))
    assert err.problem == "must be A or B"


def test_boolean() -> None:
    assert validate.boolean("stable", True) is True
    assert validate.boolean("stable", False) is False
    for value in (0, 1, "true", None, np.bool_(True)):
        err = _refused(partial(validate.boolean, "stable", value))
        assert (err.value, err.problem) == (value, "must be true or false")
    why = "must be true, false or null"
    assert _refused(lambda: validate.boolean("b_mn_zero", 0, reason=why)).problem == why


def test_core_layer_imports_only_errors_numpy_and_the_standard_library() -> None:
    import ast
    import sys
    from pathlib import Path

    from srcdob import arrays

    def third_party(path: str) -> set[str]:
        imported: set[str] = set()
        for node in ast.walk(ast.parse(Path(path).read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                imported |= {alias.name for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module:
                imported.add(node.module)
        return {
            name
            for name in imported
            if name.split(".")[0] not in sys.stdlib_module_names and name != "__future__"
        }

    found = third_party(validate.__file__)
    # srcdob.arrays holds the numpy array types and imports numpy alone
    assert found <= {"numpy", "numpy.typing", "srcdob.errors", "srcdob.arrays"}, found
    assert "srcdob.errors" in found
    assert third_party(arrays.__file__) <= {"numpy", "numpy.typing"}
