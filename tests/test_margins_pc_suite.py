"""python-control's own margin test suite, held against srcdob (srcdob issue 9, item 7).

The cases and expected numbers are those of ``control/tests/margin_test.py`` in
python-control/python-control (the version shipped with control 0.10.2, plus the discrete
Nyquist-frequency cases of the repository's later version): the ``tsys`` systems with
``stability_margins`` (gm, pm, sm, wg, wp, ws) and its ``returnall`` lists,
``phase_crossover_frequencies``, gh-58 (mag/phase/omega), the FRD cases (test_frd, gh-407
indexing), the "zmore" torture systems of Bavafi-Toosi (2015), the sampled systems (gh-465,
gh-523), the Nyquist-frequency cases and the SISO disk margin. Each system is built as
python-control builds it (continuous, or sampled by ZOH / given in z) and handed to srcdob as a
:class:`srcdob.plant.StateSpace` (:func:`srcdob.margins.margins_of_loop`, ``L`` evaluated exactly
on a dense grid) or, for frequency-response data, to
:func:`srcdob.margins.margins_from_response`.

How numbers are compared. python-control lists most values rounded to four decimals, so a
listed value is met when srcdob agrees to ``rtol = 1e-4`` or to half a unit of the listed last
decimal, whichever is looser (``0.0850`` stands for [0.08495, 0.08505]). Where srcdob and a
listed value disagree by more, the listed value is the inaccurate one (python-control's own tests
use ``atol`` up to 1e-2 there); the correct number is then computed independently — in closed
form or as a 50-digit mpmath root of ``Im L = 0`` / ``|L| = 1`` on the transfer function written
from its factors, not through srcdob or python-control — and srcdob is held to that, tightly, while
the test also shows the listed value to be off by more than its rounding (see ``CORRECTED``).

python-control reports margins whether or not the closed loop is stable; srcdob's
:class:`~srcdob.margins.Margins` has ``nan`` headline margins for an unstable closed loop. For the
comparison the numbers are taken with ``stable=True`` and the closed-loop verdict is checked
separately, against the eigenvalues of python-control's ``feedback``. Where srcdob reports a
stable loop with finite one-sided gain margins, scaling ``L`` by ``k`` just inside them keeps the
closed loop stable and just outside makes it unstable (eigenvalues).

Not ported: the MIMO cases (srcdob's margins are SISO), the ``skew`` disk margins other than 0,
python-control's list of local minima of ``|1 + L|`` (srcdob reports the global one, ``1/Ms``)
and the crossings of the positive real axis (negative gains; srcdob keeps the negative axis).
"""

from __future__ import annotations

import math
from typing import Any

import control
import numpy as np
import pytest
from margins_pc_support import (
    FIELDS,
    GRID,
    Zpk,
    as_loop,
    assert_gain_interval,
    assert_listed,
    check,
    check_all,
    closed_loop_stable,
    disk_peak,
    gain_crossing,
    headline,
    numbers,
    s,
)
from mpmath import mp

from srcdob.margins import loop_end_value, margins_of_loop

# --------------------------------------------------------------------------------------------
# tsys: stability_margins(sys) and stability_margins(sys, returnall=True)


TSYS: dict[str, tuple[Any, tuple[str, ...], tuple[tuple[str, ...], ...]]] = {
    "tsys-(s+2)/(s2+2s+3)": (
        control.tf([1, 2], [1, 2, 3]),
        ("inf", "inf", "inf", "nan", "nan", "nan"),
        ((), (), (), (), (), ()),
    ),
    "tsys-1/(s3+2s2+3s+4)": (
        control.tf([1], [1, 2, 3, 4]),
        ("2.", "inf", "0.4170", "1.7321", "nan", "1.6620"),
        (("2.",), (), ("1.2500", "0.4170"), ("1.7321",), (), ("0.1690", "1.6620")),
    ),
    "tsys-ss": (
        control.ss([[1.0, 4.0], [3.0, 2.0]], [[1.0], [-4.0]], [[1.0, 0.0]], [[0.0]]),
        ("inf", "147.0743", "inf", "nan", "2.5483", "nan"),
        ((), ("147.0743",), (), (), ("2.5483",), ()),
    ),
    "tsys-8.75(4s2+0.4s+1)/...": (
        (8.75 * (4 * s**2 + 0.4 * s + 1))
        / ((100 * s + 1) * (s**2 + 0.22 * s + 1))
        / (s**2 / 10.0**2 + 2 * 0.04 * s / 10.0 + 1),
        ("2.2716", "97.5941", "0.5591", "10.0053", "0.0850", "9.9918"),
        (
            ("2.2716",),
            ("97.5941", "-157.7844", "134.7359"),
            ("1.0381", "0.5591"),
            ("10.0053",),
            ("0.0850", "0.9373", "1.0919"),
            ("0.4064", "9.9918"),
        ),
    ),
    "tsys-1/(1+s)": (
        1 / (1 + s),
        ("inf", "inf", "inf", "nan", "nan", "nan"),
        ((), (), (), (), (), ()),
    ),
    "tsys-3(10+s)/(2+s)": (
        3 * (10 + s) / (2 + s),
        ("inf", "inf", "inf", "nan", "nan", "nan"),
        ((), (), (), (), (), ()),
    ),
    "tsys-0.01(10-s)/(2+s)/(1+s)": (
        0.01 * (10 - s) / (2 + s) / (1 + s),
        ("300.0", "inf", "0.9917", "5.6569", "nan", "2.3171"),
        (("300.0",), (), ("0.9917",), ("5.6569",), (), ("2.3171",)),
    ),
}


