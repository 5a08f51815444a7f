"""Tests of srcdob.margins: refined classical margins (ends of the frequency axis included), disk
margin, Ms, unstable loops. python-control's own margin suite: test_margins_pc_suite.py."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from srcdob.controllers import PID, PIDDOB, SRCDOB
from srcdob.errors import InputError
from srcdob.loops import closed_loop, loop_transfer
from srcdob.margins import (
    analysis_grid,
    loop_end_value,
    margins,
    margins_from_response,
    margins_of_loop,
)
from srcdob.params import Implementation, knee_params
from srcdob.plant import StateSpace, plant_ss

KNEE = knee_params()
TRUE = KNEE.with_values(J_L=2 * KNEE.J_L)
IMPL = Implementation(sample_time=1e-4, delay_samples=1)
PINNED = SRCDOB(KNEE, 50 * math.pi, 1200 * math.pi, b_mn_zero=True)


def test_pinned_knee_loop_phase_margin() -> None:
    """Issue 3: the digital SRC+SRCDOB knee loop at J_L = 2 J_Ln has a 38° phase margin (the
    polynomial route of python-control's stability_margins gets this loop wrong)."""
    m = margins(PINNED, TRUE, IMPL)
    assert m.stable
    assert_allclose(m.phase_margin_deg, 37.709, atol=0.01)
    assert_allclose(m.phase_margin_freq, 4117.41, rtol=1e-5)
    assert_allclose(m.gain_margin, 1.92073, rtol=1e-5)
    assert len(m.gain_margins) == 2  # a low-frequency crossing (integrators), one at 7.6 krad/s


@pytest.mark.parametrize("impl", [None, IMPL], ids=["ideal", "digital"])
@pytest.mark.parametrize(
    "ctrl",
    [PINNED, SRCDOB(KNEE, 100 * math.pi, 1200 * math.pi), PIDDOB(KNEE, 60 * math.pi, 50 * math.pi)],
    ids=["srcdob-50pi", "srcdob-100pi", "piddob"],
)
def test_margins_agree_with_python_control_on_frd(
    ctrl: SRCDOB | PIDDOB, impl: Implementation | None
) -> None:
    m = margins(ctrl, TRUE, impl)
    w = analysis_grid(ctrl, TRUE, impl)
    L = loop_transfer(ctrl, TRUE, impl)
    frd = control.frd(L.freqresp(w)[0, 0], w)
    gm, pm, _, wg, wp, _ = control.stability_margins(frd)
    # python-control interpolates the grid; ours are refined on the exact loop
    assert_allclose([m.gain_margin, m.phase_margin_deg], [gm, pm], rtol=1e-4)
    assert_allclose([m.gain_margin_freq, m.phase_margin_freq], [wg, wp], rtol=1e-4)
    dm, dgm_db, dpm = control.disk_margins(L.to_control(), w)
    assert m.disk_margin <= dm * (1 + 1e-9)  # refining the peak can only lower α
    assert_allclose(m.disk_margin, dm, rtol=1e-3)
    assert_allclose(m.disk_gain_margin_dB[1], dgm_db, rtol=2e-3)
    assert_allclose(m.disk_phase_margin_deg, dpm, rtol=2e-3)


LOOPS = {
    # L(s), exact gain margin, phase-crossover frequency
    "k/(s(s+1)^2), k=1": (control.tf([1], [1, 2, 1, 0]), 2.0, 1.0),
    "k/(s(s+1)^2), k=0.5": (control.tf([0.5], [1, 2, 1, 0]), 4.0, 1.0),
    "4/(s+1)^3": (control.tf([4], [1, 3, 3, 1]), 2.0, math.sqrt(3)),
}


@pytest.mark.parametrize(("sys", "gm", "wg"), LOOPS.values(), ids=LOOPS.keys())
def test_reference_loops(sys: object, gm: float, wg: float) -> None:
    w = np.geomspace(1e-2, 1e2, 300)

    def L_func(x: np.ndarray) -> np.ndarray:
        return np.asarray(control.frequency_response(sys, x).complex).ravel()

    stable = bool(np.all(control.feedback(sys, 1).poles().real < 0))
    m = margins_from_response(w, L_func(w), stable, L_func)
    _, pm_ref, _, _, wp_ref, _ = control.stability_margins(sys)  # fine for 3rd-order tfs
    assert_allclose([m.gain_margin, m.gain_margin_freq], [gm, wg], rtol=1e-9)
    assert_allclose([m.phase_margin_deg, m.phase_margin_freq], [pm_ref, wp_ref], rtol=1e-8)
    fine = np.geomspace(1e-2, 1e2, 400_000)
    S = 1 / (1 + L_func(fine))
    assert_allclose(m.Ms, np.max(np.abs(S)), rtol=1e-8)
    assert_allclose(m.disk_margin, 1 / np.max(np.abs(S - 0.5)), rtol=1e-8)
    # without the exact loop: interpolated crossings, parabolic peaks
    rough = margins_from_response(w, L_func(w), stable)
    assert_allclose(
        [rough.gain_margin, rough.phase_margin_deg, rough.Ms],
        [m.gain_margin, m.phase_margin_deg, m.Ms],
        rtol=2e-3,
    )


@pytest.mark.parametrize(("sys", "gm", "wg"), LOOPS.values(), ids=LOOPS.keys())
def test_disk_margins_match_python_control(sys: object, gm: float, wg: float) -> None:
    w = np.geomspace(1e-2, 1e2, 300)

    def L_func(x: np.ndarray) -> np.ndarray:
        return np.asarray(control.frequency_response(sys, x).complex).ravel()

    m = margins_from_response(w, L_func(w), True, L_func)
    dense = np.geomspace(1e-2, 1e2, 5_000)
    dm, dgm_db, dpm = control.disk_margins(control.ss(sys), dense)
    assert_allclose(m.disk_margin, dm, rtol=1e-4)
    assert_allclose(m.disk_gain_margin_dB, (-dgm_db, dgm_db), rtol=5e-4)
    assert_allclose(m.disk_phase_margin_deg, dpm, rtol=5e-4)
    low, high = m.disk_gain_margin
    assert_allclose(low * high, 1.0, rtol=1e-12)  # the balanced (skew 0) disk


def test_unstable_loop_says_so() -> None:
    digital = margins(PID(KNEE, 4000.0), TRUE, IMPL)
    assert not digital.stable
    assert math.isnan(digital.phase_margin_deg)
    assert math.isnan(digital.gain_margin_dB)
    assert digital.disk_margin == 0.0
    assert digital.disk_gain_margin == (1.0, 1.0)
    assert digital.Ms == math.inf
    assert digital.phase_crossings  # the crossings are still reported for diagnosis
    assert margins(PID(KNEE, 4000.0), TRUE, None).stable  # the ideal loop is stable


def test_bad_grid() -> None:
    with pytest.raises(InputError, match="omega"):
        margins_from_response([3.0, 2.0, 1.0], [1, 1, 1], True)
    with pytest.raises(InputError, match="omega"):
        margins_from_response([1.0, 2.0], [1, 1], True)


# (controller, GM closest to 0 dB, upper margin dB, lower margin dB), digital knee at 2 J_Ln
ONE_SIDED = {
    "pid+dob (low-frequency phase crossover)": (
        PIDDOB(KNEE, 60 * math.pi, 50 * math.pi),
        -12.972,
        19.576,
        -12.972,
    ),
    "src+srcdob (gain-increase margin binds)": (PINNED, 5.669, 5.669, -24.721),
}


@pytest.mark.parametrize(("ctrl", "gm", "upper", "lower"), ONE_SIDED.values(), ids=ONE_SIDED.keys())
def test_one_sided_gain_margins(
    ctrl: PIDDOB | SRCDOB, gm: float, upper: float, lower: float
) -> None:
    """The reported GM is the one closest to 0 dB; "GM ≥ g dB" bounds both directions:
    ``gain_margin_abs_dB = min(upper, −lower) = |GM dB|`` (measured values, 1e-4 dB)."""
    m = margins(ctrl, TRUE, IMPL)
    assert_allclose(
        [m.gain_margin_dB, m.gain_margin_upper_dB, m.gain_margin_lower_dB],
        [gm, upper, lower],
        atol=1e-3,
    )
    assert_allclose(m.gain_margin_abs_dB, abs(m.gain_margin_dB), rtol=1e-12)
    data = m.as_dict()
    assert data["gain_margin_upper_dB"] == m.gain_margin_upper_dB
    assert m.gain_margin_lower_dB < 0 < m.gain_margin_upper_dB


def _ss(sys: object, dt: float | None = None) -> StateSpace:
    c = control.ss(sys)
    states = tuple(f"x{i}" for i in range(c.A.shape[0]))
    return StateSpace(c.A, c.B, c.C, c.D, dt, ("u",), ("y",), states)


def _scaled_stable(loop: StateSpace, k: float) -> bool:
    """Unity negative feedback around ``k L``, by eigenvalues."""
    A = loop.A - k * loop.B @ loop.C / (1 + k * float(loop.D[0, 0]))
    return StateSpace(A, loop.B, loop.C, loop.D, loop.dt, ("r",), ("y",), loop.states).is_stable()


def test_phase_crossover_at_zero_frequency_issue_9() -> None:
    """Issue 9, item 7: L = 2/(s − 1), stable in closed loop, L(0) = −2 real and finite: a phase
    crossover at ω = 0 with gain margin 0.5 (python-control: 0.5 at ω = 0). The closed-loop pole
    is 1 − 2k: 0.49·L is unstable, 0.51·L stable; no upper limit."""
    loop = _ss(control.tf([2], [1, -1]))
    w = np.geomspace(1e-3, 1e3, 400)
    m = margins_of_loop(loop, w)
    assert m.stable
    assert m.gain_margins == (0.5,)
    assert m.gain_crossings == (0.0,)
    assert (m.gain_margin, m.gain_margin_freq) == (0.5, 0.0)
    assert_allclose(m.gain_margin_lower_dB, 20 * math.log10(0.5), rtol=1e-12)
    assert m.gain_margin_upper_dB == math.inf
    assert not _scaled_stable(loop, 0.49)
    assert _scaled_stable(loop, 0.51)
    assert _scaled_stable(loop, 1e6)
    # the grid alone cannot show it (Im L = 0 only at ω = 0): the end value must be given
    L = loop.freqresp(w)[0, 0]
    assert margins_from_response(w, L, True).gain_margins == ()
    assert margins_from_response(w, L, True, L0=-2.0).gain_margins == (0.5,)


def test_integrators_have_no_crossing_at_zero_frequency() -> None:
    """|L(0)| = ∞ (the plant's rigid-body mode, the controllers' integral action): no candidate
    at ω = 0, for the ideal and the digital knee loops and for (s + 0.1)/(s²(s + 1))."""
    for ctrl in (PINNED, PIDDOB(KNEE, 60 * math.pi, 50 * math.pi), PID(KNEE, 400.0)):
        for impl in (None, IMPL):
            loop = loop_transfer(ctrl, TRUE, impl)
            assert loop_end_value(loop, "low") is None
            assert 0.0 not in margins(ctrl, TRUE, impl).gain_crossings
    type2 = _ss(control.tf([1, 0.1], [1, 1, 0, 0]))
    assert loop_end_value(type2, "low") is None
    m = margins_of_loop(type2, np.geomspace(1e-4, 1e3, 2000))
    assert m.gain_margins == ()  # stable for every k > 0 (Routh: k > 0.1 k)
    assert m.stable
    assert _scaled_stable(type2, 1e-4)
    assert _scaled_stable(type2, 1e4)


def test_feedthrough_end_of_a_continuous_loop() -> None:
    """L = −0.5 (s − 1)/(s + 1): L(0) = 0.5 > 0, L(∞) = −0.5: a phase crossover at ω → ∞, gain
    margin 2 (the closed-loop pole −(1 + k/2)/(1 − k/2) crosses through infinity at k = 2)."""
    loop = _ss(control.tf([-0.5, 0.5], [1, 1]))
    assert loop_end_value(loop, "low") == pytest.approx(0.5, rel=1e-12)
    assert loop_end_value(loop, "high") == pytest.approx(-0.5, rel=1e-12)
    m = margins_of_loop(loop, np.geomspace(1e-3, 1e3, 400))
    assert m.stable
    assert m.gain_crossings == (math.inf,)
    assert_allclose(m.gain_margins, [2.0], rtol=1e-12)
    assert _scaled_stable(loop, 2 * (1 - 1e-3))
    assert not _scaled_stable(loop, 2 * (1 + 1e-3))


def test_gain_crossover_at_an_end() -> None:
    """|L| = 1 exactly at an end of the axis: at ω = 0 with L(0) = 1 (phase margin 180°), at the
    Nyquist frequency with L(−1) = −1 (0°, and gain margin 1: a closed-loop pole at z = −1)."""
    m = margins_from_response(
        np.geomspace(1e-2, 1e2, 100), 1 / (1 + 1j * np.geomspace(1e-2, 1e2, 100)), True, L0=1.0
    )
    assert (m.phase_margins, m.phase_crossings) == ((180.0,), (0.0,))
    loop = _ss(control.tf([1.5], [1, -0.5], 1.0), dt=1.0)
    m = margins_of_loop(loop, np.geomspace(1e-3, math.pi, 300))
    assert not m.stable
    assert (m.phase_margins, m.gain_margins) == ((0.0,), (1.0,))
    assert m.phase_crossings == m.gain_crossings == (math.pi,)
    # |L(−1)| = 1 up to rounding (one ulp above 1) after |L| > 1: still a crossover at the end
    w = np.linspace(0.1, math.pi, 50)
    L = -np.linspace(1.5, 1.0, 50) * np.exp(1j * (w - math.pi))
    L[-1] = -np.nextafter(1.0, 2.0)
    m = margins_from_response(w, L, False, nyquist=math.pi)
    assert (m.phase_margins, m.phase_crossings) == ((0.0,), (math.pi,))


@pytest.mark.parametrize("impl", [None, IMPL], ids=["ideal", "digital"])
@pytest.mark.parametrize(
    "ctrl",
    [PINNED, PIDDOB(KNEE, 60 * math.pi, 50 * math.pi)],
    ids=["srcdob-50pi", "piddob"],
)
def test_knee_gain_interval_by_eigenvalues(
    ctrl: SRCDOB | PIDDOB, impl: Implementation | None
) -> None:
    """The one-sided gain margins bound the stable gains: k = 1 ± 0.1 % inside them stable,
    outside unstable (closed-loop eigenvalues of k·L at the plant input)."""
    m = margins(ctrl, TRUE, impl)
    loop = loop_transfer(ctrl, TRUE, impl)
    assert _scaled_stable(loop, 1.0) == closed_loop(ctrl, TRUE, impl).is_stable == m.stable
    lower, upper = 10 ** (m.gain_margin_lower_dB / 20), 10 ** (m.gain_margin_upper_dB / 20)
    assert 0 < lower < 1
    assert _scaled_stable(loop, lower * 1.001)
    assert not _scaled_stable(loop, lower * 0.999)
    if math.isfinite(upper):
        assert _scaled_stable(loop, upper * 0.999)
        assert not _scaled_stable(loop, upper * 1.001)


def test_pole_at_nyquist() -> None:
    """L = 0.5/(z + 1): |L(−1)| = ∞, no candidate at the Nyquist frequency (the grid point there
    is dropped); its closed loop (pole −1.5) is unstable."""
    loop = _ss(control.tf([0.5], [1, 1], 1.0), dt=1.0)
    assert loop_end_value(loop, "high") is None
    m = margins_of_loop(loop, np.geomspace(1e-3, math.pi, 300))
    assert not m.stable
    assert all(w < math.pi for w in m.gain_crossings + m.phase_crossings)


def test_bad_end_values() -> None:
    w = np.geomspace(1e-2, 1e2, 50)
    L = 1 / (1 + 1j * w)
    with pytest.raises(InputError, match="L0"):
        margins_from_response(w, L, True, L0=math.nan)
    with pytest.raises(InputError, match="L0"):
        margins_from_response(w, L, True, L0=1 + 1j)
    with pytest.raises(InputError, match="L_inf"):
        margins_from_response(w, L, True, nyquist=100.0, L_inf=-0.5)
    assert margins_from_response(w, L, True, L0=math.inf).gain_margins == ()  # a pole at 0
    digital = _ss(control.tf([0.4], [1, 0.2], 1.0), dt=1.0)
    with pytest.raises(InputError, match="omega"):
        margins_of_loop(digital, np.geomspace(1e-2, 4.0, 50))
    with pytest.raises(InputError, match="end"):
        loop_end_value(digital, "middle")
    with pytest.raises(InputError, match="loop"):
        loop_end_value(plant_ss(TRUE), "low")  # 3 inputs, 4 outputs
