"""Robustness margins at the plant input: classical, disk (symmetric) and peak sensitivity.

The loop is broken at the motor torque (:func:`srcdob.loops.loop_transfer`), ``S = 1/(1 + L)``.

* Classical margins from the frequency response, crossings refined. The candidates are

  - every gain crossover ``|L| = 1`` and every crossing of the negative real axis (``Im L = 0``,
    ``Re L < 0``) between grid points (sign changes, refined on the exact loop), including the
    low-frequency crossings of loops with integrators;
  - the two ends of the frequency axis, where ``L`` of a real-coefficient loop is real and the
    Nyquist curve, closed by its mirror image ``L(−jω) = conj L(jω)``, crosses the real axis:
    ω = 0 (``s = 0``, or ``z = 1``) when ``L(0)`` is finite — a loop with integrators has
    ``|L(0)| = ∞`` and no crossing there — and the top end, the Nyquist frequency ``π/T_s``
    (``z = −1``) of a digital loop or ``ω → ∞`` (``L(∞) = D``) of a continuous one.  A negative
    real end value ``L_e`` is a phase crossover with gain margin ``−1/L_e`` (at ``k = −1/L(0)``
    the closed loop has a pole at ``s = 0`` / ``z = 1``, at ``k = −1/L(−1)`` one at ``z = −1``);
    ``|L_e| = 1`` (to rounding) is a gain crossover at that end, phase margin 180° for
    ``L_e = 1``, 0° for ``L_e = −1``.

  All are kept in ``phase_margins`` / ``gain_margins`` (ascending frequency; an end is reported
  at frequency 0, ``π/T_s`` or ``inf``); the reported ``phase_margin_deg`` is the one of smallest
  magnitude and the reported ``gain_margin`` the one closest to 1 in log scale (as python-control
  does) — a gain margin below 1 (negative dB) is a gain-reduction margin. No crossing: ``inf``.

  The loop gain may be scaled by any ``k`` in an interval around 1 without losing stability:
  the closed loop can change stability only where ``−1/k`` meets the Nyquist curve, i.e. at the
  gain margins of the real-axis crossings above (crossings of the positive real axis are
  negative ``k``).  Its ends are the two one-sided margins
  :attr:`Margins.gain_margin_upper_dB` (the smallest crossing above 0 dB: how much the loop
  gain may grow, ``inf`` if none) and :attr:`Margins.gain_margin_lower_dB` (the largest
  crossing below 0 dB: how much it may shrink, ``−inf`` if none); every ``k`` strictly between
  them is stable (a crossing that does not change stability only makes them conservative).  A
  requirement "gain margin ≥ g dB" means both, ``upper ≥ g`` and ``lower ≤ −g``, i.e.
  :attr:`Margins.gain_margin_abs_dB` ``= min(upper, −lower) = |gain_margin_dB|`` ``≥ g``.
* Disk margin ``α = 1/‖S − ½‖∞`` (skew 0), disk gain margin ``((1 − α/2)/(1 + α/2),
  (1 + α/2)/(1 − α/2))`` (``(0, inf)`` for α ≥ 2) and disk phase margin ``2 atan(α/2)``.
* ``Ms = ‖S‖∞``, peaks refined by bounded scalar minimisation around the grid maxima, over
  the whole axis: the ends ω = 0 (``L(0)`` finite) and ``ω → ∞`` (``L(∞) = D`` of a continuous
  loop) are candidates too (a strictly proper continuous loop has ``|S| → 1`` as ω → ∞, so
  its ``Ms ≥ 1``: when ``|S| < 1`` at every finite frequency, ``Ms = 1`` at ``Ms_freq = inf``);
  a digital loop's grid ends at the Nyquist frequency, which it includes. The disk margin's
  peak of ``|S − ½|`` likewise.

Unstable closed loop (by eigenvalues, checked first by :func:`margins`): ``stable=False``, the
classical margins and their frequencies ``nan``, ``disk_margin = 0`` (gain margins ``(1, 1)``,
0 dB, phase 0°), ``Ms = inf``; the crossing lists are still filled for diagnosis.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.optimize
from numpy.typing import ArrayLike, NDArray

from srcdob.controllers import Controller
from srcdob.errors import InputError
from srcdob.loops import closed_loop, loop_transfer
from srcdob.params import Implementation, TwoInertiaParams
from srcdob.plant import StateSpace, frequency_grid

__all__ = [
    "Margins",
    "analysis_grid",
    "loop_end_value",
    "margins",
    "margins_from_response",
    "margins_of_loop",
]

LoopFunction = Callable[[NDArray[np.float64]], NDArray[np.complex128]]


@dataclass(frozen=True)
class Margins:
    """Stability margins of a loop broken at the plant input (see the module docstring).

    Frequencies in rad/s; ``phase_crossings`` are the gain-crossover frequencies (where the phase
    margins are read) and ``gain_crossings`` the phase-crossover frequencies.
    """

    stable: bool
    gain_margin: float
    gain_margin_dB: float
    gain_margin_freq: float
    phase_margin_deg: float
    phase_margin_freq: float
    disk_margin: float
    disk_margin_freq: float
    disk_gain_margin: tuple[float, float]
    disk_gain_margin_dB: tuple[float, float]
    disk_phase_margin_deg: float
    Ms: float
    Ms_freq: float
    gain_margins: tuple[float, ...] = ()
    gain_crossings: tuple[float, ...] = ()
    phase_margins: tuple[float, ...] = ()
    phase_crossings: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.stable and not self.disk_margin >= 0:
            raise InputError("disk_margin", self.disk_margin, "must be >= 0")

    @property
    def gain_margin_upper_dB(self) -> float:
        """Gain-increase margin in dB (> 0): the smallest phase-crossover margin above 1;
        ``inf`` without one, ``nan`` for an unstable loop."""
        if not self.stable:
            return math.nan
        return _db(min((g for g in self.gain_margins if g > 1), default=math.inf))

    @property
    def gain_margin_lower_dB(self) -> float:
        """Gain-reduction margin in dB (< 0): the largest phase-crossover margin below 1
        (a loop with integrators and a low-frequency phase crossover goes unstable when its
        gain falls by this much); ``−inf`` without one, ``nan`` for an unstable loop."""
        if not self.stable:
            return math.nan
        return _db(max((g for g in self.gain_margins if g < 1), default=0.0))

    @property
    def gain_margin_abs_dB(self) -> float:
        """``min(upper, −lower)`` in dB, equal to ``|gain_margin_dB|``: the margin against a
        gain change in either direction (what a constraint "GM ≥ g dB" bounds)."""
        return min(self.gain_margin_upper_dB, -self.gain_margin_lower_dB)

    def as_dict(self) -> dict[str, object]:
        """Plain mapping (tuples as lists) for JSON output, with the one-sided gain margins."""
        out: dict[str, object] = {
            key: list(value) if isinstance(value, tuple) else value
            for key, value in self.__dict__.items()
        }
        out["gain_margin_upper_dB"] = self.gain_margin_upper_dB
        out["gain_margin_lower_dB"] = self.gain_margin_lower_dB
        return out


def _db(x: float) -> float:
    if x == 0:
        return -math.inf
    return 20 * math.log10(x) if math.isfinite(x) else math.inf


def _disk(alpha: float) -> tuple[tuple[float, float], tuple[float, float], float]:
    a = alpha / 2
    low = max((1 - a) / (1 + a), 0.0)
    high = (1 + a) / (1 - a) if a < 1 else math.inf
    return (low, high), (_db(low), _db(high)), math.degrees(2 * math.atan(a))


def _bracket(f: Callable[[float], float], lo: float, hi: float, flo: float, fhi: float) -> float:
    """Root of ``f`` in log-frequency between grid points (secant fallback without a callable)."""
    if flo == 0:
        return lo
    if fhi == 0:
        return hi
    try:
        x = scipy.optimize.brentq(
            lambda u: f(math.exp(u)), math.log(lo), math.log(hi), xtol=1e-13, rtol=1e-12
        )
        return math.exp(x)
    except ValueError:  # no sign change for the exact function: keep the interpolated point
        t = flo / (flo - fhi)
        return math.exp(math.log(lo) + t * (math.log(hi) - math.log(lo)))


def _interp(omega: NDArray[np.float64], L: NDArray[np.complex128]) -> LoopFunction:
    """Interpolation of ``L`` in log frequency: log-magnitude and unwrapped phase linearly."""
    u = np.log(omega)
    logmag = np.log(np.abs(L))
    phase = np.unwrap(np.angle(L))

    def f(w: NDArray[np.float64]) -> NDArray[np.complex128]:
        x = np.log(np.asarray(w, dtype=float))
        return np.asarray(np.exp(np.interp(x, u, logmag) + 1j * np.interp(x, u, phase)))

    return f


def _peak(
    g: Callable[[NDArray[np.complex128]], NDArray[np.float64]],
    omega: NDArray[np.float64],
    L: NDArray[np.complex128],
    L_func: LoopFunction | None,
) -> tuple[float, float]:
    """Maximum over frequency of ``g(L)``, refined around the three largest grid maxima."""
    values = g(L)
    interior = np.flatnonzero((values[1:-1] >= values[:-2]) & (values[1:-1] >= values[2:])) + 1
    candidates = [*interior[np.argsort(values[interior])[::-1][:3]], int(np.argmax(values))]
    best_value, best_freq = float(values.max()), float(omega[np.argmax(values)])
    for i in candidates:
        lo, hi = omega[max(i - 1, 0)], omega[min(i + 1, omega.size - 1)]
        if lo == hi:
            continue
        if L_func is not None:
            func = L_func

            def objective(u: float, func: LoopFunction = func) -> float:
                return -float(g(func(np.array([math.exp(u)])))[0])

            res = scipy.optimize.minimize_scalar(
                objective,
                bounds=(math.log(lo), math.log(hi)),
                method="bounded",
                options={"xatol": 1e-10},
            )
            value, freq = -float(res.fun), math.exp(float(res.x))
        else:  # parabola through the three grid points in log frequency (Newton form)
            j = min(max(i, 1), omega.size - 2)
            x0, x1, x2 = (math.log(float(omega[k])) for k in (j - 1, j, j + 1))
            y0, y1, y2 = (float(values[k]) for k in (j - 1, j, j + 1))
            d1, d2 = (y1 - y0) / (x1 - x0), (y2 - y1) / (x2 - x1)
            c2 = (d2 - d1) / (x2 - x0)
            if c2 >= 0:
                continue
            xv = min(max(0.5 * (x0 + x1) - d1 / (2 * c2), x0), x2)
            value, freq = y0 + (xv - x0) * (d1 + c2 * (xv - x1)), math.exp(xv)
        if value > best_value:
            best_value, best_freq = value, freq
    return best_value, best_freq


# |L| = 1 at an end of the frequency axis (relative, rounding only)
_AT_END = 1e-12
# (x0 I − A) singular to working precision (σ_min/σ_max of the balanced matrix): L has a pole there
_SINGULAR = 1e-12


def _end_value(name: str, value: complex | None) -> float | None:
    """An end-of-axis value of ``L`` as a real number; ``None`` when not given or infinite."""
    if value is None:
        return None
    v = complex(value)
    if math.isnan(v.real) or math.isnan(v.imag):
        raise InputError(name, value, "must be a number, inf (a pole of L there) or None")
    if math.isinf(v.real) or math.isinf(v.imag):
        return None
    if abs(v.imag) > 1e-9 * abs(v):
        raise InputError(name, value, "must be real (L of a real-coefficient loop is real there)")
    return v.real


def _end_phase_margin(value: float) -> float:
    """Phase margin of a gain crossover at an end of the axis, where ``L = ±1``."""
    return 180.0 if value > 0 else 0.0


def margins_from_response(
    omega: ArrayLike,
    L: ArrayLike,
    stable: bool,
    L_func: LoopFunction | None = None,
    nyquist: float | None = None,
    *,
    L0: complex | None = None,
    L_inf: complex | None = None,
) -> Margins:
    """Margins from ``L`` sampled on an increasing grid ``omega`` (rad/s, > 0).

    ``L_func`` (vectorised ``omega -> L``) evaluates the loop exactly to refine crossings and
    peaks; without it they are interpolated (log-magnitude and phase in log frequency; parabola
    for peaks). The ends of the axis (module docstring) are candidates when their values are
    known:

    * ``L0``: ``L`` at ω = 0 (``s = 0``, ``z = 1``), real and finite; ``None`` (or ``inf``) when
      it is not known or infinite (integrators): then ω = 0 is no candidate;
    * ``nyquist``: ``π/T_s`` of a digital loop; when the grid ends there (to 1e-9 relative) its
      last sample is ``L(−1)``, real: negative, a phase crossover; ``|L| = 1``, a gain crossover;
    * ``L_inf``: ``lim L(jω)`` as ω → ∞ of a continuous loop (its feedthrough ``D``), real;
      a crossing there is reported at frequency ``inf``.

    ``stable`` is the closed loop's verdict by eigenvalues (see the module docstring). The grid
    must reach below and above every interior crossing: none is searched between ω = 0 and
    ``omega[0]`` or beyond ``omega[-1]``.
    """
    w = np.asarray(omega, dtype=float)
    H = np.asarray(L, dtype=complex)
    if w.ndim != 1 or w.shape != H.shape or w.size < 3:
        raise InputError("omega", w.shape, "omega and L must be 1-D of the same length >= 3")
    if not np.all(np.diff(w) > 0) or w[0] <= 0:
        raise InputError("omega", "grid", "must be positive and strictly increasing")
    low = _end_value("L0", L0)
    high = _end_value("L_inf", L_inf)
    if high is not None and nyquist is not None:
        raise InputError("L_inf", L_inf, "is the limit ω → ∞ of a continuous loop (nyquist given)")
    func = L_func if L_func is not None else _interp(w, H)

    def scalar(x: float) -> complex:
        return complex(func(np.array([x]))[0])

    at_nyquist = nyquist is not None and w[-1] >= nyquist * (1 - 1e-9)
    # gain crossovers |L| = 1 -> phase margins
    logmag = np.log(np.abs(H))
    if at_nyquist and abs(logmag[-1]) <= _AT_END:
        logmag[-1] = 0.0  # |L(−1)| = 1: a crossover at the end of the axis
    phase_crossings, phase_margins = [], []
    if low is not None and abs(abs(low) - 1) <= _AT_END:
        phase_crossings.append(0.0)
        phase_margins.append(_end_phase_margin(low))
    for i in np.flatnonzero(np.sign(logmag[:-1]) * np.sign(logmag[1:]) <= 0):
        if logmag[i] == 0 and i > 0:
            continue  # counted with the previous interval
        wc = _bracket(lambda x: math.log(abs(scalar(x))), w[i], w[i + 1], logmag[i], logmag[i + 1])
        if at_nyquist and wc == w[-1]:
            pm = _end_phase_margin(float(H[-1].real))  # L(−1) is real
        else:
            pm = math.degrees(np.angle(-scalar(wc)))  # 180° + ∠L wrapped to (−180°, 180°]
        phase_crossings.append(wc)
        phase_margins.append(pm)
    if high is not None and abs(abs(high) - 1) <= _AT_END:
        phase_crossings.append(math.inf)
        phase_margins.append(_end_phase_margin(high))
    # phase crossovers on the negative real axis -> gain margins
    im = H.imag
    last = w.size - 2 if at_nyquist else w.size - 1
    gain_crossings, gain_margins = [], []
    if low is not None and low < 0:
        gain_crossings.append(0.0)
        gain_margins.append(-1.0 / low)
    for i in np.flatnonzero(np.sign(im[:last]) * np.sign(im[1 : last + 1]) <= 0):
        if im[i] == 0 and i > 0:
            continue
        if H[i].real >= 0 and H[i + 1].real >= 0:
            continue
        wg = _bracket(lambda x: scalar(x).imag, w[i], w[i + 1], im[i], im[i + 1])
        value = scalar(wg)
        if value.real < 0:
            gain_crossings.append(wg)
            gain_margins.append(-1.0 / value.real)
    if at_nyquist and H[-1].real < 0:
        gain_crossings.append(float(w[-1]))
        gain_margins.append(-1.0 / float(H[-1].real))
    if high is not None and high < 0:
        gain_crossings.append(math.inf)
        gain_margins.append(-1.0 / high)

    if phase_margins:
        k = int(np.argmin(np.abs(phase_margins)))
        pm, pm_freq = phase_margins[k], phase_crossings[k]
    else:
        pm, pm_freq = math.inf, math.nan
    if gain_margins:
        k = int(np.argmin(np.abs(np.log(gain_margins))))
        gm, gm_freq = gain_margins[k], gain_crossings[k]
    else:
        gm, gm_freq = math.inf, math.nan

    Ms, Ms_freq = _peak(lambda x: 1.0 / np.abs(1.0 + x), w, H, L_func)
    worst, dm_freq = _peak(lambda x: np.abs((1.0 - x) / (2.0 * (1.0 + x))), w, H, L_func)
    # the ends of the axis are part of it: a strictly proper continuous loop has |S| → 1 as
    # ω → ∞ (L_inf = 0), which is its peak when |S| < 1 at every finite frequency
    for end, at in ((low, 0.0), (high, math.inf)):
        if end is None or end == -1.0:
            continue
        if 1.0 / abs(1.0 + end) > Ms:
            Ms, Ms_freq = 1.0 / abs(1.0 + end), at
        if abs((1.0 - end) / (2.0 * (1.0 + end))) > worst:
            worst, dm_freq = abs((1.0 - end) / (2.0 * (1.0 + end))), at
    alpha = 1.0 / worst
    common = {
        "gain_margins": tuple(gain_margins),
        "gain_crossings": tuple(gain_crossings),
        "phase_margins": tuple(phase_margins),
        "phase_crossings": tuple(phase_crossings),
    }
    if not stable:
        nan = math.nan
        return Margins(
            False,
            nan,
            nan,
            nan,
            nan,
            nan,
            0.0,
            dm_freq,
            (1.0, 1.0),
            (0.0, 0.0),
            0.0,
            math.inf,
            Ms_freq,
            **common,
        )
    dgm, dgm_db, dpm = _disk(alpha)
    return Margins(
        True,
        gm,
        _db(gm),
        gm_freq,
        pm,
        pm_freq,
        alpha,
        dm_freq,
        dgm,
        dgm_db,
        dpm,
        Ms,
        Ms_freq,
        **common,
    )


@lru_cache(maxsize=1024)
def _plant_grid(
    plant: TwoInertiaParams, impl: Implementation | None, n: int
) -> NDArray[np.float64]:
    """:func:`srcdob.plant.frequency_grid`, cached (robustness asks for the same plant samples
    design after design); read-only."""
    grid = frequency_grid(plant, impl, n)
    grid.setflags(write=False)
    return grid


def analysis_grid(
    ctrl: Controller, plant: TwoInertiaParams, impl: Implementation | None, n: int = 800
) -> NDArray[np.float64]:
    """The plant's grid (:func:`srcdob.plant.frequency_grid`) widened to the controller's
    corners (ω_C/100 to 10·ω_Q), capped at Nyquist for a digital loop."""
    grid = _plant_grid(plant, impl, n)
    corners = [ctrl.omega_C, *([ctrl.omega_Q] if ctrl.omega_Q is not None else [])]
    lo, hi = min(grid[0], min(corners) / 100), max(grid[-1], 10 * max(corners))
    if impl is not None:
        hi = min(hi, math.pi / impl.sample_time)
    extra = np.geomspace(lo, hi, n // 4)
    return np.unique(np.concatenate([grid, extra]))


def loop_end_value(loop: StateSpace, end: str) -> float | None:
    """``L`` of a SISO loop at an end of the frequency axis, ``None`` where it has a pole.

    ``end``: ``"low"`` — ω = 0, ``s = 0`` or ``z = 1``; ``"high"`` — ``z = −1`` (the Nyquist
    frequency) of a discrete loop, ``ω → ∞`` of a continuous one (``L(∞) = D``, always finite).
    The value is ``C (x₀ I − A)⁻¹ B + D``, real; ``None`` when ``x₀ I − A`` is singular to
    working precision (σ_min ≤ 1e-12 σ_max after balancing): ``A`` has an eigenvalue at ``x₀``,
    e.g. an integrator, and ``|L(x₀)| = ∞``. The threshold sits well above the rounding of a
    structural integrator (σ_min/σ_max ≤ 1e-18 on the knee's loops); a genuine pole within
    about 1e-12 ``‖A‖`` of ``x₀`` counts as one at ``x₀``. An eigenvalue at ``x₀`` that ``L``
    does not show (an uncontrollable or unobservable mode) also gives ``None``; such a mode
    stays a closed-loop pole at ``x₀`` for every gain, on the stability boundary, so it never
    occurs in a loop whose closed loop is asymptotically stable — the only loops whose margins
    count.
    """
    if loop.B.shape[1] != 1 or loop.C.shape[0] != 1:
        raise InputError("loop", loop.D.shape, "must be SISO (one input, one output)")
    if end not in ("low", "high"):
        raise InputError("end", end, "must be 'low' or 'high'")
    D = float(loop.D[0, 0])
    if end == "high" and loop.dt is None:
        return D
    # s = 0; z = 1 or z = −1
    x0 = 0.0 if loop.dt is None else {"low": 1.0, "high": -1.0}[end]
    n = loop.A.shape[0]
    if n == 0:
        return D
    T = x0 * np.eye(n) - loop.A
    balanced, _ = scipy.linalg.matrix_balance(T, permute=False)
    sv = np.linalg.svd(balanced, compute_uv=False)
    if not sv[-1] > _SINGULAR * sv[0]:
        return None
    return float((loop.C @ np.linalg.solve(T, loop.B))[0, 0]) + D


def margins_of_loop(loop: StateSpace, omega: ArrayLike, stable: bool | None = None) -> Margins:
    """Margins of the SISO loop transfer ``loop`` (continuous, or discrete with ``dt``) under
    unity negative feedback, ``S = 1/(1 + L)``: :func:`margins_from_response` on ``omega`` with
    ``L`` evaluated exactly (crossings and peaks refined) and the ends of the axis from the
    state space (:func:`loop_end_value`): ``L(0)`` when finite, ``L(∞) = D`` of a continuous
    loop, ``L(−1)`` at the Nyquist frequency ``π/dt`` of a discrete one (appended to ``omega``
    when the grid stops short of it; dropped when ``L`` has a pole at ``z = −1``).

    ``stable``: the closed loop's verdict if known; by default the eigenvalues of the unity
    feedback loop ``A − B C/(1 + D)`` (:meth:`srcdob.plant.StateSpace.is_stable`; an ill-posed
    loop, ``D = −1``, is not stable).
    """
    low, high = loop_end_value(loop, "low"), loop_end_value(loop, "high")
    w = np.asarray(omega, dtype=float)
    if w.ndim != 1 or w.size == 0:
        raise InputError("omega", w.shape, "must be a 1-D grid")
    nyquist = None
    if loop.dt is not None:
        nyquist = math.pi / loop.dt
        if w[-1] > nyquist * (1 + 1e-9):
            why = f"beyond the Nyquist frequency π/dt = {nyquist}"
            raise InputError("omega", float(w[-1]), why)
        if high is None:  # a pole at z = −1: L is unbounded at Nyquist, no crossing there
            w = w[w < nyquist * (1 - 1e-9)]
        elif w[-1] < nyquist * (1 - 1e-9):
            w = np.append(w, nyquist)
    if stable is None:
        stable = _unity_feedback_stable(loop)

    def L_func(x: NDArray[np.float64]) -> NDArray[np.complex128]:
        return np.asarray(loop.freqresp(x)[0, 0])

    return margins_from_response(
        w, L_func(w), stable, L_func, nyquist, L0=low, L_inf=high if loop.dt is None else None
    )


def _unity_feedback_stable(loop: StateSpace) -> bool:
    """Asymptotic stability of ``u = r − y`` around the SISO ``loop``."""
    gain = 1.0 + float(loop.D[0, 0])
    if gain == 0:
        return False
    A = loop.A - loop.B @ loop.C / gain
    closed = StateSpace(A, loop.B, loop.C, loop.D, loop.dt, ("r",), ("y",), loop.states)
    return closed.is_stable()


def margins(
    ctrl: Controller,
    plant: TwoInertiaParams,
    impl: Implementation | None,
    omega: ArrayLike | None = None,
) -> Margins:
    """Margins of ``ctrl`` on the true ``plant`` (digital with ``impl``, ideal with ``None``):
    stability by closed-loop eigenvalues first, then :func:`margins_of_loop` of
    :func:`srcdob.loops.loop_transfer` on ``omega`` (default :func:`analysis_grid`), ``L``
    evaluated exactly at the refined frequencies.  The knee's loops have integrators (the
    plant's rigid-body mode, the controller's integral action), so ω = 0 is no candidate
    there; the top end is (Nyquist, or ``L(∞) = 0`` of the ideal loop)."""
    stable = closed_loop(ctrl, plant, impl).is_stable
    w = analysis_grid(ctrl, plant, impl) if omega is None else np.asarray(omega, dtype=float)
    return margins_of_loop(loop_transfer(ctrl, plant, impl), w, stable)
