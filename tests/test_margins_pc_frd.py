"""python-control's margin suite, frequency-response data: test_frd and gh-407's short grids
(tests/test_margins_pc_suite.py says how the numbers are compared)."""

from __future__ import annotations

import control
import numpy as np
from margins_pc_support import assert_listed, s
from numpy.typing import NDArray

from srcdob.margins import margins_from_response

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
