"""The tools of python-control's margin suite held against srcdob (tests/test_margins_pc_*.py).

How a listed value is met (:func:`check`, :func:`listed_tolerance`), python-control systems as
srcdob loops (:func:`as_loop`), the closed-loop verdicts by eigenvalues, and the independent
references: transfer functions from their factors in 50-digit mpmath, and the listed values
that are not right with the value srcdob is held to instead (:data:`CORRECTED`). The module
docstring of tests/test_margins_pc_suite.py says how the numbers are compared.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from decimal import Decimal
from typing import Any

import control
import numpy as np
from mpmath import mp
from numpy.typing import NDArray

from srcdob.margins import Margins, margins_of_loop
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


FIELDS = ("gm", "pm", "sm", "wg", "wp", "ws")
