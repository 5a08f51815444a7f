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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from decimal import Decimal
from typing import Any

import control
import numpy as np
import pytest
from mpmath import mp
from numpy.typing import NDArray

from srcdob.margins import Margins, loop_end_value, margins_from_response, margins_of_loop
from srcdob.plant import StateSpace, zoh

s = control.TransferFunction.s
# dense grid covering every crossing of the continuous cases (example21 spans 2e-3 .. 85 rad/s)
GRID = np.geomspace(1e-5, 1e4, 6000)


def listed_tolerance(listed: str) -> float:
    """``max(1e-4 |x|, half a unit of the last listed digit)``; an integer ("2.", "0"): 1e-4."""
    exponent = Decimal(listed).as_tuple().exponent
    assert isinstance(exponent, int)
    half_unit = 0.5 * 10.0**exponent if exponent < 0 else 0.0
    return max(1e-4 * abs(float(listed)), half_unit)


def assert_listed(actual: float, listed: str, what: str) -> None:
    """``actual`` meets python-control's listed value (module docstring)."""
    expected = float(listed)
    if math.isnan(expected) or math.isinf(expected):
        assert actual == expected or (math.isnan(expected) and math.isnan(actual)), what
        return
    tol = listed_tolerance(listed)
    assert abs(actual - expected) <= tol, f"{what}: srcdob {actual!r}, listed {listed} (±{tol:.2g})"


def assert_all_listed(actual: Sequence[float], listed: Sequence[str], what: str) -> None:
    assert len(actual) == len(listed), f"{what}: srcdob {list(actual)}, listed {list(listed)}"
    for i, (a, e) in enumerate(zip(actual, listed, strict=True)):
        assert_listed(a, e, f"{what}[{i}]")


def as_loop(sys: Any, sample_time: float | None = None) -> StateSpace:
    """python-control system -> srcdob StateSpace (ZOH-sampled by srcdob with ``sample_time``)."""
    c = control.ss(sys)
    dt = float(c.dt) if c.dt else None
    states = tuple(f"x{i}" for i in range(c.A.shape[0]))
    loop = StateSpace(c.A, c.B, c.C, c.D, dt, ("u",), ("y",), states)
    return loop if sample_time is None else zoh(loop, sample_time)


def closed_loop_stable(sys: Any) -> bool:
    """python-control's own verdict: poles of ``feedback(sys, 1)``."""
    poles = control.feedback(sys, 1).poles()
    if sys.dt:
        return bool(np.all(np.abs(poles) < 1))
    return bool(np.all(poles.real < 0))


def scaled_stable(loop: StateSpace, k: float) -> bool:
    """Closed loop of ``k L`` (unity negative feedback), by eigenvalues."""
    gain = 1 + k * float(loop.D[0, 0])
    A = loop.A - k * loop.B @ loop.C / gain
    return StateSpace(A, loop.B, loop.C, loop.D, loop.dt, ("r",), ("y",), loop.states).is_stable()


def assert_gain_interval(loop: StateSpace, m: Margins, rel: float = 1e-3) -> None:
    """Gains just inside the one-sided margins are stable, just outside unstable."""
    assert m.stable
    lower, upper = 10 ** (m.gain_margin_lower_dB / 20), 10 ** (m.gain_margin_upper_dB / 20)
    assert scaled_stable(loop, 1.0)
    if lower > 0:
        assert scaled_stable(loop, lower * (1 + rel)), "just above the lower margin"
        assert not scaled_stable(loop, lower * (1 - rel)), "just below the lower margin"
    if math.isfinite(upper):
        assert scaled_stable(loop, upper * (1 - rel)), "just below the upper margin"
        assert not scaled_stable(loop, upper * (1 + rel)), "just above the upper margin"


def headline(m: Margins) -> dict[str, float]:
    """srcdob's numbers in python-control's order and meaning (sm = min |1 + L| = 1/Ms)."""
    return {
        "gm": m.gain_margin,
        "pm": m.phase_margin_deg,
        "sm": 1 / m.Ms,
        "wg": m.gain_margin_freq,
        "wp": m.phase_margin_freq,
        "ws": m.Ms_freq,
    }


def numbers(loop: StateSpace, omega: NDArray[np.float64] = GRID) -> Margins:
    """srcdob's margins computed as if the loop were stable (python-control reports them
    regardless; the verdict is tested separately)."""
    return margins_of_loop(loop, omega, stable=True)


# --------------------------------------------------------------------------------------------
# independent references: transfer functions from their factors in 50-digit mpmath


