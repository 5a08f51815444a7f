"""The paper's claims (sections IV-B, V, VI) at J_L = 2 J_Ln with the paper's poles and cut-offs.

SRC + SRCDOB: ω_C = 50π (section IV) or 50·2π (conclusion), ω_Q = 600·2π, B_Mn = 0 design;
PID + DOB: ω_C = 30·2π, ω_Q = 25·2π.  Each claim is checked for the digital controller (10 kHz,
one sample of delay) and, where it is a frequency-domain claim, for the ideal continuous loop.
All claims hold for the model; the measured numbers are in the docstrings.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from srcdob.analysis import sensitivities
from srcdob.controllers import PIDDOB, SRCDOB, Controller
from srcdob.params import Implementation, knee_params
from srcdob.simulate import SimulationResult, builtin_scenario, simulate

NOMINAL = knee_params()
TRUE = NOMINAL.with_values(J_L=2 * NOMINAL.J_L)
IMPL = Implementation(sample_time=1e-4, delay_samples=1)
PID_DOB = PIDDOB(NOMINAL, 30 * 2 * math.pi, 25 * 2 * math.pi)
READINGS = {
    "omega_C=50pi (section IV)": 50 * math.pi,
    "omega_C=50*2pi (conclusion)": 50 * 2 * math.pi,
}


@pytest.fixture(scope="module", params=list(READINGS), ids=list(READINGS))
def src(request: pytest.FixtureRequest) -> Controller:
    return SRCDOB(NOMINAL, READINGS[request.param], 600 * 2 * math.pi, b_mn_zero=True)


_RUNS: dict[tuple[str, float, str], SimulationResult] = {}


def _run(ctrl: Controller, scenario: str) -> SimulationResult:
    key = (ctrl.name, ctrl.omega_C, scenario)
    if key not in _RUNS:
        _RUNS[key] = simulate(ctrl, TRUE, IMPL, builtin_scenario(scenario, IMPL.sample_time))
    return _RUNS[key]


def _low_band(omega: np.ndarray, lo_hz: float, hi_hz: float) -> np.ndarray:
    return (omega >= 2 * math.pi * lo_hz) & (omega <= 2 * math.pi * hi_hz)


@pytest.mark.parametrize("impl", [IMPL, None], ids=["digital", "continuous"])
def test_fig9_motor_side_sensitivity_is_lower_at_low_frequency(
    src: Controller, impl: Implementation | None
) -> None:
    """Fig. 9: |S_M| of SRC + SRCDOB is below that of PID + DOB at low frequencies.

    Measured (digital, ω_C = 50π): |S_M| at 1 Hz ≈ −138 dB against −108 dB (ω_C = 50·2π:
    −156 dB); the SRC loop has
    two more zeros at DC (slope 80 dB/dec against 60 dB/dec).  Checked over 0.1–10 Hz.
    """
    s_m, _ = sensitivities({"src+srcdob": src, "pid+dob": PID_DOB}, TRUE, impl)
    tag = "digital" if impl is not None else "continuous"
    mine = s_m.curve(f"src+srcdob ({tag})")
    theirs = s_m.curve(f"pid+dob ({tag})")
    band = _low_band(mine.omega, 0.1, 10.0)
    assert band.sum() > 50
    gap = theirs.magnitude_db[band] - mine.magnitude_db[band]
    assert np.all(gap > 10.0), f"smallest gap {gap.min():.1f} dB"


@pytest.mark.parametrize("impl", [IMPL, None], ids=["digital", "continuous"])
def test_conclusion_load_side_sensitivity_is_lower_at_low_frequency(
    src: Controller, impl: Implementation | None
) -> None:
    """Conclusion / Fig. 10: load-side disturbance suppression of SRC + SRCDOB is better.

    At low frequency |S_L| of SRC + SRCDOB falls like s² (integral action on e_L) and that of
    PID + DOB like s (it leaves a steady load-angle error).  Checked over 0.05–2 Hz; near the
    resonance the SRC loop's |S_L| peak is higher (≈ 18.6 dB against 11.7 dB, digital), so
    the claim holds at low frequency only.
    """
    _, s_l = sensitivities({"src+srcdob": src, "pid+dob": PID_DOB}, TRUE, impl)
    tag = "digital" if impl is not None else "continuous"
    mine = s_l.curve(f"src+srcdob ({tag})")
    theirs = s_l.curve(f"pid+dob ({tag})")
    band = _low_band(mine.omega, 0.05, 2.0)
    assert np.all(mine.magnitude_db[band] < theirs.magnitude_db[band])
    assert mine.magnitude_db.max() > theirs.magnitude_db.max()  # the resonance peak, see above


def test_fig11_motor_step_is_suppressed_more(src: Controller) -> None:
    """Fig. 11: under the 1 N·m motor-side step SRC + SRCDOB deviates less.

    Measured peak |θ_L|: 0.135 mrad (ω_C = 50π) and 0.057 mrad (50·2π) against 1.02 mrad.
    """
    mine, theirs = _run(src, "motor-step"), _run(PID_DOB, "motor-step")
    assert mine.peak_error < 0.5 * theirs.peak_error


def test_fig12_load_step_steady_state_error(src: Controller) -> None:
    """Fig. 12: PID + DOB keeps a steady load-angle error, SRC + SRCDOB does not.

    PID + DOB settles at e_L = d_L/(n² K) = 7.94 mrad (it holds θ_M and the belt stretches);
    SRC + SRCDOB returns to |e_L| < 1e-10 rad within 1.5 s (B_Mn = 0 design, section III-C).
    """
    mine, theirs = _run(src, "load-step"), _run(PID_DOB, "load-step")
    expected = 120.0 / (TRUE.n**2 * TRUE.K)
    assert abs(theirs.steady_state_error - expected) < 1e-6 * expected
    assert abs(mine.steady_state_error) < 1e-6 * expected


def test_figs13_14_tracking_error_is_smaller(src: Controller) -> None:
    """Figs. 13, 14: SRC + SRCDOB tracks the (synthetic) step cycle with a smaller RMS error.

    Measured RMS e_L: 0.379 mrad (ω_C = 50π), 0.363 mrad (50·2π) against 0.785 mrad; peaks
    0.92 / 0.88 against 2.13 mrad.
    """
    mine, theirs = _run(src, "tracking"), _run(PID_DOB, "tracking")
    assert mine.rms_error < 0.75 * theirs.rms_error
    assert mine.peak_error < theirs.peak_error
