"""python-control's margin suite, sampled loops: ZOH-sampled systems (gh-465, gh-523), phase
crossovers at the Nyquist frequency, a moving average (tests/test_margins_pc_suite.py says how
the numbers are compared)."""

from __future__ import annotations

import math
from typing import Any

import control
import numpy as np
import pytest
from margins_pc_support import (
    FIELDS,
    as_loop,
    assert_gain_interval,
    check,
    closed_loop_stable,
    headline,
    mp_root,
    numbers,
    scaled_stable,
)
from mpmath import mp

from srcdob.margins import loop_end_value, margins_of_loop

# --------------------------------------------------------------------------------------------
# discrete loops

SAMPLED: dict[str, tuple[Any, float, tuple[str, ...]]] = {
    "gh-465 2/(s3+3s2+2s)": (
        control.tf([2], [1, 3, 2, 0]),
        1e-2,
        ("2.955761", "32.398492", "0.429535", "1.403725", "0.749367", "0.923898"),
    ),
    "2/(s+1)^3": (
        control.tf([2], [1, 3, 3, 1]),
        0.1,
        ("3.4927", "65.4212", "0.5763", "1.6283", "0.76625", "1.2019"),
    ),
    "gh-523a": (
        control.tf([1.1 * 4 * np.pi**2], [1, 2 * 0.2 * 2 * np.pi, 4 * np.pi**2]),
        0.05,
        ("2.3842", "18.161", "0.26953", "11.712", "8.7478", "9.1504"),
    ),
    "gh-523b": (
        control.tf([5e4], [1.0, 101.0, 10101.0, 10100.0, 10000.0]),
        1e-3,
        ("18.8766", "26.3564", "0.406841", "9.76358", "2.32933", "2.55986"),
    ),
}


@pytest.mark.parametrize("case", SAMPLED)
def test_stability_margins_discrete(case: str) -> None:
    """``TransferFunction(...).sample(dt)`` (ZOH); srcdob samples the same system by its own ZOH
    (:func:`srcdob.plant.zoh`) and evaluates ``L(e^{jωT})`` from the state space, grid to π/T."""
    sys, dt, listed = SAMPLED[case]
    loop = as_loop(sys, dt)
    m = margins_of_loop(loop, np.geomspace(1e-4, math.pi / dt, 6000))
    assert m.stable == closed_loop_stable(sys.sample(dt))
    got = headline(m)
    for name, value in zip(FIELDS, listed, strict=True):
        check(case, name, got[name], value)
    assert_gain_interval(loop, m)


NYQUIST: dict[str, tuple[list[float], list[float], float]] = {
    "1/(z-1)": ([1.0], [1.0, -1.0], 2.0),
    "1.5/(z-0.5)": ([1.5], [1.0, -0.5], 1.0),
    "0.4/(z+0.2)": ([0.4], [1.0, 0.2], 2.0),
}


@pytest.mark.parametrize("case", NYQUIST)
def test_stability_margins_discrete_nyquist(case: str) -> None:
    """Repository version: a phase crossover exactly at ω = π/dt, where ``L(−1)`` is real;
    gain margin ``−1/L(−1)``. 1.5/(z − 0.5) has ``L(−1) = −1``: |L| = 1 and ∠L = −180° at the
    end of the axis, a closed-loop pole at z = −1 — not stable, gain and phase margin 1 and 0°
    there (srcdob's crossing lists). 1/(z − 1) has an integrator (``L(1) = ∞``)."""
    num, den, gm_ref = NYQUIST[case]
    sys = control.tf(num, den, 1.0)
    loop = as_loop(sys)
    w = np.geomspace(1e-3, math.pi, 500)[:-1]  # stops short of π: margins_of_loop appends it
    m = margins_of_loop(loop, w)
    assert m.stable == closed_loop_stable(sys)
    np.testing.assert_allclose(m.gain_margins, [gm_ref], rtol=1e-12)
    np.testing.assert_allclose(m.gain_crossings, [math.pi], rtol=1e-15)
    if m.stable:
        np.testing.assert_allclose(m.gain_margin, gm_ref, rtol=1e-12)
        assert_gain_interval(loop, m)
    else:
        assert m.phase_margins == (0.0,)
        np.testing.assert_allclose(m.phase_crossings, [math.pi], rtol=1e-15)
        assert not scaled_stable(loop, 1.0)
        assert scaled_stable(loop, 1 - 1e-3)
    assert (loop_end_value(loop, "low") is None) == (case == "1/(z-1)")


def test_stability_margins_discrete_nyquist_positive() -> None:
    """L(−1) = 0.4 > 0: no phase crossover at the Nyquist frequency, no gain margin."""
    loop = as_loop(control.tf([0.4], [1.0, 2.0], 1.0))
    end = loop_end_value(loop, "high")
    assert end is not None
    np.testing.assert_allclose(end, 0.4, rtol=1e-12)
    m = numbers(loop, np.geomspace(1e-3, math.pi, 500))
    assert m.gain_margins == ()
    assert m.gain_margin == math.inf


def test_stability_margins_moving_average_phase() -> None:
    """gh-1268 review: a 16-sample moving average in a unity loop, ``L(−1) = 0``: no gain (or
    phase) crossover at ω = π; its one gain crossover is checked against a 50-digit root of
    ``|L(e^{jω})| = 1`` (python-control's test: "about 70 degrees")."""
    N = 16
    num = np.r_[0.0, np.full(N, 1.0 / N)]
    sys = control.tf(num, np.polysub(np.r_[1.0, np.zeros(N)], num), 1.0)
    loop = as_loop(sys)
    end = loop_end_value(loop, "high")
    assert end is not None
    assert abs(end) < 1e-12
    m = margins_of_loop(loop, np.geomspace(1e-3, math.pi, 4000))
    assert m.stable == closed_loop_stable(sys)  # deadbeat: 1 + L = 0 at z^16 = 0
    assert m.stable
    assert m.phase_margin_deg > 0
    assert all(w < math.pi * (1 - 1e-6) for w in m.phase_crossings)
    assert all(w < math.pi * (1 - 1e-6) for w in m.gain_crossings)

    def L_mp(w: Any) -> Any:  # L(z) = (z^15 + ... + 1)/(16 z^16 − z^15 − ... − 1)
        z = mp.expjpi(w / mp.pi)
        top = mp.fsum(z**k for k in range(N))
        return top / (N * z**N - top)

    with mp.workdps(50):
        w_ref = mp_root(lambda x: abs(L_mp(x)) - 1, m.phase_margin_freq)
        pm_ref = float(mp.degrees(mp.arg(-L_mp(w_ref))))
    np.testing.assert_allclose(
        [m.phase_margin_freq, m.phase_margin_deg], [float(w_ref), pm_ref], rtol=1e-9
    )
    assert_gain_interval(loop, m)
