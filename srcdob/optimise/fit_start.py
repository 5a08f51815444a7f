"""Start points of the fit: the convex rational fit, the delay scan, a fallback from the data.

**Rational fit** (:func:`rational_fit`). The model ``P = N(s̃)/(s̃ D(s̃))``, ``s̃ = s/ω₀``,
``N = 1 + a1 s̃ + a2 s̃²``, ``D = d0 + d1 s̃ + d2 s̃² + d3 s̃³`` (the two-inertia structure: a free
integrator, two zeros, relative degree two, normalised by the stiffness) is fitted by
Sanathanan–Koerner iterations: each minimises the linearised relative error
``Σ w |H s̃ D − N|² / |N_prev|²`` over coefficients constrained non-negative (the signs of every
physical two-inertia plant). That is a non-negative least-squares problem in six unknowns,
solved exactly by scipy's Lawson–Hanson NNLS (``scipy.optimize.nnls``; cvxpy solves the same
problem to the same coefficients, ``tests/test_fit_method.py``, about a hundred times slower,
which matters when it runs once per candidate delay).

**Delay scan** (:func:`delay_scan`). The delay is searched from 0 to a bound read from the
data's phase (:func:`delay_bound`): at every candidate on a grid fine enough that the phase at
the top frequency moves by at most :data:`DELAY_STEP_RAD` between candidates, the data are
compensated for the delay (and half a sample for a hold), the rational model is fitted, and the
candidate is scored by the final criterion (the weighted log-magnitude and phase errors) of the
rational model itself — a candidate counts whether or not its coefficients make a physical
plant. The best local minima are refined by the caller.

**Start points from the shape** (:func:`asymptote_starts`): the inertias from the response's
asymptotes, the modes from its extremes (or, when no resonance shows, below and above the
band), beside the rational fit's plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from srcdob.identify import FrequencyData, physical_from_coefficients
from srcdob.params import TwoInertiaParams

__all__ = [
    "DELAY_STEP_RAD",
    "MAX_CANDIDATES",
    "Candidate",
    "asymptote_starts",
    "delay_bound",
    "delay_scan",
    "rational_fit",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

DELAY_STEP_RAD = 0.25  # phase step at the top frequency between candidate delays
MAX_CANDIDATES = 240  # at most this many (a coarser step beyond: a bound of 60 rad at the top)
_SK_ITERATIONS = 12
_SCAN_ITERATIONS = 5


def rational_fit(
    omega: FloatArray, H: ComplexArray, weight: FloatArray, omega0: float,
    iterations: int = _SK_ITERATIONS,
) -> tuple[FloatArray, FloatArray] | None:  # fmt: skip
    """Sanathanan–Koerner iterations: ``(a, d)`` of the scaled rational model, or ``None``."""
    with np.errstate(all="ignore"):  # data of any scale; a failure is None
        return _sk(omega, H, weight, omega0, iterations)


def _sk(
    omega: FloatArray, H: ComplexArray, weight: FloatArray, omega0: float, iterations: int
) -> tuple[FloatArray, FloatArray] | None:
    import scipy.optimize

    s = 1j * omega / omega0
    # the columns of the linearised error H s D − N for x = (a1, a2, d0, d1, d2, d3); b = 1
    cols = np.stack([-s, -(s**2), H * s, H * s**2, H * s**3, H * s**4], axis=1)
    sqrt_w = np.sqrt(weight)
    n_prev = 1.0 + np.abs(s) ** 2  # the first weighting: a zero pair at ω₀, undamped
    x = None
    for _ in range(iterations):
        c = sqrt_w / np.abs(n_prev)
        A = cols * c[:, None]
        A_real = np.concatenate([A.real, A.imag])
        b_real = np.concatenate([c, np.zeros_like(c)])
        scale = np.linalg.norm(A_real, axis=0)
        scale[~(scale > 0)] = 1.0
        if not np.all(np.isfinite(A_real)):
            return None
        try:
            sol, _ = scipy.optimize.nnls(A_real / scale, b_real, maxiter=50 * 6)
        except RuntimeError:  # no convergence within maxiter
            return None
        x_new = np.asarray(sol, dtype=float) / scale
        n_new = 1.0 + x_new[0] * s + x_new[1] * s**2
        if np.any(np.abs(n_new) == 0):
            return None
        done = (
            x is not None and np.max(np.abs(x_new - x) / np.maximum(np.abs(x_new), 1e-300)) < 1e-9
        )
        x, n_prev = x_new, n_new
        if done:
            break
    if x is None:
        return None
    return x[:2], x[2:]


def _rational_response(
    a: FloatArray, d: FloatArray, omega: FloatArray, omega0: float
) -> ComplexArray:
    s = 1j * omega / omega0
    num = 1.0 + a[0] * s + a[1] * s**2
    den = s * (d[0] + d[1] * s + d[2] * s**2 + d[3] * s**3)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(num / den, dtype=complex)


def criterion(
    model: ComplexArray, H: ComplexArray, weights: tuple[FloatArray, FloatArray]
) -> float:
    """``½ Σ (w_m ln²|model/H| + w_p arg²(model/H))`` (inf where the model is not finite)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = model / H
        value = 0.5 * float(
            np.sum(weights[0] * np.log(np.abs(ratio)) ** 2 + weights[1] * np.angle(ratio) ** 2)
        )
    return value if math.isfinite(value) else math.inf


