"""Robustness margins at the plant input: classical, disk (symmetric) and peak sensitivity.

The loop is broken at the motor torque (:func:`srcdob.loops.loop_transfer`), ``S = 1/(1 + L)``.

* Classical margins from the frequency response, crossings refined: every gain crossing
  (``|L| = 1``) and every crossing of the negative real axis (``Im L = 0``, ``Re L < 0``,
  including the Nyquist frequency of a digital loop and low-frequency crossings of loops with
  integrators) is kept in ``phase_margins`` / ``gain_margins``; the reported ``phase_margin_deg`` is
  the one of smallest magnitude and the reported ``gain_margin`` the one closest to 1 in
  log scale (as python-control does) — a gain margin below 1 (negative dB) is a gain-reduction
  margin. No crossing: ``inf``.  The two one-sided margins are
  :attr:`Margins.gain_margin_upper_dB` (the smallest crossing above 0 dB: how much the loop
  gain may grow, ``inf`` if none) and :attr:`Margins.gain_margin_lower_dB` (the largest
  crossing below 0 dB: how much it may shrink, ``−inf`` if none); a requirement "gain margin
  ≥ g dB" means both, ``upper ≥ g`` and ``lower ≤ −g``, i.e. :attr:`Margins.gain_margin_abs_dB`
  ``= min(upper, −lower) = |gain_margin_dB| ≥ g``.
* Disk margin ``α = 1/‖S − ½‖∞`` (skew 0), disk gain margin ``((1 − α/2)/(1 + α/2),
  (1 + α/2)/(1 − α/2))`` (``(0, inf)`` for α ≥ 2) and disk phase margin ``2 atan(α/2)``.
* ``Ms = ‖S‖∞``, peaks refined by bounded scalar minimisation around the grid maxima.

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
from srcdob.plant import frequency_grid

__all__ = ["Margins", "analysis_grid", "margins", "margins_from_response"]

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


def margins_from_response(
    omega: ArrayLike,
    L: ArrayLike,
    stable: bool,
    L_func: LoopFunction | None = None,
    nyquist: float | None = None,
) -> Margins:
    """Margins from ``L`` sampled on an increasing grid ``omega`` (rad/s, > 0).

    ``L_func`` (vectorised ``omega -> L``) evaluates the loop exactly to refine crossings and
    peaks; without it they are interpolated (log-magnitude and phase in log frequency; parabola
    for peaks). ``nyquist``: ``π/T_s`` of a digital loop (``L`` is real there; a negative value is
    a phase crossover).
    """
    w = np.asarray(omega, dtype=float)
    H = np.asarray(L, dtype=complex)
    if w.ndim != 1 or w.shape != H.shape or w.size < 3:
        raise InputError("omega", w.shape, "omega and L must be 1-D of the same length >= 3")
    if not np.all(np.diff(w) > 0) or w[0] <= 0:
        raise InputError("omega", "grid", "must be positive and strictly increasing")
    func = L_func if L_func is not None else _interp(w, H)

    def scalar(x: float) -> complex:
        return complex(func(np.array([x]))[0])

    # gain crossovers |L| = 1 -> phase margins
    logmag = np.log(np.abs(H))
    phase_crossings, phase_margins = [], []
    for i in np.flatnonzero(np.sign(logmag[:-1]) * np.sign(logmag[1:]) <= 0):
        if logmag[i] == 0 and i > 0:
            continue  # counted with the previous interval
        wc = _bracket(lambda x: math.log(abs(scalar(x))), w[i], w[i + 1], logmag[i], logmag[i + 1])
        pm = math.degrees(np.angle(-scalar(wc)))  # 180° + ∠L wrapped to (−180°, 180°]
        phase_crossings.append(wc)
        phase_margins.append(pm)
    # phase crossovers on the negative real axis -> gain margins
    im = H.imag
    at_nyquist = nyquist is not None and w[-1] >= nyquist * (1 - 1e-9)
    last = w.size - 2 if at_nyquist else w.size - 1
    gain_crossings, gain_margins = [], []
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


def margins(
    ctrl: Controller,
    plant: TwoInertiaParams,
    impl: Implementation | None,
    omega: ArrayLike | None = None,
) -> Margins:
    """Margins of ``ctrl`` on the true ``plant`` (digital with ``impl``, ideal with ``None``):
    stability by closed-loop eigenvalues first, then :func:`margins_from_response` with ``L``
    evaluated exactly at the refined frequencies."""
    stable = closed_loop(ctrl, plant, impl).is_stable
    w = analysis_grid(ctrl, plant, impl) if omega is None else np.asarray(omega, dtype=float)
    L_sys = loop_transfer(ctrl, plant, impl)

    def L_func(x: NDArray[np.float64]) -> NDArray[np.complex128]:
        return np.asarray(L_sys.freqresp(x)[0, 0])

    nyquist = math.pi / impl.sample_time if impl is not None else None
    return margins_from_response(w, L_func(w), stable, L_func, nyquist)