@dataclass(frozen=True)
class Zpk:
    """``L(s) = k Π(s − z) / Π(s − p)``, coefficients as decimal strings (exact)."""

    gain: str
    zeros: tuple[str, ...] = ()
    poles: tuple[str, ...] = ()

    def __call__(self, x: Any) -> Any:
        value = mp.mpf(self.gain)
        for z in self.zeros:
            value *= x - mp.mpf(z)
        for p in self.poles:
            value /= x - mp.mpf(p)
        return value


def mp_root(f: Callable[[Any], Any], guess: float) -> Any:
    """Secant iteration from two points 0.1 % either side of ``guess``."""
    with mp.workdps(50):
        x = mp.mpf(guess)
        return mp.findroot(f, (x * (1 - mp.mpf("1e-3")), x * (1 + mp.mpf("1e-3"))), tol=1e-40)


def phase_crossing(L: Callable[[Any], Any], guess: float) -> tuple[float, float]:
    """``(ω, gain margin −1/L)`` at the root of ``Im L(jω) = 0`` near ``guess``."""
    with mp.workdps(50):
        w = mp_root(lambda x: mp.im(L(mp.mpc(0, x))), guess)
        return float(w), float(-1 / mp.re(L(mp.mpc(0, w))))


def disk_peak(L: Callable[[Any], Any], guess: float) -> float:
    """ω of the peak of ``|S − ½| = |(1 − L)/(2(1 + L))|`` near ``guess``: a 50-digit root of
    its derivative."""

    def distance(x: Any) -> Any:
        value = L(mp.mpc(0, x))
        return abs((1 - value) / (2 * (1 + value)))

    with mp.workdps(50):
        return float(mp_root(lambda x: mp.diff(distance, x), guess))


def gain_crossing(L: Callable[[Any], Any], guess: float) -> tuple[float, float]:
    """``(ω, phase margin in degrees)`` at the root of ``|L(jω)| = 1`` near ``guess``."""
    with mp.workdps(50):
        w = mp_root(lambda x: abs(L(mp.mpc(0, x))) - 1, guess)
        return float(w), float(mp.degrees(mp.arg(-L(mp.mpc(0, w)))))


EXAMPLE21 = Zpk(
    "0.002",
    zeros=("-0.02", "-0.05", "-5", "-10"),
    poles=("0.0005", "-0.0001", "-0.01", "-0.2", "-1", "-100", "-100"),
)


def scaled(L: Zpk, k: float) -> Zpk:
    return Zpk(str(Decimal(L.gain) * Decimal(str(k))), L.zeros, L.poles)


# Listed values that are not right, with the independent value srcdob is held to (rtol 1e-9)
# and how it was obtained. Key: (case id, field); list fields replace the whole list.
CORRECTED: dict[tuple[str, str], tuple[Callable[[], float | list[float]], str]] = {
    # L(j√3) = 0.8/(1 + j√3)³ = 0.8/(−8): gain margin 10 exactly (listed 10.0014)
    ("type0-K0.8", "gm"): (lambda: 10.0, "closed form"),
    # |L| = 2/(1 + ω²)^(3/2) = 1 at ω² = 2^(2/3) − 1; pm = 180° − 3 atan ω (listed 67.6058, 0.7663)
    ("type0-K2", "pm"): (
        lambda: 180 - 3 * math.degrees(math.atan(math.sqrt(2 ** (2 / 3) - 1))),
        "closed form",
    ),
    ("type0-K2", "wp"): (lambda: math.sqrt(2 ** (2 / 3) - 1), "closed form"),
    # Im L(jω) = 0 ⇔ 0.01 − ω² + 0.2 ω² = 0: ω² = 1/80, L = −16 (listed 0.0626 at 0.1119)
    ("type3-K1", "gm"): (lambda: 1 / 16, "closed form"),
    ("type3-K1", "wg"): (lambda: math.sqrt(1 / 80), "closed form"),
    ("example21-K1000", "gm"): (
        lambda: phase_crossing(scaled(EXAMPLE21, 1000), 0.0243)[1],
        "50-digit root of Im L = 0",
    ),
    # python-control's returnall list (rtol 1e-3 in its test): 179.2931 and 1.5946e+07 are off
    ("example21-K1-all", "gm"): (
        lambda: [
            -1 / float(mp.re(EXAMPLE21(mp.mpf(0)))),
            *(phase_crossing(EXAMPLE21, w)[1] for w in (0.0243, 0.4385, 6.864, 84.93)),
        ],
        "L(0) and 50-digit roots of Im L = 0",
    ),
    ("example21-K1-all", "wg"): (
        lambda: [0.0, *(phase_crossing(EXAMPLE21, w)[0] for w in (0.0243, 0.4385, 6.864, 84.93))],
        "50-digit roots of Im L = 0",
    ),
    # 1/(s³ + 2s² + 3s + 4) at s = j√3: 1/(−3√3 j − 6 + 3√3 j + 4) = −1/2 (listed ω 1.7325)
    ("pcf-1/(s3+2s2+3s+4)", "w"): (lambda: math.sqrt(3), "closed form"),
    # python-control's grid minimum (logspace(-1, 2, 1001)) is 1.9498; listed 1.94 (atol 0.01)
    ("disk-25/(s3+10s2+10s+10)", "w"): (
        lambda: disk_peak(lambda x: 25 / (x**3 + 10 * x**2 + 10 * x + 10), 1.95),
        "50-digit root of d|S − 1/2|/dω",
    ),
    # L(0) = 1 and |L| < 1 for ω > 0: |L| = 1 only at ω = 0, an end of the axis, where srcdob has
    # a gain crossover with phase margin 180° (a sign change of L(0) gives the closed-loop pole
    # s = 0); python-control reports none (inf), Matlab ±180° at ω = 0 (python-control's note on
    # 'type0'). A difference of definition, not of accuracy.
    ("tsys-1/(1+s)", "pm"): (lambda: 180.0, "gain crossover at the end ω = 0"),
    ("tsys-1/(1+s)", "wp"): (lambda: 0.0, "gain crossover at the end ω = 0"),
    ("tsys-1/(1+s)", "pm_all"): (lambda: [180.0], "gain crossover at the end ω = 0"),
    ("tsys-1/(1+s)", "wp_all"): (lambda: [0.0], "gain crossover at the end ω = 0"),
}