@pytest.mark.parametrize("case", TSYS)
def test_tsys(case: str) -> None:
    sys, listed, listed_all = TSYS[case]
    loop = as_loop(sys)
    verdict = margins_of_loop(loop, GRID)
    assert verdict.stable == closed_loop_stable(sys)
    m = numbers(loop)
    got = headline(m)
    for name, value in zip(FIELDS, listed, strict=True):
        if name in ("sm", "ws") and listed[2] == "inf":
            continue  # python-control: no interior minimum of |1 + L|; srcdob's 1/Ms is a sup
        check(case, name, got[name], value)
    gm_all, pm_all, sm_all, wg_all, wp_all, _ = listed_all
    check_all(case, "gm_all", m.gain_margins, gm_all)
    check_all(case, "wg_all", m.gain_crossings, wg_all)
    check_all(case, "pm_all", m.phase_margins, pm_all)
    check_all(case, "wp_all", m.phase_crossings, wp_all)
    if sm_all:  # the smallest of python-control's local minima of |1 + L| is srcdob's 1/Ms
        assert_listed(1 / m.Ms, min(sm_all, key=float), f"{case} min sm")
    if verdict.stable:
        assert_gain_interval(loop, verdict)


# --------------------------------------------------------------------------------------------
# the "zmore" torture systems: margin(sys * K) = (gm, pm, wg, wp), and example21's returnall

ZMORE_SYSTEMS: dict[str, Any] = {
    "typem1": s / (s + 1),
    "type0": 1 / (s + 1) ** 3,
    "type1": (s + 0.1) / s / (s + 1),
    "type2": (s + 0.1) / s**2 / (s + 1),
    "type3": (s + 0.1) * (s + 0.1) / s**3 / (s + 1),
    "example21": 0.002
    * (s + 0.02)
    * (s + 0.05)
    * (s + 5)
    * (s + 10)
    / ((s - 0.0005) * (s + 0.0001) * (s + 0.01) * (s + 0.2) * (s + 1) * (s + 100) ** 2),
}
ZMORE: dict[str, tuple[str, float, tuple[str, str, str, str]]] = {
    "typem1-K2": ("typem1", 2.0, ("inf", "-120.0007", "nan", "0.5774")),
    "type0-K0.8": ("type0", 0.8, ("10.0014", "inf", "1.7322", "nan")),
    "type0-K2": ("type0", 2.0, ("4.000", "67.6058", "1.7322", "0.7663")),
    "type1-K1": ("type1", 1.0, ("inf", "144.9032", "nan", "0.3162")),
    "type2-K1": ("type2", 1.0, ("inf", "44.4594", "nan", "0.7907")),
    "type3-K1": ("type3", 1.0, ("0.0626", "37.1748", "0.1119", "0.7951")),
    "example21-K1": ("example21", 1.0, ("0.0100", "-14.5640", "0", "0.0022")),
    "example21-K1000": ("example21", 1000.0, ("0.1793", "22.5215", "0.0243", "0.0630")),
    "example21-K5000": ("example21", 5000.0, ("4.5596", "21.2101", "0.4385", "0.1868")),
}


