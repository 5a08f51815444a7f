"""Identification data: the measured frequency response of ``P_MM = θ_M/T_M`` and its model.

Two kinds of data, both CSV with a header row (lines starting with ``#`` are comments):

* a **frequency response** (``srcdob fit`` reads it as is): columns ``freq_Hz`` and either
  ``mag_dB`` and ``phase_deg`` or ``real`` and ``imag`` (θ_M/T_M in rad/(N·m)), optionally
  ``coherence`` (in [0, 1]); frequencies positive and strictly increasing;
* a **time-domain log** of an excitation test: columns ``t`` (s, uniform sampling: the data's
  sample time), ``T_M`` (the commanded motor torque, N·m), ``theta_M`` (rad), optionally
  ``theta_L`` (rad, read and checked, not used by the fit) and ``excitation`` (the signal that
  drives the test, e.g. the torque added to a position loop's command, or the loop's reference:
  with it the estimate is unbiased under feedback). Its frequency response, precision and
  friction regressor are estimated by :func:`srcdob.spectral.log_response`.

The model (:func:`model_response`) is the two-inertia ``P_MM`` of :mod:`srcdob.plant` behind a
transport delay ``τ`` and, when the data were sampled, the exact zero-order-hold
discretisation at the sample time ``T`` (the drive's measurement of a held torque). With the
gear ratio ``n`` known, the five parameters J_M, B_M, J_L, B_L, K are all determined by
``P_MM``: its rational form ``N(s)/(s D(s))`` has two zero and four pole coefficients, one fixed
by scale.

A core module: no optimiser (the fit is :mod:`srcdob.optimise.fit`).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from srcdob import validate
from srcdob.errors import InputError
from srcdob.params import TwoInertiaParams, unknown_key
from srcdob.plant import StateSpace, zoh

__all__ = [
    "FIT_KEYS",
    "FRF_COLUMNS",
    "LOG_COLUMNS",
    "MIN_LOG_SAMPLES",
    "MIN_POINTS",
    "FrequencyData",
    "TimeLog",
    "coefficients",
    "coherence_ratio",
    "continuous_response",
    "frf_csv",
    "h1_estimate",
    "load_data",
    "load_file",
    "local_coherence",
    "log_csv",
    "model_response",
    "parse_frf_csv",
    "parse_log_csv",
    "physical_from_coefficients",
    "plant_system",
    "response",
    "select_band",
    "synth_log",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]

FIT_KEYS = ("J_M", "B_M", "J_L", "B_L", "K")
FRF_COLUMNS = ("freq_Hz", "mag_dB", "phase_deg", "real", "imag", "coherence")
LOG_COLUMNS = ("t", "T_M", "theta_M", "theta_L", "excitation")
MIN_POINTS = 10  # frequency points needed for five parameters (and a delay) with some to spare
MIN_LOG_SAMPLES = 1024
DATA_FILE_LIMIT = 256 << 20
_UNIFORM_RTOL = 1e-6
MAX_MAG_DB = 600.0  # |mag_dB| at most (10^±30): beyond, a response in any unit over- or underflows


@dataclass(frozen=True, eq=False)
class FrequencyData:
    """A measured frequency response ``H = θ_M/T_M`` at ``freq_Hz`` (positive, increasing).

    ``coherence``: γ² per point (``None``: not given); ``averages``: the number of Welch
    segments behind an H1 estimate (``None`` for a frequency response read from a file);
    ``sample_time``: the sampling of the data (a log's, in s; ``None``: not sampled, or not
    known); ``source``: where the data came from; ``kind``: ``"frf"`` or ``"log"``;
    ``friction_gain``: for a log, ``G = S_zs/S_zu`` of the Coulomb friction regressor (the
    response with a friction ``T_C`` is ``H/(1 − T_C G)``, :mod:`srcdob.spectral`), ``None``
    for a frequency response; ``estimator``: how ``H`` was obtained; ``whole``: for a log,
    its H1 estimate on every bin below Nyquist (the feedback test looks above the fitted band);
    ``cubic_gain``: for a log, ``S_zc/S_zu`` of the cube of the torque (a torque that does not
    act linearly: a saturating drive), ``None`` for a frequency response;
    ``coherence_apart``: the coherence was not computed from the same averages as ``H``
    (smoothed, theoretical, another run's) and is used as it is. By default it is taken to be
    the coherence ``|S_uy|²/(S_uu S_yy)`` of the same averages, as analysers and
    :func:`h1_estimate` compute it, which holds each point's own ``|H|²``: the fit's weights
    and :func:`select_band` then take the model's or the neighbours' response in its place
    (:func:`local_coherence`).
    """

    freq_Hz: FloatArray
    H: ComplexArray
    coherence: FloatArray | None = None
    averages: int | None = None
    sample_time: float | None = None
    source: str = "<data>"
    kind: str = "frf"
    friction_gain: ComplexArray | None = None
    estimator: str = "frequency response"
    whole: FrequencyData | None = None
    cubic_gain: ComplexArray | None = None
    coherence_apart: bool = False

    @property
    def omega(self) -> FloatArray:
        return np.asarray(2 * np.pi * self.freq_Hz, dtype=float)

    def subset(self, keep: NDArray[np.bool_]) -> FrequencyData:
        coh = None if self.coherence is None else self.coherence[keep]
        gain = None if self.friction_gain is None else self.friction_gain[keep]
        cubic = None if self.cubic_gain is None else self.cubic_gain[keep]
        return FrequencyData(
            self.freq_Hz[keep], self.H[keep], coh, self.averages, self.sample_time, self.source,
            self.kind, gain, self.estimator, self.whole, cubic, self.coherence_apart,
        )  # fmt: skip


@dataclass(frozen=True, eq=False)
class TimeLog:
    """A uniformly sampled excitation log (``t`` in s, ``T_M`` in N·m, angles in rad;
    ``excitation``: the signal driving the test, in its own unit, or ``None``)."""

    t: FloatArray
    T_M: FloatArray
    theta_M: FloatArray
    theta_L: FloatArray | None = None
    source: str = "<log>"
    excitation: FloatArray | None = None

    @property
    def sample_time(self) -> float:
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))


# ---------------------------------------------------------------------------------------------
# the model


def coefficients(p: TwoInertiaParams, gravity: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """``(num, den)`` of ``P_MM`` in ascending powers of s, without cancellation:
    ``num = K + K_g' + B_L' s + J_L' s²`` and ``den = s⁰…s⁴`` of
    ``(J_M s² + B_M s + K) num − K²``, with load quantities referred to the motor
    (``J_L' = J_L/n²``, ``B_L' = B_L/n²``, ``K_g' = K_g/n²``). ``gravity``: a load-side
    stiffness ``K_g`` in N·m/rad (a gravity-like spring at the joint; 0: none, ``den[0] = 0``,
    the free integrator)."""
    n2 = p.n**2
    JL, BL, Kg = p.J_L / n2, p.B_L / n2, gravity / n2
    K = p.K
    num = np.array([K + Kg, BL, JL])
    den = np.array(
        [
            K * Kg,
            p.B_M * (K + Kg) + K * BL,
            p.J_M * (K + Kg) + p.B_M * BL + K * JL,
            p.J_M * BL + p.B_M * JL,
            p.J_M * JL,
        ]
    )
    return num, den


def continuous_response(
    p: TwoInertiaParams, omega: ArrayLike, gravity: float = 0.0
) -> ComplexArray:
    """``P_MM(jω)`` of the continuous plant (optionally with a load-side ``gravity`` stiffness).

    >>> from srcdob.params import knee_params
    >>> H = continuous_response(knee_params(), [1e4])
    >>> round(float(abs(H[0]) * 4e-5 * 1e8), 3)  # far above the resonance: 1/(J_M ω²)
    1.0
    """
    w = np.asarray(omega, dtype=float)
    s = 1j * w
    num, den = coefficients(p, gravity)
    return np.asarray(np.polyval(num[::-1], s) / np.polyval(den[::-1], s), dtype=complex)


def model_response(
    p: TwoInertiaParams,
    omega: ArrayLike,
    delay: float = 0.0,
    sample_time: float | None = None,
) -> ComplexArray:
    """The fitted model: ``P_MM`` behind the delay ``delay`` (s) and, with ``sample_time``,
    the exact zero-order hold sampled at that time (:func:`response`; the fit's casadi model,
    :mod:`srcdob.optimise.fit_problem`, is the same response built symbolically)."""
    return response(p, omega, delay=delay, sample_time=sample_time)


def plant_system(p: TwoInertiaParams, gravity: float = 0.0) -> StateSpace:
    """The plant from T_M to θ_M with a load-side stiffness ``gravity`` (N·m/rad)."""
    J_M, B_M, J_L, B_L, K, n = p.J_M, p.B_M, p.J_L, p.B_L, p.K, p.n
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-K / J_M, -B_M / J_M, n * K / J_M, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [n * K / J_L, 0.0, -(n**2 * K + gravity) / J_L, -B_L / J_L],
        ]
    )
    B = np.array([[0.0], [1.0 / J_M], [0.0], [0.0]])
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    states = ("theta_M", "omega_M", "theta_L", "omega_L")
    return StateSpace(A, B, C, np.zeros((1, 1)), None, ("T_M",), ("theta_M",), states)


def response(
    p: TwoInertiaParams,
    omega: ArrayLike,
    *,
    delay: float = 0.0,
    sample_time: float | None = None,
    gravity: float = 0.0,
) -> ComplexArray:
    """The exact response a measurement sees: continuous, or with ``sample_time`` the exact
    zero-order-hold discretisation (:func:`srcdob.plant.zoh`), behind ``delay`` seconds.
    (:func:`model_response` is the fit's name for the same, without ``gravity``.)"""
    w = np.asarray(omega, dtype=float)
    if sample_time is None:
        H = continuous_response(p, w, gravity)
    else:
        H = zoh(plant_system(p, gravity), sample_time).freqresp(w)[0, 0]
    return np.asarray(H * np.exp(-1j * w * delay), dtype=complex)


def physical_from_coefficients(
    a: ArrayLike, d: ArrayLike, n: float, omega0: float = 1.0
) -> dict[str, float] | None:
    """Physical parameters from a rational ``P = (1 + a1 s + a2 s²) / (s (d0 + … + d3 s³))``
    written in the scaled variable ``s/omega0`` (coefficients ``a = (a1, a2)``,
    ``d = (d0, d1, d2, d3)``).

    Normalised by K, the model's coefficients are ``a1 = B_L'/K``, ``a2 = J_L'/K``,
    ``d3 = J_M a2``, ``d2 = J_M a1 + B_M a2``, ``d1 = J_M + a2 K + B_M a1`` and
    ``d0 = B_M + a1 K``: J_M and B_M follow from d3 and d2, K from d1 and d0 (least squares;
    the rational form has one coefficient more than the plant has parameters), then
    ``J_L = n² a2 K``, ``B_L = n² a1 K``. ``None`` when the coefficients are not those of a
    two-inertia plant (an inertia or the stiffness not > 0); a damping that comes out
    negative or zero is replaced by a small positive value (the refinement starts from it).

    >>> from srcdob.params import knee_params
    >>> p = knee_params()
    >>> num, den = coefficients(p)
    >>> est = physical_from_coefficients(num[1:] / num[0], den[1:] / num[0], p.n)
    >>> {k: round(v / getattr(p, k), 9) for k, v in est.items()}
    {'J_M': 1.0, 'B_M': 1.0, 'J_L': 1.0, 'B_L': 1.0, 'K': 1.0}
    """
    a1, a2 = (float(x) for x in np.asarray(a, dtype=float))
    d0, d1, d2, d3 = (float(x) for x in np.asarray(d, dtype=float))
    if not (a2 > 0 and d3 > 0):
        return None
    J_M = d3 / a2
    B_M = (d2 - J_M * a1) / a2
    rows = np.array([a2, a1])
    rhs = np.array([d1 - J_M - B_M * a1, d0 - B_M])
    K = float(rows @ rhs / (rows @ rows))
    if not (J_M > 0 and K > 0 and math.isfinite(K)):
        return None
    floor = 1e-6 * J_M  # a damping of 1e-6 J_M (scaled): far below anything that shows
    B_M = B_M if floor < B_M else floor
    B_L = max(a1 * K, floor)
    n2 = n**2
    return {
        "J_M": J_M / omega0**2,
        "B_M": B_M / omega0,
        "J_L": n2 * a2 * K / omega0**2,
        "B_L": n2 * B_L / omega0,
        "K": K,
    }


# ---------------------------------------------------------------------------------------------
# reading data


def _rows(text: str, source: str, what: str) -> tuple[list[str], list[list[str]]]:
    lines = [
        line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")
    ]
    rows = list(csv.reader(lines))
    if not rows:
        raise InputError(what, source, "empty file (a header row is needed)")
    header = [cell.strip() for cell in rows[0]]
    if len(set(header)) != len(header):
        raise InputError(what, source, f"repeated column in the header {header}")
    return header, rows[1:]


def _columns(
    header: list[str], rows: list[list[str]], source: str, what: str
) -> dict[str, FloatArray]:
    values = np.empty((len(rows), len(header)))
    for k, row in enumerate(rows):
        if len(row) != len(header):
            raise InputError(
                what, source, f"data row {k + 1} has {len(row)} cells, the header {len(header)}"
            )
        for j, cell in enumerate(row):
            try:
                values[k, j] = float(cell)
            except ValueError:
                raise InputError(
                    header[j], cell.strip(), f"not a number at data row {k + 1} of {source}"
                ) from None
            if not math.isfinite(values[k, j]):
                raise InputError(
                    header[j], cell.strip(), f"not finite at data row {k + 1} of {source}"
                )
    return {name: values[:, j].copy() for j, name in enumerate(header)}


def parse_frf_csv(text: str, source: str = "<text>") -> FrequencyData:
    """A frequency-response CSV (see the module docstring), checked.

    >>> parse_frf_csv("freq_Hz,mag_dB\\n1,0\\n")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: data = '<text>': needs columns mag_dB and phase_deg, or real and imag
    """
    header, rows = _rows(text, source, "data")
    for name in header:
        if name not in FRF_COLUMNS:
            raise unknown_key("data column", name, FRF_COLUMNS, source)
    if "freq_Hz" not in header:
        raise InputError("data", source, "missing column 'freq_Hz'")
    polar = {"mag_dB", "phase_deg"} <= set(header)
    cartesian = {"real", "imag"} <= set(header)
    if polar == cartesian:
        problem = (
            "needs columns mag_dB and phase_deg, or real and imag"
            if not polar
            else "give either mag_dB and phase_deg or real and imag, not both"
        )
        raise InputError("data", source, problem)
    cols = _columns(header, rows, source, "data")
    f = cols["freq_Hz"]
    if f.size < MIN_POINTS:
        raise InputError("data", source, f"{f.size} frequency points; at least {MIN_POINTS} needed")
    if np.any(f <= 0):
        k = int(np.argmax(f <= 0))
        raise InputError("freq_Hz", float(f[k]), f"must be > 0 (data row {k + 1} of {source})")
    if np.any(np.diff(f) <= 0):
        k = int(np.argmax(np.diff(f) <= 0)) + 1
        raise InputError(
            "freq_Hz", float(f[k]), f"must increase strictly (data row {k + 1} of {source})"
        )
    if polar:
        mag = cols["mag_dB"]
        if np.any(np.abs(mag) > MAX_MAG_DB):
            k = int(np.argmax(np.abs(mag) > MAX_MAG_DB))
            raise InputError(
                "mag_dB", float(mag[k]),
                f"must be within ±{MAX_MAG_DB:g} dB (data row {k + 1} of {source})",
            )  # fmt: skip
        H = 10 ** (mag / 20) * np.exp(1j * np.deg2rad(cols["phase_deg"]))
    else:
        H = cols["real"] + 1j * cols["imag"]
        size = np.abs(H)
        bad = (size == 0) | ~np.isfinite(size) | (size > 10 ** (MAX_MAG_DB / 20))
        bad |= size < 10 ** (-MAX_MAG_DB / 20)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise InputError(
                "real, imag", [float(H[k].real), float(H[k].imag)],
                f"|response| must be in [1e-30, 1e30] (data row {k + 1} of {source})",
            )  # fmt: skip
    coherence = cols.get("coherence")
    if coherence is not None and np.any((coherence < 0) | (coherence > 1)):
        k = int(np.argmax((coherence < 0) | (coherence > 1)))
        raise InputError("coherence", float(coherence[k]), f"must be in [0, 1] (row {k + 1})")
    return FrequencyData(f, np.asarray(H, dtype=complex), coherence, None, None, source, "frf")


def parse_log_csv(text: str, source: str = "<text>") -> TimeLog:
    """A time-domain log CSV (see the module docstring), checked (uniform sampling)."""
    header, rows = _rows(text, source, "data")
    for name in header:
        if name not in LOG_COLUMNS:
            raise unknown_key("data column", name, LOG_COLUMNS, source)
    for name in ("t", "T_M", "theta_M"):
        if name not in header:
            raise InputError("data", source, f"missing column {name!r}")
    cols = _columns(header, rows, source, "data")
    t = cols["t"]
    if t.size < MIN_LOG_SAMPLES:
        raise InputError("data", source, f"{t.size} samples; at least {MIN_LOG_SAMPLES} needed")
    dt = np.diff(t)
    if np.any(dt <= 0):
        k = int(np.argmax(dt <= 0)) + 1
        raise InputError("t", float(t[k]), f"must increase strictly (data row {k + 1})")
    step = float(np.median(dt))
    tol = _UNIFORM_RTOL * step + 8 * np.finfo(float).eps * np.maximum(np.abs(t[1:]), 1.0)
    bad = np.abs(dt - step) > tol
    if np.any(bad):
        k = int(np.argmax(bad)) + 1
        raise InputError(
            "t",
            float(t[k]),
            f"sample times not uniform at data row {k + 1}: interval {dt[k - 1]:.9g} s, "
            f"elsewhere {step:.9g} s",
        )
    for name in ("T_M", "theta_M", "excitation"):
        if name in cols and float(np.ptp(cols[name])) == 0.0:
            raise InputError(
                name, float(cols[name][0]),
                f"the column is constant in {source}: the log holds no "
                + ("motion" if name == "theta_M" else "excitation"),
            )  # fmt: skip
    return TimeLog(
        t, cols["T_M"], cols["theta_M"], cols.get("theta_L"), source, cols.get("excitation")
    )


def h1_estimate(log: TimeLog, segment: int | None = None) -> FrequencyData:
    """The frequency response of a log: :func:`srcdob.spectral.log_response` (the H1
    estimate, or the instrumental-variable one when the log has an ``excitation`` column)."""
    from srcdob.spectral import log_response

    return log_response(log, segment)


def load_data(path: str | Path, segment: int | None = None) -> FrequencyData:
    """A data file of either kind (told apart by its header) as a frequency response."""
    return load_file(path, segment)[0]


def load_file(path: str | Path, segment: int | None = None) -> tuple[FrequencyData, TimeLog | None]:
    """A data file as a frequency response, and the log itself when it is one."""
    from srcdob.io import read_text_file

    text = read_text_file(path, "data", DATA_FILE_LIMIT, "data file")
    header, _ = _rows(text, str(path), "data")
    if "t" in header:
        log = parse_log_csv(text, str(path))
        return h1_estimate(log, segment), log
    return parse_frf_csv(text, str(path)), None


def coherence_ratio(coherence: ArrayLike) -> FloatArray:
    """``γ²/(1 − γ²)`` of a coherence (clipped to [0, 1]; ``γ² = 1`` gives a huge finite
    ratio): the signal-to-noise ratio ``|H|² S_uu/S_vv`` it stands for."""
    g = np.clip(np.asarray(coherence, dtype=float), 0.0, 1.0)
    return np.asarray(g / np.maximum(1.0 - g, 1e-300), dtype=float)


_NEIGHBOURS_LIMIT = math.log(2.0)  # ln of the largest factor the neighbours' |H| may change


def local_coherence(data: FrequencyData) -> FloatArray:
    """The coherence of each point with its own ``|H|`` replaced by its neighbours' (``ln|H|``
    interpolated from the second and third points on each side, exact for a quadratic in
    the point's index; the nearest are left out as well, since a Welch estimate's window
    correlates the errors of neighbouring bins; at the ends a line through the second and
    third points on one side; the neighbours' ``|H|`` counts for at most a factor 2 against
    the point's own, and a point without a finite coherence or response has none): the
    measure :func:`select_band` leaves points out by, unless ``data.coherence_apart``.

    A point's coherence ``γ² = |S_uy|²/(S_uu S_yy)`` holds its own estimate ``|H|²``
    (``γ²/(1 − γ²) = |H|² S_uu/S_vv``): selected by it, the points where the noise happened to
    raise ``|H|`` stay and those it lowered go, and the kept response leans high (on the
    knee's multisine logs with 1 mrad of angle noise, J_M 0.07 % lower than with this measure,
    the mean of 16 fits, five of its standard errors). With the neighbours' response in its
    place the measure still drops a point the torque does not excite (``S_uu`` small) or the
    noise swamps (``S_vv`` large), and no longer depends on the point's own error (a Welch
    estimate's errors at neighbouring bins are correlated, about 0.45 at one bin's distance
    and 0.04 at two: the measure still holds less than a tenth of the point's own)."""
    if data.coherence is None:
        raise ValueError("the data have no coherence")
    ln = np.log(np.maximum(np.abs(data.H), 1e-300))
    near = ln.copy()
    m = ln.size
    if m >= 7:
        near[3:-3] = (9 * (ln[1:-5] + ln[5:-1]) - 4 * (ln[:-6] + ln[6:])) / 10
        for k in (0, 1, 2):  # the ends: a line through the two points 2 and 3 further in
            near[k] = 3 * ln[k + 2] - 2 * ln[k + 3]
            near[m - 1 - k] = 3 * ln[m - 3 - k] - 2 * ln[m - 4 - k]
    # at most a factor NEIGHBOURS_LIMIT either way: noise that large is rare at the coherences
    # the selection is about, and a mode narrower than the points' spacing keeps its peak
    shift = np.clip(np.nan_to_num(near - ln, nan=0.0), -_NEIGHBOURS_LIMIT, _NEIGHBOURS_LIMIT)
    ratio = coherence_ratio(data.coherence) * np.exp(2.0 * shift)
    local = np.where(np.isinf(ratio), 1.0, ratio / (1.0 + ratio))
    return np.asarray(np.nan_to_num(local, nan=0.0), dtype=float)  # no coherence: dropped


def select_band(
    data: FrequencyData,
    band: tuple[float, float] | None = None,
    exclude: tuple[tuple[float, float], ...] = (),
    min_coherence: float = 0.0,
) -> FrequencyData:
    """The points inside ``band`` (Hz, ends included), outside every ``exclude`` band, and
    whose :func:`local_coherence` (the coherence itself when ``data.coherence_apart``) is at
    least ``min_coherence``; an :class:`InputError` when fewer than :data:`MIN_POINTS` are
    left."""
    keep = np.ones(data.freq_Hz.size, dtype=bool)
    last: tuple[str, object] = ("data", data.source)
    if band is not None:
        lo, hi = validate.interval("band", band[0], band[1], sign="nonnegative")
        keep &= (data.freq_Hz >= lo) & (data.freq_Hz <= hi)
        last = ("band", [lo, hi])
    for ends in exclude:
        a, b = validate.interval("exclude", ends[0], ends[1], sign="nonnegative")
        keep &= ~((data.freq_Hz >= a) & (data.freq_Hz <= b))
        last = ("exclude", [a, b])
    if data.coherence is not None and min_coherence > 0:
        measure = data.coherence if data.coherence_apart else local_coherence(data)
        keep &= measure >= min_coherence
        last = ("min_coherence", min_coherence)
    count = int(keep.sum())
    if count < MIN_POINTS:
        raise InputError(
            *last,
            f"{count} frequency points left (of {data.freq_Hz.size}, "
            f"{data.freq_Hz[0]:g}–{data.freq_Hz[-1]:g} Hz, in {data.source}); "
            f"at least {MIN_POINTS} needed",
        )
    return data.subset(keep)


# ---------------------------------------------------------------------------------------------
# writing data (srcdob synth)


def _num(x: float) -> str:
    return repr(float(x))


def frf_csv(
    freq_Hz: ArrayLike, H: ArrayLike, coherence: ArrayLike | None = None, comment: str = ""
) -> str:
    """A frequency-response CSV (``freq_Hz, mag_dB, phase_deg[, coherence]``; the phase
    unwrapped from the first point)."""
    f = np.asarray(freq_Hz, dtype=float)
    h = np.asarray(H, dtype=complex)
    mag = 20 * np.log10(np.abs(h))
    phase = np.rad2deg(np.unwrap(np.angle(h)))
    out = io.StringIO()
    for line in comment.splitlines():
        out.write(f"# {line}\n")
    header = ["freq_Hz", "mag_dB", "phase_deg"] + ([] if coherence is None else ["coherence"])
    out.write(",".join(header) + "\n")
    coh = None if coherence is None else np.asarray(coherence, dtype=float)
    for k in range(f.size):
        cells = [_num(f[k]), _num(mag[k]), _num(phase[k])]
        if coh is not None:
            cells.append(_num(coh[k]))
        out.write(",".join(cells) + "\n")
    return out.getvalue()


def log_csv(log: TimeLog, comment: str = "") -> str:
    """A time-domain log CSV (``t, T_M, theta_M[, theta_L][, excitation]``)."""
    out = io.StringIO()
    for line in comment.splitlines():
        out.write(f"# {line}\n")
    cols, names = [log.t, log.T_M, log.theta_M], ["t", "T_M", "theta_M"]
    for name in ("theta_L", "excitation"):
        column = getattr(log, name)
        if column is not None:
            cols.append(column)
            names.append(name)
    out.write(",".join(names) + "\n")
    for row in zip(*(c.tolist() for c in cols), strict=True):
        out.write(",".join(repr(x) for x in row) + "\n")
    return out.getvalue()


def synth_log(
    p: TwoInertiaParams,
    *,
    sample_time: float,
    duration: float,
    band_Hz: tuple[float, float],
    amplitude: float,
    delay_samples: int = 0,
    encoder_counts: int | None = None,
    angle_noise: float = 0.0,
    gravity: float = 0.0,
    seed: int = 0,
) -> TimeLog:
    """A simulated excitation test: a logarithmic chirp of the commanded torque (amplitude
    ``amplitude`` N·m, from ``band_Hz[0]`` to ``band_Hz[1]`` over ``duration`` s, a Tukey
    taper on 2 % at each end) applied through a zero-order hold ``delay_samples`` samples late;
    the exact sampled plant; the logged θ_M, θ_L rounded to ``encoder_counts`` per revolution
    and with white noise of ``angle_noise`` rad (seeded)."""
    import scipy.signal

    steps = round(duration / sample_time)
    t = np.arange(steps) * sample_time
    f0, f1 = band_Hz
    u = amplitude * scipy.signal.chirp(t, f0, t[-1], f1, method="logarithmic", phi=-90.0)
    u = u * scipy.signal.windows.tukey(steps, 0.04)
    applied = np.concatenate([np.zeros(delay_samples), u[: steps - delay_samples]])
    sys = zoh(plant_system(p, gravity), sample_time)
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    _, y, _ = scipy.signal.dlsim((sys.A, sys.B, C, np.zeros((2, 1)), sample_time), applied, t=t)
    theta_M, theta_L = np.asarray(y[:, 0], dtype=float), np.asarray(y[:, 1], dtype=float)
    rng = np.random.default_rng(seed)
    if angle_noise > 0:
        theta_M = theta_M + rng.normal(0.0, angle_noise, steps)
        theta_L = theta_L + rng.normal(0.0, angle_noise, steps)
    if encoder_counts is not None:
        q = 2 * np.pi / encoder_counts
        theta_M, theta_L = np.round(theta_M / q) * q, np.round(theta_L / q) * q
    return TimeLog(
        np.asarray(t, dtype=float), np.asarray(u, dtype=float), theta_M, theta_L, "<synth>"
    )
