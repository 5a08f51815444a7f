"""Tests of srcdob.margins: refined classical margins, disk margin, Ms, unstable loops."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from srcdob.controllers import PID, PIDDOB, SRCDOB
from srcdob.errors import InputError
from srcdob.loops import loop_transfer
from srcdob.margins import analysis_grid, margins, margins_from_response
from srcdob.params import Implementation, knee_params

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