def check(case: str, name: str, actual: float, listed: str) -> None:
    """``actual`` against the listed value, or against the independent one in ``CORRECTED``
    (and the listed value shown to be off by more than its rounding)."""
    if (case, name) not in CORRECTED:
        assert_listed(actual, listed, f"{case} {name}")
        return
    value = CORRECTED[case, name][0]()
    assert isinstance(value, float)
    np.testing.assert_allclose(actual, value, rtol=1e-9, atol=1e-300, err_msg=f"{case} {name}")
    if math.isfinite(float(listed)):
        assert abs(float(listed) - value) > listed_tolerance(listed), f"{case} {name}: listed ok"


def check_all(case: str, name: str, actual: Sequence[float], listed: Sequence[str]) -> None:
    if (case, name) not in CORRECTED:
        assert_all_listed(actual, listed, f"{case} {name}")
        return
    value = CORRECTED[case, name][0]()
    assert isinstance(value, list)
    np.testing.assert_allclose(actual, value, rtol=1e-9, atol=1e-300, err_msg=f"{case} {name}")
    if len(listed) == len(value):
        assert any(
            abs(float(x) - v) > listed_tolerance(x) for x, v in zip(listed, value, strict=True)
        ), f"{case} {name}: listed ok"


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
FIELDS = ("gm", "pm", "sm", "wg", "wp", "ws")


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
# frequency-response data

FRD_F = [0.005, 0.010, 0.020, 0.030, 0.040, 0.050, 0.060, 0.070, 0.080, 0.090, 0.100, 0.200]
FRD_F += [0.300, 0.400, 0.500, 0.750, 1.000, 1.250, 1.500, 1.750, 2.000, 2.250, 2.500, 2.750]
FRD_F += [3.000, 3.250, 3.500, 3.750, 4.000, 4.250, 4.500, 4.750, 5.000, 6.000, 7.000, 8.000]
FRD_F += [9.000, 10.000]
FRD_GAIN = [0.0] * 11 + [0.1, 0.2, 0.3, 0.5, 0.5, -0.4, -2.3, -4.8, -7.3, -9.6, -11.7, -13.6]
FRD_GAIN += [-15.3, -16.9, -18.3, -19.6, -20.8, -22.0, -23.1, -24.1, -25.0, -25.9, -29.1]
FRD_GAIN += [-31.9, -34.2, -36.2, -38.1]
FRD_PHASE = [0, -1, -2, -3, -4, -5, -6, -7, -8, -9, -10, -19, -29, -40, -51, -81, -114, -144]
FRD_PHASE += [-168, -187, -202, -214, -224, -233, -240, -247, -253, -259, -264, -269, -273]
FRD_PHASE += [-277, -280, -292, -301, -307, -313, -317]


