"""Tests of srcdob.loops: closed loops, fixed modes, loop transfers, vectorised responses."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from srcdob.controllers import PID, PIDDOB, SRC, SRCDOB, Controller
from srcdob.digital import controller_ss
from srcdob.errors import InputError
from srcdob.loops import Mode, closed_loop, loop_response, loop_transfer
from srcdob.params import Implementation, TwoInertiaParams, knee_params
from srcdob.plant import frequency_grid, plant_ss, zoh

KNEE = knee_params()
IMPL = Implementation(sample_time=1e-4, delay_samples=1)
SRCDOB_PAPER = SRCDOB(KNEE, 50 * math.pi, 1200 * math.pi)
PIDDOB_PAPER = PIDDOB(KNEE, 60 * math.pi, 50 * math.pi)
RESONANCE = complex(-42.568312, 417.583808)  # the knee plant's oscillatory pole


def test_src_leaves_the_resonance_where_it_is() -> None:
    """SRC cancels the resonance instead of damping it: the plant's pole pair stays a
    closed-loop pole (exactly with β = B_Mn; nearly in the B_Mn = 0 design)."""
    modes = closed_loop(SRC(KNEE, 50 * math.pi), KNEE, None).fixed_modes(tol=1e-4)
    upper = [m for m in modes if m.pole.imag > 0]
    assert len(upper) == 1
    assert_allclose(upper[0].pole, -42.56 + 417.57j, atol=0.01)
    assert_allclose(upper[0].damping, 0.1014, atol=1e-4)
    exact = SRCDOB(KNEE, 50 * math.pi, 1200 * math.pi, b_mn_zero=False)
    poles = [m.pole for m in closed_loop(exact, KNEE, None).fixed_modes(tol=1e-8)]
    assert_allclose(min(poles, key=lambda p: abs(p - RESONANCE)), RESONANCE, rtol=1e-8)


CASES = {
    f"{ctrl.name}{'-bmn' if getattr(ctrl, 'b_mn_zero', True) is False else ''}"
    f"-wc{ctrl.omega_C:.0f}-{jl}-{'digital' if impl else 'ideal'}": (ctrl, jl, impl)
    for ctrl in (
        SRC(KNEE, 50 * math.pi),
        SRCDOB_PAPER,
        PIDDOB_PAPER,
        PID(KNEE, 60 * math.pi),
        SRC(KNEE, 50 * math.pi, b_mn_zero=False),
        PID(KNEE, 4000.0),
        SRC(KNEE, 2000.0),
        SRC(KNEE, 2500.0),
    )
    for jl in (0.05, 0.2, 0.3, 1.0)  # J_L = 10 J_Ln: the observers' loops become unstable
    for impl in (None, IMPL)
}


def _tf_loop_stable(ctrl: Controller, p: TwoInertiaParams, impl: Implementation | None) -> bool:
    """Stability of the loop built from transfer functions.

    Ideal loops: python-control transfer functions. Digital loops: the 60-digit route of
    :mod:`tf_precision` (plant ZOH in mpmath, controller from its difference-equation blocks),
    because in float64 polynomials the digital SRC loop's ~9 poles near z = 1 come out at
    |z| ≈ 1.1 (python-control's tf loop of SRC+SRCDOB has degree 21 for a loop of order 9, and
    ``minreal`` leaves poles at |z| = 1.14): a failure of the polynomial route, not of the loop.
    """
    if impl is not None:
        from tf_precision import tf_loop

        return tf_loop(ctrl, p, impl).is_stable
    measured = ["theta_M", "theta_L", "omega_M", "omega_L"]
    K = controller_ss(ctrl, impl).select(measured, ["T_M"]).to_control()
    P = plant_ss(p).select(["T_M"], measured).to_control()
    L = 0
    for i in range(len(measured)):
        L = L - control.ss2tf(K[0, i]) * control.ss2tf(P[i, 0])
    S = control.feedback(control.tf([1], [1]), L)
    poles = control.minreal(S, tol=1e-9, verbose=False).poles()
    return bool(np.all(poles.real < 0))


@pytest.mark.parametrize(("ctrl", "jl", "impl"), list(CASES.values()), ids=list(CASES))
def test_stability_agrees_with_transfer_function_loop(
    ctrl: Controller, jl: float, impl: Implementation | None
) -> None:
    p = KNEE.with_values(J_L=jl)
    assert closed_loop(ctrl, p, impl).is_stable == _tf_loop_stable(ctrl, p, impl)


def test_case_table_has_unstable_loops() -> None:
    for digital in (False, True):
        verdicts = {
            closed_loop(ctrl, KNEE.with_values(J_L=jl), impl).is_stable
            for ctrl, jl, impl in CASES.values()
            if (impl is not None) == digital
        }
        assert verdicts == {True, False}


@pytest.mark.parametrize("impl", [None, IMPL], ids=["ideal", "digital"])
@pytest.mark.parametrize("ctrl", [SRCDOB_PAPER, PIDDOB_PAPER], ids=["srcdob", "dob"])
def test_observer_estimates_the_opposing_disturbance_at_dc(
    ctrl: Controller, impl: Implementation | None
) -> None:
    """Eq. (19): d̂ → d_M + d_L/n (nominal plant, low frequency)."""
    cl = closed_loop(ctrl, KNEE, impl)
    w = np.array([1e-3])
    assert_allclose(cl.freqresp(w, "d_M", "d_hat"), 1.0, rtol=1e-3)
    assert_allclose(cl.freqresp(w, "d_L", "d_hat"), 1.0 / KNEE.n, rtol=1e-3)


@pytest.mark.parametrize("impl", [None, IMPL], ids=["ideal", "digital"])
def test_b_mn_zero_design_zeroes_the_load_error(impl: Implementation | None) -> None:
    """Section III-C: with B_Mn = 0 in the design, e_L → 0 under a load step (and tracking)."""
    cl = closed_loop(SRCDOB_PAPER, KNEE.with_values(J_L=0.2), impl)
    w = np.array([1e-4])
    assert abs(cl.freqresp(w, "d_L", "e_L")[0]) < 1e-6
    assert abs(cl.freqresp(w, "r", "e_L")[0]) < 1e-3


@pytest.mark.parametrize("impl", [None, IMPL], ids=["ideal", "digital"])
@pytest.mark.parametrize("ctrl", [SRCDOB_PAPER, PIDDOB_PAPER], ids=["srcdob", "dob"])
def test_motor_sensitivity_is_one_over_one_plus_L(
    ctrl: Controller, impl: Implementation | None
) -> None:
    p = KNEE.with_values(J_L=0.2)
    w = np.geomspace(1.0, 3e4, 60)
    L = loop_transfer(ctrl, p, impl).freqresp(w)[0, 0]
    u_M = closed_loop(ctrl, p, impl).freqresp(w, "d_M", "u_M")
    assert_allclose(u_M, -1.0 / (1.0 + L), rtol=1e-7, atol=1e-12)  # d_M enters at the plant input


@pytest.mark.parametrize("impl", [None, IMPL], ids=["ideal", "digital"])
def test_closed_loop_freqresp_matches_python_control(impl: Implementation | None) -> None:
    cl = closed_loop(SRCDOB_PAPER, KNEE.with_values(J_L=0.2), impl)
    w = np.geomspace(1.0, 3e4, 100)
    sys = cl.system.select(["d_M", "d_L"], ["theta_L", "u_M", "e_SRC"])
    theirs = control.frequency_response(sys.to_control(), w).complex
    assert_allclose(sys.freqresp(w), theirs, rtol=1e-6)


@pytest.mark.parametrize("impl", [None, IMPL], ids=["ideal", "digital"])
@pytest.mark.parametrize("ctrl", [SRCDOB_PAPER, PIDDOB_PAPER], ids=["srcdob", "dob"])
def test_vectorised_loop_response_matches_loop_transfer(
    ctrl: Controller, impl: Implementation | None
) -> None:
    plants = [KNEE.with_values(J_L=j) for j in (0.05, 0.1, 0.2, 0.3)]
    w = frequency_grid(KNEE, impl)
    w = w[w >= 1.0]  # below, |L| > 1e10 and both sides lose digits to the poles at z = 1
    many = loop_response(ctrl, plants, w, impl)
    for k, p in enumerate(plants):
        one = loop_transfer(ctrl, p, impl).freqresp(w)[0, 0]
        assert_allclose(many[k], one, rtol=1e-5)


def test_modes_map_discrete_poles_to_the_s_plane() -> None:
    s = complex(-40.0, 400.0)
    mode = Mode.from_pole(np.exp(s * 1e-4), 1e-4)
    assert_allclose(mode.pole, s, rtol=1e-12)
    assert_allclose(
        [mode.frequency, mode.damping, mode.decay_rate], [abs(s), 40 / abs(s), 40.0], rtol=1e-12
    )
    assert Mode.from_pole(0.0, 1e-4).decay_rate == math.inf  # a delay state
    modes = closed_loop(SRCDOB_PAPER, KNEE, IMPL).modes()
    assert len(modes) == closed_loop(SRCDOB_PAPER, KNEE, IMPL).system.A.shape[0]


def test_closed_loop_signals() -> None:
    ideal = closed_loop(SRCDOB_PAPER, KNEE, None).system
    assert ideal.inputs == ("r", "d_M", "d_L", "r_dot")
    assert ideal.outputs[:8] == (
        "theta_M",
        "theta_L",
        "omega_M",
        "omega_L",
        "T_M",
        "u_M",
        "u_L",
        "e_L",
    )
    digital = closed_loop(SRCDOB_PAPER, KNEE, IMPL).system
    assert digital.inputs == ("r", "d_M", "d_L")
    assert "T_M_cmd" in digital.outputs
    with pytest.raises(InputError, match="plant"):
        closed_loop(SRCDOB_PAPER, "knee", IMPL)  # type: ignore[arg-type]


def test_batched_zoh_matches_scipy_expm() -> None:
    from srcdob.loops import _zoh_batch
    from srcdob.plant import plant_matrices

    plants = [KNEE.with_values(J_L=j) for j in (0.05, 0.3)] + [KNEE.with_values(K=100.0)]
    A = np.array([plant_matrices(p)[0] for p in plants])
    b = np.array([plant_matrices(p)[1][:, 0] for p in plants])
    Ad, bd = _zoh_batch(A, b, 1e-4)
    for k, p in enumerate(plants):
        ref = zoh(plant_ss(p), 1e-4)
        assert_allclose(Ad[k], ref.A, rtol=1e-11, atol=1e-15)
        assert_allclose(bd[k], ref.B[:, 0], rtol=1e-7)


FIXED = {
    "digital src+srcdob, nominal plant": (SRCDOB_PAPER, KNEE, IMPL, True),
    "ideal src+srcdob, nominal plant": (SRCDOB_PAPER, KNEE, None, True),
    "digital pid+dob": (PIDDOB_PAPER, KNEE, IMPL, False),
    "digital src+srcdob, J_L = 2 J_Ln": (SRCDOB_PAPER, KNEE.with_values(J_L=0.2), IMPL, False),
}


@pytest.mark.parametrize(("ctrl", "plant", "impl", "kept"), FIXED.values(), ids=FIXED.keys())
def test_fixed_modes_default_tolerance(
    ctrl: Controller, plant: TwoInertiaParams, impl: Implementation | None, kept: bool
) -> None:
    """Default 1 % (s-plane): the digital loop moves the pair SRC cancels by ~5e-4 only, and
    still finds it; a mode the feedback acts on moves by several per cent and is not listed."""
    upper = [m for m in closed_loop(ctrl, plant, impl).fixed_modes() if m.pole.imag > 0]
    if kept:
        assert len(upper) == 1
        assert_allclose(upper[0].pole, RESONANCE, rtol=1e-3)
    else:
        assert upper == []
