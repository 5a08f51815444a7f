"""The fit's self-check: does the fitted model explain the data?

Each test gives a :class:`CheckOutcome`; the fit passes when every one does (:class:`SelfCheck`):

* **noise** — the noise the data imply, from the data alone: the roughness of the residuals
  along frequency, their second differences (white noise of standard deviation σ gives
  ``√6 σ``; a smooth misfit almost none), robustly (1.4826 × the median absolute value) and
  locally (over :data:`WINDOW` points either side: the noise of a log's estimate grows tenfold
  across its band); for a log's Welch estimate on every third bin (the Hann window correlates
  neighbours). Below :data:`NOISE_FLOOR` the floor is used (noise-free data).
* **residuals** — the fit's residuals in units of that noise: rms at most :data:`RATIO_LIMIT`
  for the magnitude and the phase (about 1 for a model that explains the data, whatever the
  noise; a misfit that is smooth along frequency, the way a wrong model fails, is not rough),
  or within :data:`TOLERANCE_DB` and :data:`TOLERANCE_DEG` rms: a systematic error that small
  is the estimator's (a chirp's H1 has about 0.02 dB and 0.2°; leakage near a sharp resonance),
  not a wrong plant's.
* **noise** (usable) — that noise at most 3 dB and 20° at the median: beyond, the data are
  mostly noise whatever a fit's standard errors say.
* **structure** — a Wald–Wolfowitz runs test on the signs of each residual along frequency:
  too few runs (``z`` below :data:`RUNS_Z`) is structure the model leaves; not applied to a
  residual within the tolerance.
* **held out** — a quarter of the points (every fourth, across the band) left out, the model
  refitted on the rest and asked to reproduce them within :data:`RATIO_LIMIT` of the noise.
* **determined** — J_M, J_L and K with relative standard errors at most
  :data:`srcdob.optimise.fit_summary.POORLY_DETERMINED` (B_M and B_L may be poorly determined: a
  warning).
* **linear torque** (a log) — the cubic distortion term of :mod:`srcdob.spectral` within 3
  standard errors of zero or below 0.01: a saturating drive or a clipped torque scales the
  whole response (every parameter alike, undetectably) and shows only in its distortion.
* **converged** — IPOPT's status; **delay** — not at the search's bound.
* **open loop** (a log without an excitation column) — no feedback found above the fitted
  band (:func:`srcdob.spectral.feedback_test`); with feedback the H1 estimate is biased.

Points left out as outliers and points of a down-weighted band take no part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "NOISE_FLOOR",
    "RATIO_LIMIT",
    "RUNS_Z",
    "CheckOutcome",
    "SelfCheck",
    "data_noise",
    "local_noise",
    "runs_z",
    "standardised",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
BoolArray = NDArray[np.bool_]

NOISE_FLOOR = 1e-4  # ln-magnitude (0.0009 dB) and radian (0.006°) noise below which data are exact
RATIO_LIMIT = 1.5  # residual rms in units of the data's noise
RUNS_Z = -4.0  # runs test: fewer runs than this many standard deviations below the mean fail
WINDOW = 10  # points either side over which the residuals' roughness is the local noise
TOLERANCE_DB = 0.1  # a misfit within 0.1 dB ...
TOLERANCE_DEG = 1.0  # ... and 1° rms passes whatever the noise (an estimator's own bias)
TOLERANCE_LN = TOLERANCE_DB * math.log(10) / 20
TOLERANCE_RAD = math.radians(TOLERANCE_DEG)


@dataclass(frozen=True)
class CheckOutcome:
    """One test of the self-check: its name, whether it passed, what it measured."""

    name: str
    passed: bool
    detail: str


@dataclass(frozen=True)
class SelfCheck:
    """The self-check: every outcome, and what to try when one failed."""

    outcomes: tuple[CheckOutcome, ...]
    advice: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        return all(o.passed for o in self.outcomes)

    @property
    def failures(self) -> tuple[CheckOutcome, ...]:
        return tuple(o for o in self.outcomes if not o.passed)


def data_noise(H: ComplexArray, weight: FloatArray | None, step: int = 1) -> tuple[float, float]:
    """``(σ_mag, σ_phase)``: the noise of ``ln|H|`` and of the phase (rad) the data imply
    (see the module docstring), in units of ``1/√weight`` when weighted."""
    idx = np.arange(0, H.size, step)
    if idx.size < 4:
        idx = np.arange(H.size)
    h = H[idx]
    ln = np.log(np.abs(h))
    d2_mag = ln[2:] - 2 * ln[1:-1] + ln[:-2]
    inc = np.angle(h[1:] / h[:-1])
    d2_ph = inc[1:] - inc[:-1]
    scale = np.ones(d2_mag.size) if weight is None else np.sqrt(weight[idx][1:-1])
    out = []
    for d2 in (d2_mag, d2_ph):
        value = 1.4826 * float(np.median(np.abs(d2) * scale)) / math.sqrt(6.0)
        out.append(value if math.isfinite(value) else math.inf)
    return out[0], out[1]


def runs_z(values: FloatArray) -> float:
    """The Wald–Wolfowitz runs statistic of the signs of ``values`` (zeros dropped): ``z``
    of the number of runs against its mean under independence (0 when undefined)."""
    signs = np.sign(values[values != 0])
    n = signs.size
    n1 = int(np.sum(signs > 0))
    n2 = n - n1
    if n1 == 0 or n2 == 0 or n < 3:
        return 0.0
    runs = 1 + int(np.sum(signs[1:] != signs[:-1]))
    mean = 2.0 * n1 * n2 / n + 1.0
    var = 2.0 * n1 * n2 * (2.0 * n1 * n2 - n) / (n * n * (n - 1.0))
    return (runs - mean) / math.sqrt(var) if var > 0 else 0.0


def standardised(
    ratio: ComplexArray, weight: FloatArray | None, noise: tuple[float, float]
) -> tuple[FloatArray, FloatArray]:
    """The residuals ``ln|ratio|`` and ``arg(ratio)`` in units of the data's noise."""
    scale = np.ones(ratio.size) if weight is None else np.sqrt(weight)
    sm, sp = (max(x, NOISE_FLOOR) for x in noise)
    return (
        np.asarray(np.log(np.abs(ratio)) * scale / sm, dtype=float),
        np.asarray(np.angle(ratio) * scale / sp, dtype=float),
    )


def local_noise(values: FloatArray, half: int = WINDOW) -> FloatArray:
    """Per point, the noise of ``values`` (in order along frequency) from their second
    differences over ``half`` points either side (see the module docstring), at least
    :data:`NOISE_FLOOR`."""
    from numpy.lib.stride_tricks import sliding_window_view

    m = values.size
    if m < 5:
        return np.full(m, NOISE_FLOOR)
    d2 = np.abs(values[2:] - 2 * values[1:-1] + values[:-2])
    a = np.concatenate([d2[:1], d2, d2[-1:]])
    width = min(2 * half + 1, m)
    pad = width // 2
    padded = np.concatenate([np.full(pad, np.nan), a, np.full(width - 1 - pad, np.nan)])
    windows = sliding_window_view(padded, width)
    med = np.nanmedian(windows, axis=1)
    return np.asarray(np.maximum(1.4826 * med / math.sqrt(6.0), NOISE_FLOOR), dtype=float)


def rms(x: FloatArray) -> float:
    return float(np.sqrt(np.mean(x**2))) if x.size else 0.0
