"""Tests of srcdob.analysis: Bode data, P_SRC nominalisation, sensitivities, plant summary."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from srcdob.analysis import (
    BodeSet,
    Curve,
    compliances,
    plant_bode,
    plant_summary,
    psrc_bode,
    psrc_times_s2,
    sensitivities,
)
from srcdob.controllers import PIDDOB, SRCDOB, Controller
from srcdob.errors import InputError
from srcdob.loops import closed_loop
from srcdob.params import Implementation, TwoInertiaParams, knee_params

NOMINAL = knee_params()
TRUE = NOMINAL.with_values(J_L=2 * NOMINAL.J_L)
IMPL = Implementation(sample_time=1e-4, delay_samples=1)
SRC = SRCDOB(NOMINAL, 50 * math.pi, 1200 * math.pi)
PID = PIDDOB(NOMINAL, 60 * math.pi, 50 * math.pi)
CTRLS: dict[str, Controller] = {"src+srcdob": SRC, "pid+dob": PID}

PLANTS = {
    "knee": NOMINAL,
    "slow-joint": TwoInertiaParams(J_M=1e-3, B_M=1e-4, J_L=50.0, B_L=2.0, K=0.2, n=50.0),
    # lightly damped: without damping the grid point at ω_r would be a pole on the axis
    "stiff-joint": TwoInertiaParams(J_M=1e-5, B_M=0.0, J_L=0.01, B_L=1e-4, K=50.0, n=10.0),
}


@pytest.mark.parametrize("name", list(PLANTS))
def test_plant_summary_matches_the_closed_forms(name: str) -> None:
    p = PLANTS[name]
    s = plant_summary(p)
    w_a = p.n * math.sqrt(p.K / p.J_L)
    w_r = math.sqrt(p.K / p.J_M + p.n**2 * p.K / p.J_L)  # roots of D_M (eq. (5)) without B
    assert_allclose(s.antiresonance.omega_undamped, w_a, rtol=1e-12)
    assert_allclose(s.resonance.omega_undamped, w_r, rtol=1e-12)
    assert_allclose(s.resonance_ratio, w_r / w_a, rtol=1e-12)
    # zeros of J_L s² + B_L s + K n² (eq. (1)): natural ω_a and ζ = B_L/(2 sqrt(J_L K n²))
    assert_allclose(s.antiresonance.omega_natural, w_a, rtol=1e-12)
    assert_allclose(
        s.antiresonance.zeta, p.B_L / (2 * math.sqrt(p.J_L * p.K * p.n**2)), rtol=1e-9, atol=1e-15
    )
    assert_allclose(s.rigid_inertia, p.J_M + p.J_L / p.n**2, rtol=1e-15)
    # the real pole is close to (not exactly) that of the rigid body
    assert_allclose(s.rigid_body_pole, -p.rigid_damping / p.rigid_inertia, rtol=2e-2, atol=1e-9)
    assert s.resonance.omega_damped <= s.resonance.omega_natural


def test_knee_summary_numbers_and_table() -> None:
    s = plant_summary(NOMINAL)
    assert_allclose(s.resonance.omega_undamped / (2 * math.pi), 67.04, atol=0.01)
    assert_allclose(s.antiresonance.omega_undamped / (2 * math.pi), 61.89, atol=0.01)
    text = s.table()
    assert "resonance" in text
    assert "anti-resonance" in text
    data = s.as_dict()
    assert set(data) >= {"resonance", "antiresonance", "rigid_inertia_kg_m2", "resonance_ratio"}
    resonance = data["resonance"]
    assert isinstance(resonance, dict)
    assert resonance["f_damped_Hz"] == pytest.approx(66.46, abs=0.01)


@pytest.mark.parametrize("name", list(PLANTS))
def test_plant_bode_matches_python_control(name: str) -> None:
    p = PLANTS[name]
    impl = Implementation(sample_time=1e-3 if name == "slow-joint" else 1e-4)
    data = plant_bode(p, impl)
    cont, dig = data.curve("nominal (continuous)"), data.curve("nominal (digital)")
    num = [p.J_L, p.B_L, p.K * p.n**2]  # eq. (1)
    den = [
        p.J_M * p.J_L,
        p.J_M * p.B_L + p.J_L * p.B_M,
        p.n**2 * p.J_M * p.K + p.J_L * p.K + p.B_M * p.B_L,
        p.n**2 * p.B_M * p.K + p.B_L * p.K,
        0.0,
    ]  # eq. (5)
    h = np.polyval(num, 1j * cont.omega) / np.polyval(den, 1j * cont.omega)
    # far below the mechanics (ω < ω_a/1000, where the grid reaches for damping corners) the
    # state-space solve of a near double integrator loses digits: ~1e-5 for the stiff joint
    band = cont.omega >= p.n * math.sqrt(p.K / p.J_L) / 1e3
    assert_allclose(cont.response[band], h[band], rtol=1e-6)
    assert_allclose(cont.response, h, rtol=1e-4)
    # state-space form: the polynomial form of a sampled 4th-order plant loses digits near z = 1
    refd = control.sample_system(control.ss(control.tf(num, den)), impl.sample_time, method="zoh")
    hd = refd.frequency_response(dig.omega).complex.ravel()
    band_d = dig.omega >= p.n * math.sqrt(p.K / p.J_L) / 1e3
    # the ZOH zero at z = −1 makes the Nyquist value ~0: compare it absolutely
    assert_allclose(
        dig.response[band_d], hd[band_d], rtol=1e-6, atol=1e-9 * np.abs(hd[band_d]).max()
    )
    # digital responses stop at (or, for a slow joint, before) Nyquist; the grid brackets the
    # resonance
    assert dig.omega.max() <= math.pi / impl.sample_time * (1 + 1e-12)
    summary = plant_summary(p)
    assert cont.omega.min() < summary.antiresonance.omega_natural / 100
    assert cont.omega.max() > summary.resonance.omega_natural * 10


def test_psrc_is_one_over_s_squared_for_the_nominal_plant() -> None:
    """Eq. (10): with the exact parameters (eq. (11), β = B_Mn) P_SRCn = 1/s², for any K."""
    exact = SRCDOB(NOMINAL, 50 * math.pi, 1200 * math.pi, b_mn_zero=False)
    for K in (0.3, 1.05, 20.0):
        plant = NOMINAL.with_values(K=K)
        data = psrc_bode(exact, plant, None)
        ref = data.curve("1/s² (nominal)").response
        assert_allclose(data.curve("P_SRC, true plant (continuous)").response, ref, rtol=1e-9)
        assert_allclose(data.curve("P_SRC with SRCDOB (continuous)").response, ref, rtol=1e-9)


def test_srcdob_nominalises_the_perturbed_psrc() -> None:
    """Fig. 8: with J_L = 2 J_Ln the SRC plant deviates from 1/s² near the resonance; the
    SRCDOB loop brings it back (not completely: Q is not 1)."""
    data = psrc_bode(SRC, TRUE, IMPL)
    ref = data.curve("1/s² (nominal)")
    band = (ref.omega > 200) & (ref.omega < 500)
    raw = np.abs(data.curve("P_SRC, true plant (continuous)").magnitude_db - ref.magnitude_db)
    fixed = np.abs(data.curve("P_SRC with SRCDOB (continuous)").magnitude_db - ref.magnitude_db)
    assert raw[band].max() > 5.0
    assert fixed[band].max() < 0.3 * raw[band].max()
    digital = data.curve("P_SRC with SRCDOB (digital)")
    assert digital.discrete
    assert_allclose(digital.omega.max(), math.pi / IMPL.sample_time, rtol=1e-12)


def test_psrc_needs_an_srcdob() -> None:
    with pytest.raises(InputError, match="src\\+srcdob"):
        psrc_bode(PID, TRUE, IMPL)


@pytest.mark.parametrize("impl", [IMPL, None], ids=["digital", "continuous"])
def test_motor_sensitivity_equals_minus_u_M_over_d_M(impl: Implementation | None) -> None:
    """S_M = 1/(1 + L) is the transfer d_M → −u_M of the closed loop (module docstring)."""
    s_m, _ = sensitivities(CTRLS, TRUE, impl)
    tag = "digital" if impl is not None else "continuous"
    for name, ctrl in CTRLS.items():
        c = s_m.curve(f"{name} ({tag})")
        band = (c.omega > 10) & (c.omega < 3000)  # where −u_M/d_M has no cancellation error
        sys = closed_loop(ctrl, TRUE, impl).system.select(["d_M"], ["u_M"])
        direct = -sys.freqresp(c.omega[band])[0, 0]
        assert_allclose(c.response[band], direct, rtol=1e-6)
        assert_allclose(abs(c.response[-1]), 1.0, atol=0.05)  # the loop does nothing up there


@pytest.mark.parametrize("impl", [IMPL, None], ids=["digital", "continuous"])
def test_load_sensitivity_definition(impl: Implementation | None) -> None:
    """S_L = −u_L/d_L with u_L = n K (θ_M − n θ_L) − d_L, built here from the angle responses."""
    _, s_l = sensitivities(CTRLS, TRUE, impl)
    tag = "digital" if impl is not None else "continuous"
    for name, ctrl in CTRLS.items():
        c = s_l.curve(f"{name} ({tag})")
        H = closed_loop(ctrl, TRUE, impl).system.select(["d_L"], ["theta_M", "theta_L"])
        h = H.freqresp(c.omega)
        expected = -(TRUE.n * TRUE.K * (h[0, 0] - TRUE.n * h[1, 0]) - 1.0)
        assert_allclose(c.response, expected, rtol=1e-6, atol=1e-12)


def test_compliances_low_frequency_limits() -> None:
    """PID + DOB holds θ_M: θ_L/d_L → −1/(n² K) (the belt stretches); SRC + SRCDOB → 0."""
    sets = {s.key: s for s in compliances(CTRLS, TRUE, None)}
    c = sets["compliance_dL_thetaL"]
    pid = c.curve("pid+dob (continuous)")
    assert_allclose(pid.response[0], -1 / (TRUE.n**2 * TRUE.K), rtol=1e-3)
    src = c.curve("src+srcdob (continuous)")
    assert abs(src.response[0]) < 1e-2 / (TRUE.n**2 * TRUE.K)
    k = int(np.searchsorted(src.omega, 10 * src.omega[0]))  # a decade up: ∝ ω (one zero at 0)
    assert_allclose(abs(src.response[k] / src.response[0]), src.omega[k] / src.omega[0], rtol=0.02)
    assert set(sets) == {"compliance_dM_thetaL", "compliance_dL_thetaL", "compliance_dM_thetaM"}


def _number(row: dict[str, float | str], key: str) -> float:
    value = row[key]
    assert isinstance(value, float), f"{key} = {value!r} is not a float"
    return value


def test_rows_long_format() -> None:
    w = np.array([1.0, 10.0])
    data = BodeSet("k", "t", "q", (Curve("a", w, np.array([1.0, 0.1j]), "g", False),))
    rows = data.rows()
    assert len(rows) == 2
    magnitudes = [_number(row, "magnitude_dB") for row in rows]
    assert_allclose(magnitudes, [0.0, -20.0], atol=1e-12)
    assert_allclose(_number(rows[1], "phase_deg"), 90.0, rtol=1e-12)
    with pytest.raises(InputError):
        data.curve("b")


@pytest.mark.parametrize(
    ("omega", "response"),
    [(np.array([1.0, 2.0]), np.array([1.0])), (np.array([0.0, 1.0]), np.array([1.0, 1.0]))],
    ids=["shape", "zero-frequency"],
)
def test_curve_validation(omega: np.ndarray, response: np.ndarray) -> None:
    with pytest.raises(InputError):
        Curve("x", omega, response, "g", False)


def test_digital_srcdob_nominalises_to_a_scaled_double_integrator() -> None:
    """The digital SRCDOB (velocity form with ω_Q, Q exact for a held input) makes the plant
    ``g/s²`` at low frequency with ``g = (1 − e^{−ω_Q T_s})/(ω_Q T_s)``, not ``1/s²``:
    from ``1 − Q(z) ≈ jω T_s/(1 − a)``.  For ω_Q = 1200π, T_s = 1e-4: g = 0.833 (−1.6 dB);
    the feedback ``C_FB`` placed for 1/s² meets 17 % less gain than designed."""
    data = psrc_bode(SRC, TRUE, IMPL)
    digital = data.curve("P_SRC with SRCDOB (digital)")
    low = digital.omega < 1.0
    x = SRC.omega_Q * IMPL.sample_time
    g = (1 - math.exp(-x)) / x
    assert_allclose(np.abs(digital.response[low]) * digital.omega[low] ** 2, g, rtol=2e-3)
    assert_allclose(g, 0.8331, atol=1e-4)


def test_matched_observer_nominalises_to_the_double_integrator() -> None:
    """With ``observer = "matched"`` (gain (1 − a)/T_s) the digital SRCDOB gives 1/s² at low
    frequency (the adapter equals the implemented loop: the test below)."""
    matched = Implementation(sample_time=IMPL.sample_time, delay_samples=IMPL.delay_samples,
                             observer="matched")  # fmt: skip
    digital = psrc_bode(SRC, TRUE, matched).curve("P_SRC with SRCDOB (digital)")
    low = digital.omega < 1.0
    assert_allclose(np.abs(digital.response[low]) * digital.omega[low] ** 2, 1.0, rtol=2e-3)


@pytest.mark.parametrize(
    "impl",
    [IMPL, Implementation(sample_time=1e-4, delay_samples=1, observer="matched"), None],
    ids=["digital", "digital-matched", "continuous"],
)
def test_psrc_nominalisation_matches_the_implemented_observer(impl: Implementation | None) -> None:
    """The Fig. 8 adapter equals the observer loop of srcdob.digital/srcdob.loops: in the
    closed loop, r reaches the momentum p only through T' = T_M − d̂, so p/T' (from r) is the
    observer-closed plant θ̇_SRC/T'."""
    data = psrc_bode(SRC, TRUE, impl)
    tag = "digital" if impl is not None else "continuous"
    curve = data.curve(f"P_SRC with SRCDOB ({tag})")
    band = (curve.omega > 1.0) & (curve.omega < 3000.0)
    w = curve.omega[band]
    loop = closed_loop(SRC, TRUE, impl)
    resp = {
        name: loop.freqresp(w, "r", name)
        for name in (
            "theta_M",
            "theta_L",
            "omega_M",
            "omega_L",
            "d_hat",
            "T_M_cmd" if impl is not None else "T_M",
        )
    }
    if impl is not None:
        diff = (1 - np.exp(-1j * w * impl.sample_time)) / impl.sample_time  # backward difference
        vel_M, vel_L = diff * resp["theta_M"], diff * resp["theta_L"]
        T_prime = resp["T_M_cmd"] - resp["d_hat"]
    else:
        vel_M, vel_L = resp["omega_M"], resp["omega_L"]
        T_prime = resp["T_M"] - resp["d_hat"]
    p = (
        SRC.alpha * vel_M
        + SRC.beta * resp["theta_M"]
        + SRC.gamma * vel_L
        + (SRC.delta * resp["theta_L"])
    )  # eq. (14)
    assert_allclose(curve.response[band], p / T_prime / (1j * w), rtol=1e-6)


def test_psrc_times_s2_is_one_for_the_nominal_curve() -> None:
    data = psrc_times_s2(psrc_bode(SRC, TRUE, IMPL))
    assert_allclose(data.curve("1/s² (nominal)").response, 1.0, rtol=1e-12)
    assert data.ylim_db == (-20.0, 20.0)