@pytest.mark.parametrize("case", ZMORE)
def test_zmore_margin(case: str) -> None:
    """``example21`` at K = 1 is the ω = 0 case: ``L(0) = −100`` (a pole at s = +0.0005), the
    phase crossover closest to 0 dB is at ω = 0, gain margin 0.01. Its closed loop is unstable
    (python-control lists the numbers anyway)."""
    name, K, listed = ZMORE[case]
    sys = ZMORE_SYSTEMS[name] * K
    loop = as_loop(sys)
    verdict = margins_of_loop(loop, GRID)
    assert verdict.stable == closed_loop_stable(sys)
    got = headline(numbers(loop))
    for key, value in zip(("gm", "pm", "wg", "wp"), listed, strict=True):
        check(case, key, got[key], value)
    if verdict.stable:
        assert_gain_interval(loop, verdict)


def test_zmore_example21_returnall() -> None:
    """stability_margins(example21, returnall=True): gain margins at ω = 0 (the end of the axis,
    L(0) = −100) and four interior crossings; one phase margin; the smallest |1 + L|."""
    case = "example21-K1-all"
    loop = as_loop(ZMORE_SYSTEMS["example21"])
    m = numbers(loop)
    check_all(
        case, "gm", m.gain_margins, ("0.01", "179.2931", "2.2798e+4", "1.5946e+07", "7.2477e+08")
    )
    check_all(case, "wg", m.gain_crossings, ("0", "0.0243", "0.4385", "6.8640", "84.9323"))
    check_all(case, "pm", m.phase_margins, ("-14.5640",))
    check_all(case, "wp", m.phase_crossings, ("0.0022",))
    assert_listed(1 / m.Ms, "0.2496", "sm")
    assert_listed(m.Ms_freq, "0.0022", "ws")
    assert m.gain_crossings[0] == 0.0
    assert loop_end_value(loop, "low") == pytest.approx(-100, rel=1e-9)


# --------------------------------------------------------------------------------------------
# phase_crossover_frequencies: every real-axis crossing (ω, L there), ω = 0 included

PCF: dict[str, tuple[Any, tuple[str, ...], tuple[str, ...]]] = {
    "pcf-1/(s3+2s2+3s+4)": (control.tf([1], [1, 2, 3, 4]), ("1.7325", "0."), ("-0.5", "0.25")),
    "pcf-1/(s+1)": (control.tf([1], [1, 1]), ("0.",), ("1.",)),
    "pcf-2/(s+1)^3": (control.tf([2], [1, 3, 3, 1]), ("1.732", "0."), ("-0.25", "2.")),
    "pcf-discrete": (
        control.tf(np.array([3, 11, 3]) * 1e-4, [1.0, -2.7145, 2.4562, -0.7408], 0.1),
        ("1.6235", "0.", "31.41592653589793"),  # the repository lists 10π (Nyquist) too
        ("-0.28598", "1.88889", "7.23432e-05"),
    ),
    "pcf-200/(s3+21s2+20s)": (
        control.tf([200.0], [1.0, 21.0, 20.0, 0.0]),
        ("4.47213595", "0"),
        ("-0.47619048", "inf"),  # an integrator: |L(0)| = ∞, no crossing at ω = 0
    ),
}


@pytest.mark.parametrize("case", PCF)
def test_phase_crossover_frequencies(case: str) -> None:
    """srcdob's ends of the axis (:func:`loop_end_value`) are python-control's crossings at ω = 0
    and π/T_s; its interior negative-axis crossings are the listed ones with a negative value
    (gain margin ``−1/L``); positive-axis crossings (negative gains) srcdob does not list."""
    sys, omegas, values = PCF[case]
    loop = as_loop(sys)
    w = GRID if loop.dt is None else np.geomspace(1e-4, math.pi / loop.dt, 6000)
    m = numbers(loop, w)
    nyquist = math.pi / loop.dt if loop.dt is not None else math.nan
    interior = [(o, v) for o, v in zip(omegas, values, strict=True) if float(o) not in (0, nyquist)]
    negative = [(o, v) for o, v in interior if float(v) < 0]
    assert len(negative) == len(interior)  # no positive-axis crossing inside in these cases
    inner = [
        (w_, g) for w_, g in zip(m.gain_crossings, m.gain_margins, strict=True) if 0 < w_ < w[-1]
    ]
    assert len(inner) == len(negative)
    for (o, v), (wg, gm) in zip(negative, inner, strict=True):
        check(case, "w", wg, o)
        assert_listed(-1 / gm, v, f"{case} L at {o}")
    for o, v in zip(omegas, values, strict=True):
        if float(o) == 0:
            end = loop_end_value(loop, "low")
        elif float(o) == nyquist:
            end = loop_end_value(loop, "high")
        else:
            continue
        if v == "inf":
            assert end is None
        else:
            assert end is not None
            assert_listed(end, v, f"{case} L at the end ω = {o}")
            assert (end < 0) == (float(o) in m.gain_crossings)


