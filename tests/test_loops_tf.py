"""Cross-check of srcdob.loops (issue 3, item 7): digital closed-loop stability by state-space
eigenvalues against an independent transfer-function loop in high precision (tf_precision)."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest
from mpmath import mp
from numpy.testing import assert_allclose
from scipy.optimize import linear_sum_assignment
from tf_precision import DIGITS, TFLoop, controller_tf, plant_tf, polyval, tf_loop

from srcdob.controllers import PID, PIDDOB, SRC, SRCDOB, Controller
from srcdob.digital import controller_ss
from srcdob.loops import ClosedLoop, closed_loop
from srcdob.params import Implementation, knee_params
from srcdob.plant import frequency_grid, sampled_plant

KNEE = knee_params()
IMPL = Implementation(sample_time=1e-4, delay_samples=1)
W_Q_SRCDOB, W_Q_DOB = 1200 * math.pi, 50 * math.pi  # the paper's observer cut-offs

# ω_C above which the digital loop (10 kHz, one sample of delay, J_L = 0.2) is unstable:
# 2019 rad/s (SRC), 1033 (SRC+SRCDOB), 1745 (PID+DOB), 1.7–2e3 (PID); 371 for SRC+SRCDOB with
# two samples of delay (bisection on the eigenvalues; the cases below sit ±1 % around it).
UNSTABLE_W_C = 2500.0


def _controllers(omega_C: float) -> dict[str, Controller]:
    return {
        "src": SRC(KNEE, omega_C),
        "src-bmn": SRC(KNEE, omega_C, b_mn_zero=False),
        "srcdob": SRCDOB(KNEE, omega_C, W_Q_SRCDOB),
        "srcdob-bmn": SRCDOB(KNEE, omega_C, W_Q_SRCDOB, b_mn_zero=False),
        "piddob": PIDDOB(KNEE, omega_C, W_Q_DOB),
        "pid": PID(KNEE, omega_C),
    }


def _cases() -> dict[str, tuple[Controller, float, Implementation]]:
    cases = {
        f"{name}-wc{omega_C:.0f}-JL{jl}-d1": (ctrl, jl, IMPL)
        for omega_C in (50 * math.pi, 100 * math.pi, UNSTABLE_W_C)
        for name, ctrl in _controllers(omega_C).items()
        for jl in (0.05, 0.2, 0.3)
    }
    for delay in (0, 2):
        impl = Implementation(sample_time=1e-4, delay_samples=delay)
        for name in ("srcdob", "piddob", "src"):
            for jl in (0.05, 0.3):
                ctrl = _controllers(100 * math.pi)[name]
                cases[f"{name}-wc314-JL{jl}-d{delay}"] = (ctrl, jl, impl)
    # close to the stability boundary, where a wrong root would flip the verdict
    for omega_C in (1022.3, 1042.9):
        cases[f"srcdob-wc{omega_C}-JL0.2-d1"] = (SRCDOB(KNEE, omega_C, W_Q_SRCDOB), 0.2, IMPL)
    impl2 = Implementation(sample_time=1e-4, delay_samples=2)
    for omega_C in (367.2, 374.6):
        cases[f"srcdob-wc{omega_C}-JL0.2-d2"] = (SRCDOB(KNEE, omega_C, W_Q_SRCDOB), 0.2, impl2)
    return cases


CASES = _cases()


@cache
def _loops(case: str) -> tuple[TFLoop, ClosedLoop]:
    ctrl, jl, impl = CASES[case]
    p = KNEE.with_values(J_L=jl)
    return tf_loop(ctrl, p, impl), closed_loop(ctrl, p, impl)


@pytest.mark.parametrize("case", CASES)
def test_stability_verdict_agrees(case: str) -> None:
    tf, cl = _loops(case)
    assert tf.is_stable == cl.is_stable
    # the spectral radius itself, not only its side of 1 (float eigenvalues: ~1e-13)
    assert_allclose(tf.max_abs, np.abs(cl.poles).max(), rtol=1e-9)


@pytest.mark.parametrize("case", CASES)
def test_roots_match_eigenvalues(case: str) -> None:
    """Every root of the characteristic polynomial is a closed-loop eigenvalue (one-to-one,
    within 1e-6 on the unit-circle scale; measured ≤ 2e-13). The eigenvalues left over are the
    exact zeros of the state-space controller's non-minimal part: the observer types hold
    θ_M[k−1] (and θ_L[k−1]) for the velocity estimates and e[k−1] for the derivative, all poles
    at z = 0, of which the least common denominator keeps one."""
    tf, cl = _loops(case)
    roots, eig = np.array(tf.roots_complex()), cl.poles
    distance = np.abs(roots[:, None] - eig[None, :])
    rows, cols = linear_sum_assignment(distance)
    assert rows.size == roots.size
    assert distance[rows, cols].max() <= 1e-6
    left_over = np.delete(eig, cols)
    ctrl = CASES[case][0]
    expected = {SRCDOB: 2, PIDDOB: 1, SRC: 0, PID: 0}[type(ctrl)]
    assert left_over.size == expected
    assert np.all(np.abs(left_over) < 1e-10)


def test_case_table_has_both_verdicts() -> None:
    verdicts = {name: _loops(name)[1].is_stable for name in CASES}
    assert set(verdicts.values()) == {True, False}
    assert not verdicts["srcdob-wc1042.9-JL0.2-d1"]
    assert verdicts["srcdob-wc1022.3-JL0.2-d1"]


@pytest.mark.parametrize("jl", [0.05, 0.3])
def test_plant_tf_matches_zoh_frequency_response(jl: float) -> None:
    """T_M → θ_M, θ_L from Faddeev–LeVerrier at mp precision against the float ZOH plant
    (balanced before its matrix exponential, so even the tiny θ_L entry of Γ,
    ~T_s⁴ K n/(J_M J_L), is accurate: unbalanced it was right to 5e-8 only, 5e-5 of the θ_L
    response at Nyquist)."""
    p = KNEE.with_values(J_L=jl)
    w = frequency_grid(p, IMPL, n=60)
    ss = sampled_plant(p, IMPL.sample_time).select(["T_M"], ["theta_M", "theta_L"])
    H_ss = ss.freqresp(w)[:, 0, :]
    with mp.workdps(DIGITS):
        N_M, N_L, D = plant_tf(p, IMPL.sample_time)
        z = [mp.expj(x * IMPL.sample_time) for x in w]
        H = np.array([[complex(polyval(N, x) / polyval(D, x)) for x in z] for N in (N_M, N_L)])
    assert_allclose(H[0], H_ss[0], rtol=1e-6)
    assert_allclose(H[1], H_ss[1], rtol=1e-6)


@pytest.mark.parametrize("name", ["src", "src-bmn", "srcdob", "srcdob-bmn", "piddob", "pid"])
def test_controller_tf_matches_controller_ss(name: str) -> None:
    """The blocks of difference_equations, combined, are the state-space controller
    (θ_M, θ_L → T_M; measured ≤ 7e-11, the float realisation's rounding)."""
    ctrl = _controllers(50 * math.pi)[name]
    w = frequency_grid(KNEE, IMPL, n=60)
    H_ss = controller_ss(ctrl, IMPL).select(["theta_M", "theta_L"], ["T_M"]).freqresp(w)[0]
    with mp.workdps(DIGITS):
        k_M, k_L, d_K = controller_tf(ctrl, IMPL)
        z = [mp.expj(x * IMPL.sample_time) for x in w]
        H = np.array([[complex(polyval(k, x) / polyval(d_K, x)) for x in z] for k in (k_M, k_L)])
    assert_allclose(H, H_ss, rtol=1e-9, atol=1e-12 * np.abs(H_ss).max())


@pytest.mark.parametrize(
    "case", ["srcdob-wc157-JL0.2-d1", "src-wc314-JL0.3-d1", "piddob-wc157-JL0.05-d1"]
)
def test_precision_is_converged(case: str) -> None:
    """30 more digits move no root by more than 1e-40: DIGITS is enough."""
    ctrl, jl, impl = CASES[case]
    p = KNEE.with_values(J_L=jl)
    base = _loops(case)[0]
    finer = tf_loop(ctrl, p, impl, digits=DIGITS + 30)
    with mp.workdps(DIGITS + 30):
        worst = max(min(abs(r - s) for s in finer.roots) for r in base.roots)
    assert worst < 1e-40


def test_fifteen_digits_are_not_enough() -> None:
    """Why the route needs more than 16 digits: the same polynomials at 15 digits put the
    roots ~1e-5 away from the eigenvalues (the loop clusters poles near z = 1)."""
    ctrl, jl, impl = CASES["srcdob-wc157-JL0.2-d1"]
    coarse = tf_loop(ctrl, KNEE.with_values(J_L=jl), impl, digits=15)
    eig = _loops("srcdob-wc157-JL0.2-d1")[1].poles
    roots = np.array(coarse.roots_complex())
    distance = np.abs(roots[:, None] - eig[None, :])
    rows, cols = linear_sum_assignment(distance)
    assert distance[rows, cols].max() > 1e-6
