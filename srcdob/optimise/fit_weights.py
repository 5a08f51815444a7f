"""The weights of an identification fit, and the state of one fit while it runs.

Weights: ``γ²/(1 − γ²)`` from the (equivalent) coherence when the data have it
(:func:`coherence_weight`; after the first refinement with the data's ``|H|²`` in it
replaced by the model's, :func:`model_coherence_weight`), else one weight for the magnitude
and one for the phase from the residuals' spread (:func:`spread_weights`);
:func:`find_outliers` marks the points the second pass leaves out. :class:`FitState` holds
what :func:`srcdob.optimise.fit.fit_frequency_response` shares between its stages (not part of
the result).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from srcdob.identify import FrequencyData, coherence_ratio
from srcdob.optimise.fit_problem import FitProblem
from srcdob.optimise.fit_result import Weights

__all__ = [
    "OUTLIER",
    "FitState",
    "coherence_weight",
    "find_outliers",
    "model_coherence_weight",
    "spread_weights",
]

FloatArray = NDArray[np.float64]

_MAX_WEIGHT = 100.0  # γ²/(1 − γ²) at most (γ² = 0.99): an estimated coherence near one says little
_SIGMA_FLOOR = 1e-7  # ln-magnitude / radian spread below which data count as noise-free
OUTLIER = 6.0  # robust standard deviations beyond which a point is left out of the second pass
_OUTLIER_FLOOR = 0.05  # ... and its own error exceeds this (ln or rad: 0.43 dB, 2.9°)


# ---------------------------------------------------------------------------------------------
# weights


def coherence_weight(data: FrequencyData) -> FloatArray | None:
    """``γ²/(1 − γ²)`` per point (at most :data:`_MAX_WEIGHT`), normalised to a mean of one;
    ``None`` when the data have no coherence."""
    if data.coherence is None:
        return None
    return _normalised(coherence_ratio(data.coherence))


def _normalised(ratio: FloatArray) -> FloatArray:
    """``ratio`` capped at :data:`_MAX_WEIGHT` and normalised to a mean of one."""
    w = np.minimum(ratio, _MAX_WEIGHT)
    return np.asarray(w / max(float(np.mean(w)), 1e-300), dtype=float)


def model_coherence_weight(problem: FitProblem, x: FloatArray, coherence: FloatArray) -> FloatArray:
    """:func:`coherence_weight` with the data's ``|H|²`` in it replaced by the model's at ``x``.

    The coherence is ``γ² = |S_uy|²/(S_uu S_yy)``, so ``γ²/(1 − γ²) = |H|² S_uu/S_vv`` holds
    the estimate ``|H|²`` itself: where the noise happened to raise ``|H|``, the point weighs
    more, and a fit weighted so leans toward a larger response (on the knee's multisine logs
    with 1 mrad of angle noise, these weights alone put J_M 0.24 % and J_L, K about 0.5 %
    lower, the mean of 16 fits, many of its standard errors). With the model's
    ``|H_m|²`` in its place the weight is ``|H_m|² S_uu/S_vv``, whose noise is even in the
    angle's noise and no longer correlated with the point's error. (For a log's
    instrumental-variable estimate, :mod:`srcdob.spectral` computes ``S_vv`` with the estimate
    itself, and ``S_vv`` keeps a term ``S_uu |H_IV − H_H1|²`` that depends on the point's error
    wherever feedback biases the H1 estimate; in the closed-loop logs tested, the weights
    there sit at their cap, where it does not matter.)"""
    m = coherence.size
    ln_ratio = problem.residuals(x, (np.ones(m), np.ones(m)))[:m]  # ln|H_m/H|
    ratio = coherence_ratio(coherence) * np.exp(2.0 * np.clip(ln_ratio, -50.0, 50.0))
    return _normalised(np.nan_to_num(ratio, nan=0.0, posinf=_MAX_WEIGHT))


def _pair(base: FloatArray, sm: float, sp: float) -> Weights:
    """Weights ``base/σ²`` for each part, normalised so that the larger is about one (the
    objective is then on the scale of the residuals: noise-free data give a tiny one)."""
    sm, sp = max(sm, _SIGMA_FLOOR), max(sp, _SIGMA_FLOOR)
    top = max(1 / sm**2, 1 / sp**2)
    return base / (sm**2 * top), base / (sp**2 * top)


def spread_weights(problem: FitProblem, x: FloatArray, base: FloatArray) -> Weights:
    """One weight for the magnitude and one for the phase: the inverse residual variances."""
    ones = (np.ones(base.size), np.ones(base.size))
    r = problem.residuals(x, ones)
    m = base.size
    used = base > 0
    sm = float(np.sqrt(np.mean(r[:m][used] ** 2)))
    sp = float(np.sqrt(np.mean(r[m:][used] ** 2)))
    return _pair(base, sm, sp)


def find_outliers(problem: FitProblem, x: FloatArray, weights: Weights) -> NDArray[np.bool_]:
    """Points whose weighted residual (magnitude or phase) exceeds :data:`OUTLIER` robust
    standard deviations and whose own error exceeds :data:`_OUTLIER_FLOOR`; none when more
    than a fifth of the points would be."""
    r = problem.residuals(x, weights)
    m = r.size // 2
    flagged = np.zeros(m, dtype=bool)
    for part, w in zip((r[:m], r[m:]), weights, strict=True):
        used = w > 0
        sigma = 1.4826 * float(np.median(np.abs(part[used]))) if used.any() else 0.0
        raw = np.abs(part) / np.sqrt(np.maximum(w, 1e-300))
        flagged |= used & (np.abs(part) > OUTLIER * sigma) & (raw > _OUTLIER_FLOOR)
    if flagged.sum() > m / 5:
        return np.zeros(m, dtype=bool)
    return flagged


# ---------------------------------------------------------------------------------------------
# the state of one fit


@dataclass
class FitState:
    """The state of one fit while it runs (not part of the result): the problem on all points
    and on the subset ``idx`` of at most ``_SEARCH_POINTS`` (:mod:`srcdob.optimise.fit`),
    spread in log-frequency, that the delay search and the profile use."""

    data: FrequencyData
    problem: FitProblem
    sub: FitProblem
    idx: NDArray[np.intp]
    base: FloatArray
    coherence: FloatArray | None
    noise: tuple[float, float]
    step: int
    delay: float | None
    bound: float
    reference: FloatArray | None = None  # the start of the winning refinement (the bounds)
    # a log's cubic torque term as first fitted and its standard error, when it was not
    # significant and the plant is fitted again without it (``linear``)
    cubic_free: tuple[float, float] | None = None

    @property
    def linear(self) -> bool:
        """Whether a log's cubic torque term was tested and left out (fixed at 0)."""
        return self.cubic_free is not None

    def delay_range(self) -> tuple[float, float]:
        if self.delay is not None:
            return self.delay, self.delay
        return -self.bound, self.bound

    def bounds(
        self, x0: FloatArray, delay: tuple[float, float] | None = None
    ) -> tuple[FloatArray, FloatArray]:
        ref = x0 if self.reference is None else self.reference
        return self.problem.bounds(
            ref, delay=delay or self.delay_range(), fixed_friction=None, linear=self.linear
        )

    def search_weights(self) -> Weights:
        if self.coherence is not None:
            return self.base, self.base
        return _pair(self.base, *self.noise)

    def on_sub(self, weights: Weights) -> Weights:
        return weights[0][self.idx], weights[1][self.idx]