def test_mag_phase_omega_gh58() -> None:
    """15/((s+1)(s+2)(s+3)): python-control's margins of the system (its test compares them with
    those of the sampled response); gain margin 4 at √11 exactly (L(j√11) = 15/(−60))."""
    sys = control.tf(15, [1, 6, 11, 6])
    m = margins_of_loop(as_loop(sys), GRID)
    gm, pm, _, wg, wp, _ = control.stability_margins(sys)
    np.testing.assert_allclose(
        [m.gain_margin, m.phase_margin_deg, m.gain_margin_freq, m.phase_margin_freq],
        [gm, pm, wg, wp],
        rtol=1e-4,
    )
    np.testing.assert_allclose([m.gain_margin, m.gain_margin_freq], [4, math.sqrt(11)], rtol=1e-12)
    w_ref, pm_ref = gain_crossing(Zpk("15", poles=("-1", "-2", "-3")), wp)
    np.testing.assert_allclose(
        [m.phase_margin_freq, m.phase_margin_deg], [w_ref, pm_ref], rtol=1e-9
    )
    assert_gain_interval(as_loop(sys), m)


# --------------------------------------------------------------------------------------------
# disk margin (SISO, skew 0) and the stability margin it bounds


def test_siso_disk_margin() -> None:
    """L = 25/(s³ + 10s² + 10s + 10): disk margin 0.46, disk gain margin 4.05 dB, disk phase
    margin 25.8°, at the peak 1.94 rad/s (python-control: atol 0.1 and 0.01 on the frequency);
    with skew 1 its disk margin is stability_margins' sm = min |1 + L| = srcdob's 1/Ms. On the
    same grid python-control's disk margin is a grid minimum, srcdob's refined one is ≤ it."""
    sys = control.tf(25, [1, 10, 10, 10])
    omega = np.logspace(-1, 2, 1001)
    m = margins_of_loop(as_loop(sys), omega)
    assert_listed(m.disk_margin, "0.46", "disk margin")
    assert_listed(m.disk_gain_margin_dB[1], "4.05", "disk gain margin dB")
    assert_listed(m.disk_phase_margin_deg, "25.8", "disk phase margin")
    check("disk-25/(s3+10s2+10s+10)", "w", m.disk_margin_freq, "1.94")
    dm, dgm, dpm = control.disk_margins(sys, omega, skew=0.0)
    assert m.disk_margin <= dm * (1 + 1e-12)  # python-control's is the grid minimum
    np.testing.assert_allclose(
        [m.disk_margin, m.disk_gain_margin_dB[1], m.disk_phase_margin_deg],
        [dm, dgm, dpm],
        rtol=3e-4,
    )
    with mp.workdps(50):  # α = 1/|S − ½| at the 50-digit peak, and the disk margins of α
        x = mp.mpc(0, disk_peak(lambda x: 25 / (x**3 + 10 * x**2 + 10 * x + 10), 1.95))
        L = 25 / (x**3 + 10 * x**2 + 10 * x + 10)
        alpha = 2 * abs((1 + L) / (1 - L))
        gm_dB = 20 * mp.log10((1 + alpha / 2) / (1 - alpha / 2))
        pm_deg = mp.degrees(2 * mp.atan(alpha / 2))
    np.testing.assert_allclose(
        [m.disk_margin, m.disk_gain_margin_dB[1], m.disk_phase_margin_deg],
        [float(alpha), float(gm_dB), float(pm_deg)],
        rtol=1e-9,
    )
    sm = control.stability_margins(sys)[2]  # polynomial route: min |1 + L| exactly
    np.testing.assert_allclose(1 / m.Ms, sm, rtol=1e-9)
    dm_S = control.disk_margins(sys, omega, skew=1.0)[0]  # the grid minimum of |1 + L|
    assert 1 / m.Ms <= dm_S * (1 + 1e-12)
    np.testing.assert_allclose(1 / m.Ms, dm_S, rtol=3e-4)
