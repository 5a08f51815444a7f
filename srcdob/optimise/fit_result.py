"""The result of an identification fit (:func:`srcdob.optimise.fit.fit_frequency_response`).

:class:`FitResult` holds the fitted plant, its standard errors (:class:`ParameterValues`) and
:class:`Correlation`, the :class:`DelayProfile`, the :class:`ResidualStats`, the
:class:`StartPoint` of the winning refinement, the command line's :class:`FitSettings` and the
self-check (:class:`srcdob.optimise.fit_check.SelfCheck`); :func:`without_friction` is the
data's response with a fitted friction and cubic torque term taken out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from srcdob.identify import FIT_KEYS, model_response
from srcdob.optimise.fit_check import SelfCheck
from srcdob.optimise.fit_problem import VARIABLES, Solution
from srcdob.params import TwoInertiaParams
from srcdob.spectral import FeedbackTest

__all__ = [
    "Correlation",
    "DelayProfile",
    "FitResult",
    "FitSettings",
    "ParameterValues",
    "ResidualStats",
    "StartPoint",
    "without_friction",
]

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]
Weights = tuple[FloatArray, FloatArray]


@dataclass(frozen=True)
class ParameterValues:
    """A value per fitted quantity (SI units; ``delay`` in s, ``friction`` in N·m and the
    dimensionless ``cubic`` torque term, ``None`` when not estimated)."""

    J_M: float
    B_M: float
    J_L: float
    B_L: float
    K: float
    delay: float | None = None
    friction: float | None = None
    cubic: float | None = None

    def __getitem__(self, key: str) -> float:
        value = getattr(self, key)
        if value is None:
            raise KeyError(key)
        return float(value)

    def items(self) -> tuple[tuple[str, float], ...]:
        keys = (*FIT_KEYS, "delay", "friction", "cubic")
        return tuple((k, float(getattr(self, k))) for k in keys if getattr(self, k) is not None)

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str) and any(k == key for k, _ in self.items())


@dataclass(frozen=True, eq=False)
class Correlation:
    """The correlation matrix of the estimated quantities ``names``."""

    names: tuple[str, ...]
    matrix: FloatArray


@dataclass(frozen=True)
class StartPoint:
    """Where the refinement that won started: the plant, the delay, and how it was found
    (``"rational fit"`` or ``"asymptotes"``)."""

    plant: TwoInertiaParams
    delay: float
    origin: str


@dataclass(frozen=True)
class ResidualStats:
    """The final residuals (points used, outliers left out and where, rms and largest error in
    dB and degrees, the weighted sum of squares, its variance and degrees of freedom)."""

    points: int
    outliers: int
    outlier_freq_Hz: tuple[float, ...]
    parameters: int
    rms_mag_dB: float
    rms_phase_deg: float
    max_abs_mag_dB: float
    max_abs_phase_deg: float
    weighted_rss: float
    residual_variance: float
    degrees_of_freedom: int
    noise_mag_dB: float
    noise_phase_deg: float


@dataclass(frozen=True, eq=False)
class DelayProfile:
    """The criterion (½ weighted sum of squares, the final weights) minimised over the plant
    at each ``delay_s``; ``bound_s``: the end of the search."""

    delay_s: FloatArray
    criterion: FloatArray
    bound_s: float


@dataclass(frozen=True)
class FitSettings:
    """The options of a fit as the command line gave them (for ``fit.json``)."""

    data_kind: str = "frf"
    band_Hz: tuple[float, float] | None = None
    exclude_Hz: tuple[tuple[float, float], ...] = ()
    down_weight: tuple[tuple[float, float, float], ...] = ()
    min_coherence: float = 0.0
    coherence_apart: bool = False
    delay_given_s: float | None = None
    sample_time_given_s: float | None = None
    points_read: int | None = None
    welch_averages: int | None = None
    segment: int | None = None


@dataclass(frozen=True, eq=False)
class FitResult:
    """What :func:`fit_frequency_response` found.

    ``estimate``: the fitted plant (``n`` as given); ``friction``: the Coulomb friction at the
    motor in N·m (``None``: not estimated, a frequency response); ``standard_error``;
    ``cubic``: a log's cubic torque term (:mod:`srcdob.spectral`; 0 for a linear drive);
    ``cubic_free``: a log's cubic term as first fitted and its standard error, when that was
    not significant (:func:`srcdob.optimise.fit_summary.cubic_needed`) and the plant was fitted
    again with ``cubic = 0`` (else ``None``); the
    ``correlation`` of the estimated quantities; ``delay`` (s), fitted or given;
    ``first``: the start of the winning refinement; ``residuals``; ``settings``; ``warnings``:
    the parameters the data do not determine and other remarks; ``check``: the self-check;
    ``delay_profile`` (``None`` with the delay given); ``freq_Hz``, ``H``, ``friction_gain``:
    the data fitted; ``weights``: per point, magnitude and phase (zero: left out);
    ``solver``: IPOPT's status and iterations; ``estimator``: how the data's response was
    estimated; ``weighting``: ``"coherence"`` or ``"residual spread"``; ``feedback``: the
    feedback test of a log (``None``: not run).
    """

    estimate: TwoInertiaParams
    friction: float | None
    standard_error: ParameterValues
    cubic: float | None
    correlation: Correlation
    delay: float
    delay_estimated: bool
    sample_time: float | None
    first: StartPoint
    residuals: ResidualStats
    settings: FitSettings
    warnings: tuple[str, ...]
    check: SelfCheck
    delay_profile: DelayProfile | None
    freq_Hz: FloatArray
    H: ComplexArray
    weights: Weights
    solver: Solution
    estimator: str = "frequency response"
    weighting: str = "residual spread"
    friction_gain: ComplexArray | None = None
    cubic_gain: ComplexArray | None = None
    feedback: FeedbackTest | None = None
    start: FloatArray = field(default_factory=lambda: np.zeros(len(VARIABLES)))
    delay_scale: float = 1.0
    friction_scale: float = 1.0
    iterations: int = 0
    cubic_free: tuple[float, float] | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return self.correlation.names

    def model(self, freq_Hz: FloatArray | None = None) -> ComplexArray:
        """The fitted model's response at ``freq_Hz`` (default: the data's frequencies)."""
        f = self.freq_Hz if freq_Hz is None else freq_Hz
        return model_response(self.estimate, 2 * np.pi * f, self.delay, self.sample_time)

    def data_response(self) -> ComplexArray:
        """The data's response with the fitted friction and cubic term taken out
        (``H/(1 − T_C G e^(jωτ) + a G_c)``: the friction acts without the drive's delay)."""
        return without_friction(
            self.H, self.friction_gain, self.friction, self.freq_Hz, self.delay,
            self.cubic_gain, self.cubic,
        )  # fmt: skip

    def relative_error(self, key: str) -> float:
        return self.standard_error[key] / float(getattr(self.estimate, key))


def without_friction(  # noqa: PLR0917
    H: ComplexArray, gain: ComplexArray | None, friction: float | None, freq_Hz: FloatArray,
    delay: float, cubic_gain: ComplexArray | None = None, cubic: float | None = None,
) -> ComplexArray:  # fmt: skip
    """``H/(1 − T_C G e^(jωτ) + a G_c)``: the data's response with a friction ``T_C`` and a
    cubic torque term ``a`` taken out."""
    factor = np.ones(H.size, dtype=complex)
    if gain is not None and friction:
        factor -= friction * gain * np.exp(2j * np.pi * freq_Hz * delay)
    if cubic_gain is not None and cubic:
        factor += cubic * cubic_gain
    return np.asarray(H / factor, dtype=complex)
