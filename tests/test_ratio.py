"""Exact rational-function arithmetic without cancellation."""

from __future__ import annotations

import pytest

from srcdob.symbolic.ratio import Ratio, ring_gens


@pytest.fixture
def gens() -> tuple[Ratio, ...]:
    return tuple(Ratio.of(g) for g in ring_gens("s", "K", "n"))


def test_field_axioms(gens: tuple[Ratio, ...]) -> None:
    s, K, _ = gens
    a = s / (s + K)
    b = K / (s + K)
    assert (a + b).equals(1)
    assert (a * (s + K) / s).equals(1)
    assert (a - a).is_zero()
    assert ((a + b) ** 2).equals(1)
    assert (1 / a).equals((s + K) / s)
    assert (a**-1).equals((s + K) / s)
    assert (2 - a).equals((s + 2 * K) / (s + K))


def test_inequality_is_detected(gens: tuple[Ratio, ...]) -> None:
    s, K, n = gens
    assert not (s / (s + K)).equals(s / (s + n))
    assert not (s / (s + K) + 1).equals(1)


def test_common_factors_are_shared(gens: tuple[Ratio, ...]) -> None:
    s, K, _ = gens
    x = s / (s + K)
    y = K / (s + K)
    assert len((x + y).factors) == 1  # the lcm of equal factored denominators is that factor


def test_cancelled_and_factored(gens: tuple[Ratio, ...]) -> None:
    import sympy as sp

    s, K, _ = gens
    value = (s * s + s * K) / (s * (s + K) * K)
    assert sp.simplify(value.cancelled() - 1 / sp.Symbol("K")) == 0
    assert value.free_names() == {"s", "K"}


def test_division_by_zero(gens: tuple[Ratio, ...]) -> None:
    s, _, _ = gens
    with pytest.raises(ZeroDivisionError):
        s / (s - s)
