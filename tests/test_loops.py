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
from srcdob.loops import Mode, closed_loop, loop_response, loop_transfer, plant_response
from srcdob.params import Implementation, TwoInertiaParams, knee_params
from srcdob.plant import frequency_grid, plant_ss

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


def _exact_plant(p: TwoInertiaParams, omega: np.ndarray, Ts: float | None) -> np.ndarray:
    """``T_M → θ_M, θ_L`` in 50-digit mpmath from the parameters (exact physics of the floats:
    the matrix entries are formed in mpmath, so the rigid-body pole is exactly at s = 0)."""
    import mpmath as mp

    with mp.workdps(50):
        J_M, B_M, J_L, B_L, K, n = (mp.mpf(v) for v in (p.J_M, p.B_M, p.J_L, p.B_L, p.K, p.n))
        A = mp.matrix(
            [
                [0, 1, 0, 0],
                [-K / J_M, -B_M / J_M, n * K / J_M, 0],
                [0, 0, 0, 1],
                [n * K / J_L, 0, -n * n * K / J_L, -B_L / J_L],
            ]
        )
        b = mp.matrix([0, 1 / J_M, 0, 0])
        if Ts is not None:
            M = mp.zeros(5, 5)
            for i in range(4):
                M[i, 4] = b[i]
                for j in range(4):
                    M[i, j] = A[i, j]
            E = mp.expm(M * mp.mpf(Ts))
            A, b = E[:4, :4], E[:4, 4]
        out = np.empty((2, omega.size), dtype=complex)
        for k, w in enumerate(omega):
            jw = mp.mpc(0, 1) * mp.mpf(float(w))
            x = jw if Ts is None else mp.exp(jw * mp.mpf(Ts))
            X = mp.lu_solve(x * mp.eye(4) - A, b)
            out[:, k] = complex(X[0]), complex(X[2])
    return out


ACCURACY = {
    "knee": KNEE,
    "J_L = 0.05": KNEE.with_values(J_L=0.05),
    "J_L = 0.3": KNEE.with_values(J_L=0.3),
    "K = 100": KNEE.with_values(K=100.0),
    "B_L = 0": KNEE.with_values(J_L=0.3, B_L=0.0),
}


@pytest.mark.parametrize("impl", [IMPL, None], ids=["digital", "continuous"])
@pytest.mark.parametrize("p", ACCURACY.values(), ids=ACCURACY.keys())
def test_plant_response_against_50_digits(p: TwoInertiaParams, impl: Implementation | None) -> None:
    """1e-9 relative at every frequency, Nyquist (z = −1) included, in both channels (the
    Schur route had 3.8e-6 at z = −1 and 5.7e-5 in θ_L, measured ≤ 1.1e-10 now; the dense
    solve of the state space has up to 3.7e-7 at z = −1 on these plants)."""
    top = math.pi / IMPL.sample_time if impl is not None else 1e6
    w = np.concatenate([np.geomspace(1e-2, top, 40), [top]])
    exact = _exact_plant(p, w, impl.sample_time if impl is not None else None)
    ours = plant_response([p], w, impl)[0]
    assert_allclose(ours, exact, rtol=1e-9, atol=0)
    if impl is not None:
        assert w[-1] * impl.sample_time == math.pi  # the Nyquist point itself


def test_plant_response_outputs() -> None:
    H = plant_response([KNEE, KNEE.with_values(J_L=0.2)], [1.0, 10.0], IMPL, ["theta_L"])
    assert H.shape == (2, 1, 2)
    with pytest.raises(InputError, match="outputs"):
        plant_response([KNEE], [1.0], IMPL, ["omega_M"])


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