def test_frd() -> None:
    """test_frd: measured data (dB, degrees at f Hz) times C·G = (1 + 1.9 s)/s², pm 44.55.

    The phase margin of coarse data depends on how it is interpolated. Given python-control's
    interpolant (the ``smooth=True`` spline of the data, the FRD's own evaluation) as ``L_func``,
    srcdob finds python-control's crossover and the listed 44.55°. With its own interpolation
    (log-magnitude and phase linear in log ω, no ``L_func``) srcdob finds the crossover between
    the same two data points, 43.7°: the data leave the margin uncertain by about a degree."""
    w = 2 * np.pi * np.array(FRD_F)
    data = 10 ** (np.array(FRD_GAIN) / 20) * np.exp(1j * np.radians(FRD_PHASE))
    fresp = control.FrequencyResponseData(data, w, smooth=True)
    open_loop = fresp * (1 + 1.9 * s) * (1 / s**2)

    def L_func(x: NDArray[np.float64]) -> NDArray[np.complex128]:
        return np.asarray(open_loop(1j * np.asarray(x)), dtype=complex).ravel()

    L = data * (1 + 1.9j * w) / (1j * w) ** 2
    np.testing.assert_allclose(L_func(w), L, rtol=1e-12)
    m = margins_from_response(w, L, True, L_func)
    assert_listed(m.phase_margin_deg, "44.55", "pm")
    gm, pm, _, wg, wp, _ = control.stability_margins(open_loop)
    np.testing.assert_allclose(
        [m.phase_margin_deg, m.phase_margin_freq, m.gain_margin, m.gain_margin_freq],
        [pm, wp, gm, wg],
        rtol=1e-9,
    )
    own = margins_from_response(w, L, True)
    i = int(np.searchsorted(w, wp))
    assert w[i - 1] < own.phase_margin_freq < w[i]
    assert abs(own.phase_margin_deg - 44.55) < 1.0


def test_frd_indexing_gh407() -> None:
    """gh-407: crossings at the first and last interval of short grids. Gain margins: phase
    −180(2ω − 1)° at |L| = 0.6 crosses −180° at ω = 1 and −540° at ω = 2; phase margins:
    |L| = 2 − (2ω − 3)⁴ at −90° is 1 at ω = 1 and 2; stability margin: min |1 + L| = 0.4 at
    ω = 1 and 2. Exact ``L_func`` (the formulas) and, as python-control's FRDs, interpolated."""

    def gm_case(x: NDArray[np.float64]) -> NDArray[np.complex128]:
        x = np.asarray(x)
        return np.asarray(0.6 * np.exp(1j * np.radians(-180 * (2 * x - 1))))

    def pm_case(x: NDArray[np.float64]) -> NDArray[np.complex128]:
        x = np.asarray(x)
        return np.asarray((2 - (2 * x - 3) ** 4) * np.exp(-0.5j * np.pi))

    w = np.linspace(0.99, 2.01, 11)
    m = margins_from_response(w, gm_case(w), True, gm_case)
    np.testing.assert_allclose(m.gain_margins, [1 / 0.6] * 2, rtol=1e-12)
    np.testing.assert_allclose(m.gain_crossings, [1.0, 2.0], rtol=1e-12)
    m = margins_from_response(w, pm_case(w), True, pm_case)
    np.testing.assert_allclose(m.phase_margins, [90.0, 90.0], rtol=1e-12)
    np.testing.assert_allclose(m.phase_crossings, [1.0, 2.0], rtol=1e-12)
    w = np.arange(0.9, 2.1, 0.1)
    m = margins_from_response(w, gm_case(w), True, gm_case)
    np.testing.assert_allclose(1 / m.Ms, 0.4, rtol=1e-9)
    assert min(abs(m.Ms_freq - 1), abs(m.Ms_freq - 2)) < 1e-5
    # interpolated like an FRD (python-control's test: atol 0.01)
    w = np.linspace(0.99, 2.01, 11)
    m = margins_from_response(w, gm_case(w), True)
    np.testing.assert_allclose(m.gain_margins, [1 / 0.6] * 2, atol=0.01)
    np.testing.assert_allclose(m.gain_crossings, [1.0, 2.0], atol=0.01)
    m = margins_from_response(w, pm_case(w), True)
    np.testing.assert_allclose(m.phase_margins, [90.0, 90.0], atol=0.01)
    np.testing.assert_allclose(m.phase_crossings, [1.0, 2.0], atol=0.01)
    w = np.arange(0.9, 2.1, 0.1)
    m = margins_from_response(w, gm_case(w), True)
    np.testing.assert_allclose(1 / m.Ms, 0.4, atol=0.01)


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
