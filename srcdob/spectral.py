"""A time log's frequency response: H1 or instrumental variable, friction regressor, feedback test.

:func:`log_response` turns an excitation log (:class:`srcdob.identify.TimeLog`) into the
:class:`srcdob.identify.FrequencyData` that the fit takes, with Welch-averaged spectra (Hann
window, half overlap, linear detrend per segment):

* **the estimate**: ``H = S_zy / S_zu`` with the instrument ``z`` = the log's ``excitation``
  column when it has one (the signal that drives the test and that the loop's noise does not
  affect: an instrumental-variable estimate, unbiased under feedback), else the torque itself
  (``z = u``: the H1 estimate ``S_uy/S_uu``, unbiased in open loop only). Bins at and above
  Nyquist, the zero frequency and bins where the instrument's spectrum is more than 40 dB below
  its peak are left out.
* **its precision**, as an equivalent coherence: the variance of ``H`` relative to ``|H|²`` is
  ``S_zz S_vv / (N |S_zu|² |H|²)`` with ``v = y − H u`` (``S_vv = S_yy − 2 Re(H* S_uy) +
  |H|² S_uu``); the weight ``w`` is its inverse up to the segment count and ``γ² = w/(1 + w)``,
  which for ``z = u`` is exactly the ordinary coherence ``|S_uy|²/(S_uu S_yy)``.
* **a torque that does not act linearly**: the cube of the torque, ``c = u³/mean(u²)`` less its
  projection on ``u`` (the distortion alone), as one more input, ``θ_M = P (u + a c) + …``:
  ``a`` (dimensionless) is zero for a linear drive and negative for one that saturates
  (``G_c = S_zc/S_zu``, :attr:`FrequencyData.cubic_gain`).
* **a Coulomb friction regressor**: the motor's direction of motion ``s = sign(θ_M[k+1] −
  θ_M[k−1])``. With ``θ_M = P (u − T_C s) + v``, ``S_zy = P (S_zu − T_C S_zs)``, so the data's
  response for a friction ``T_C`` is ``H / (1 − T_C G)`` with ``G = S_zs / S_zu``
  (:attr:`FrequencyData.friction_gain`); the fit estimates ``T_C`` beside the plant (the
  reverse-path idea of nonlinear spectral analysis, with one nonlinear input).

:func:`feedback_test` tells closed-loop data from the log's H1 above the fitted band, where a
loop's torque is the controller's answer to the angle's noise.

A core module: numpy and scipy only (no optimiser).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from srcdob import validate
from srcdob.identify import FrequencyData, TimeLog

__all__ = ["FEEDBACK_DB", "FEEDBACK_DEG", "FeedbackTest", "feedback_test", "log_response"]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

_EXCITED = 1e-4  # bins whose instrument spectrum is more than 40 dB below its peak: not excited
_ROUNDING = 1e-8  # torque 80 dB below its peak: rounding and far leakage, for the feedback test
_CHANCE = 1e-3  # the feedback test's coherent bins: γ² that independent signals reach this rarely
FEEDBACK_DB = 6.0  # median model error above the fitted band beyond which a log is closed loop
FEEDBACK_DEG = 45.0  # ... or median phase error


def _direction(theta: FloatArray) -> FloatArray:
    """``sign`` of the central difference (0 where the angle does not move)."""
    d = np.zeros_like(theta)
    d[1:-1] = theta[2:] - theta[:-2]
    d[0], d[-1] = d[1], d[-2]
    return np.asarray(np.sign(d), dtype=float)


def log_response(log: TimeLog, segment: int | None = None) -> FrequencyData:
    """The frequency response of ``log`` (see the module docstring); ``segment``: samples per
    Welch segment (default: the power of two nearest an eighth of the log)."""
    import scipy.signal

    size = log.t.size
    nper = segment if segment is not None else 2 ** round(math.log2(size / 8))
    validate.integer("segment", nper, minimum=64, maximum=size,
                     reason=f"must be an integer in [64, {size}] (samples of the log)")  # fmt: skip
    fs = 1.0 / log.sample_time
    opts = {"fs": fs, "nperseg": nper, "noverlap": nper // 2, "detrend": "linear"}
    u, y = log.T_M, log.theta_M
    z = u if log.excitation is None else log.excitation
    s = _direction(y)
    f, Szz = scipy.signal.welch(z, **opts)
    _, Suu = scipy.signal.welch(u, **opts)
    _, Syy = scipy.signal.welch(y, **opts)
    _, Suy = scipy.signal.csd(u, y, **opts)
    _, Szu = scipy.signal.csd(z, u, **opts)
    _, Szy = scipy.signal.csd(z, y, **opts)
    _, Szs = scipy.signal.csd(z, s, **opts)
    centred = u - np.mean(u)
    power = max(float(np.mean(centred**2)), 1e-300)
    cube = centred**3 / power  # N·m, the size of u
    # less its part along u (Bussgang): what is left is the distortion alone, which no
    # change of the plant's gain can mimic (a chirp's cube is 1.5 u in the band)
    cube -= float(np.mean(cube * centred)) / power * centred
    _, Szc = scipy.signal.csd(z, cube, **opts)
    keep = (f > 0) & (f < 0.5 * fs) & (Szz > _EXCITED * np.max(Szz)) & (np.abs(Szu) > 0)
    keep &= np.abs(Szy) > 0
    H = Szy[keep] / Szu[keep]
    Svv = Syy[keep] - 2 * np.real(np.conj(H) * Suy[keep]) + np.abs(H) ** 2 * Suu[keep]
    signal = np.abs(Szu[keep]) ** 2 * np.abs(H) ** 2
    noise = Szz[keep] * np.maximum(Svv, 0.0)
    ratio = signal / np.maximum(noise, 1e-300 * signal + 1e-300)
    coherence = ratio / (1.0 + ratio)
    averages = (size - nper) // (nper - nper // 2) + 1
    estimator = "H1" if log.excitation is None else "instrumental variable (excitation)"
    # every bin below Nyquist where the torque is not merely rounding (80 dB below its peak)
    below = (f > 0) & (f < 0.5 * fs) & (Suu > _ROUNDING * np.max(Suu)) & (Syy > 0)
    whole = FrequencyData(
        np.asarray(f[below], dtype=float), np.asarray(Suy[below] / Suu[below], dtype=complex),
        np.asarray(np.clip(np.abs(Suy[below]) ** 2 / (Suu[below] * Syy[below]), 0, 1)),
        averages, log.sample_time, log.source, "log", None, "H1",
    )  # fmt: skip
    return FrequencyData(
        np.asarray(f[keep], dtype=float), np.asarray(H, dtype=complex),
        np.asarray(np.clip(coherence, 0.0, 1.0), dtype=float), averages, log.sample_time,
        log.source, "log", np.asarray(Szs[keep] / Szu[keep], dtype=complex), estimator, whole,
        np.asarray(Szc[keep] / Szu[keep], dtype=complex),
    )  # fmt: skip


@dataclass(frozen=True)
class FeedbackTest:
    """The feedback test of a log: over ``points`` bins above the fitted band
    (``band_Hz``) where the torque and the angle are coherent (γ² at least 0.5, and more than
    independent signals reach once in a thousand bins with the log's averages), the median error
    of the fitted model against the log's H1 estimate; ``detected`` when it exceeds
    :data:`FEEDBACK_DB` or :data:`FEEDBACK_DEG`."""

    points: int
    band_Hz: tuple[float, float]
    median_mag_dB: float
    median_phase_deg: float
    detected: bool


def feedback_test(whole: FrequencyData, model: ComplexArray, f_top: float) -> FeedbackTest | None:
    """Feedback from the log's H1 above the fitted band: in open loop the torque's content
    there, however small, passes through the plant and the model predicts the estimate
    within its noise; in a loop the torque there is the controller's answer to the angle's
    noise (``u = −C v``, ``y = v``) and the H1 estimate tends to ``−1/C``, not the plant.
    ``whole``: the log's H1 on every bin below Nyquist; ``model``: the fitted model at its
    frequencies; ``None`` when fewer than ten coherent bins lie above ``f_top``."""
    assert whole.coherence is not None
    # γ² of independent signals over n averages exceeds c with probability (1 − c)^(n − 1)
    n = max(whole.averages or 2, 2)
    threshold = max(0.5, 1.0 - _CHANCE ** (1.0 / (n - 1)))
    sel = (whole.freq_Hz > f_top) & (whole.coherence >= threshold)
    if int(sel.sum()) < 10:
        return None
    ratio = whole.H[sel] / model[sel]
    mag = float(np.median(np.abs(20 * np.log10(np.abs(ratio)))))
    phase = float(np.median(np.abs(np.rad2deg(np.angle(ratio)))))
    f = whole.freq_Hz[sel]
    return FeedbackTest(
        int(sel.sum()), (float(f[0]), float(f[-1])), mag, phase,
        mag > FEEDBACK_DB or phase > FEEDBACK_DEG,
    )  # fmt: skip