def delay_bound(data: FrequencyData, sample_time: float | None) -> float:
    """The largest delay the data's phase allows, with a margin.

    The phase is unwrapped along frequency from the branch where a two-inertia response
    starts (between −270° and +90° at the lowest frequency: −90° to −180° and noise), less
    the hold's half sample; a two-inertia plant's phase never exceeds 0°, so the delay is at
    most the lag at the top frequency over its ω. A quarter turn is added for noise and a
    missed turn of phase, and the bound is at least half a period of the top frequency."""
    phase = np.unwrap(np.angle(data.H))
    phase -= 2 * np.pi * np.round((phase[0] + np.pi / 2) / (2 * np.pi))
    omega = data.omega
    hold = 0.0 if sample_time is None else 0.5 * sample_time
    lag = -phase - omega * hold
    w_top = float(omega[-1])
    bound = (float(np.max(lag[-max(1, lag.size // 20) :])) + 0.5 * np.pi) / w_top
    return max(bound, 0.5 / float(data.freq_Hz[-1]))


@dataclass(frozen=True)
class Candidate:
    """A scanned delay: its score (the criterion of its rational model) and the physical plant
    its coefficients give (``None``: not a two-inertia plant)."""

    delay: float
    score: float
    plant: TwoInertiaParams | None


def scan_one(
    data: FrequencyData, n: float, weights: tuple[FloatArray, FloatArray], tau: float,
    sample_time: float | None, *, iterations: int = _SCAN_ITERATIONS,
) -> Candidate:  # fmt: skip
    """The rational fit at one delay (data compensated for it and half a sample of hold)."""
    omega = data.omega
    omega0 = float(np.sqrt(omega[0] * omega[-1]))
    hold = 0.0 if sample_time is None else sample_time / 2
    compensated = data.H * np.exp(1j * omega * (tau + hold))
    base = np.maximum(weights[0], weights[1])
    coeffs = rational_fit(omega, compensated, base, omega0, iterations)
    if coeffs is None:
        return Candidate(tau, math.inf, None)
    a, d = coeffs
    score = criterion(_rational_response(a, d, omega, omega0), compensated, weights)
    est = physical_from_coefficients(a, d, n, omega0)
    plant = None if est is None else TwoInertiaParams(n=n, **est)
    return Candidate(tau, score, plant)


def delay_scan(
    data: FrequencyData, n: float, weights: tuple[FloatArray, FloatArray],
    sample_time: float | None, bound: float,
) -> tuple[Candidate, ...]:  # fmt: skip
    """Every candidate delay from 0 to ``bound`` (see the module docstring)."""
    w_top = float(data.omega[-1])
    count = min(max(math.ceil(bound * w_top / DELAY_STEP_RAD), 8), MAX_CANDIDATES) + 1
    return tuple(
        scan_one(data, n, weights, float(tau), sample_time)
        for tau in np.linspace(0.0, bound, count)
    )


def basins(candidates: tuple[Candidate, ...], count: int = 3) -> list[Candidate]:
    """The ``count`` best local minima of the scan's score (finite scores only)."""
    scores = np.array([c.score for c in candidates])
    minima = []
    for i, c in enumerate(candidates):
        if not math.isfinite(c.score):
            continue
        left = scores[i - 1] if i > 0 else math.inf
        right = scores[i + 1] if i + 1 < scores.size else math.inf
        if c.score <= left and c.score <= right:
            minima.append(c)
    minima.sort(key=lambda c: c.score)
    return minima[:count]


def asymptote_starts(data: FrequencyData, n: float) -> list[TwoInertiaParams]:
    """Rough plants from the response's shape: the total inertia from the lowest tenth of the
    band (``|H| ω² ≈ 1/J``), the motor's from the highest tenth, the resonance and
    anti-resonance at the extremes of ``|H| ω²`` between them, 5 % damping. When no resonance
    shows, two hypotheses: the modes below the band (the high band's inertia is the motor's)
    and above it (it is the whole joint's)."""
    omega = data.omega
    g = np.abs(data.H) * omega**2  # 1/inertia seen at each frequency
    m = g.size
    tenth = max(m // 10, 1)
    J_low = 1.0 / float(np.median(g[:tenth]))
    J_high = 1.0 / float(np.median(g[-tenth:]))
    inner = slice(tenth, m - tenth) if m > 2 * tenth + 2 else slice(0, m)
    w_in = omega[inner]
    w_r = float(w_in[int(np.argmax(g[inner]))])
    w_a = float(w_in[int(np.argmin(g[inner]))])
    if J_high < 0.95 * J_low and w_a < w_r:
        shapes = [(J_high, J_low - J_high, w_a)]
    else:
        below = float(omega[0]) / 3  # resonance at 1.4 × this (J_L' = J_M)
        above = 2 * float(omega[-1])
        shapes = [(J_high, J_high, below / math.sqrt(2.0)), (J_high / 2, J_high / 2, above)]
    out = []
    for J_M, JL_guess, wa in shapes:
        JL = max(JL_guess, 1e-3 * J_M)
        out.append(
            TwoInertiaParams(
                J_M=J_M,
                B_M=0.02 * J_M * wa,
                J_L=JL * n**2,
                B_L=0.1 * JL * wa * n**2,
                K=wa**2 * JL,
                n=n,
            )
        )
    return out
