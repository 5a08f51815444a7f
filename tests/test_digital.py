"""Tests of srcdob.digital: the digital controller, its difference equations, the ideal one."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose

from srcdob.controllers import PID, PIDDOB, SRC, SRCDOB, Controller
from srcdob.digital import controller_ss, difference_equations
from srcdob.errors import InputError
from srcdob.params import Implementation, knee_params

KNEE = knee_params()
IMPL = Implementation(sample_time=1e-4, delay_samples=1)
SRC_DOB = SRCDOB(KNEE, 50 * math.pi, 1200 * math.pi)
CONTROLLERS: dict[str, Controller] = {
    "src": SRC(KNEE, 50 * math.pi),
    "src-bmn": SRC(KNEE, 50 * math.pi, b_mn_zero=False),
    "src+srcdob": SRC_DOB,
    "src+srcdob-bmn": SRCDOB(KNEE, 50 * math.pi, 1200 * math.pi, b_mn_zero=False),
    "pid+dob": PIDDOB(KNEE, 60 * math.pi, 50 * math.pi),
    "pid": PID(KNEE, 60 * math.pi),
}


class _Filter:
    """Direct-form difference equation a(z⁻¹) y = b(z⁻¹) x, stepped by hand."""

    def __init__(self, block: dict[str, Any]) -> None:
        self.b: list[float] = block["b"]
        self.a: list[float] = block["a"]
        self.x = [0.0] * len(self.b)
        self.y = [0.0] * len(self.a)

    def output(self, x: float) -> float:
        past = sum(bi * xi for bi, xi in zip(self.b[1:], self.x[:-1], strict=False))
        past -= sum(ai * yi for ai, yi in zip(self.a[1:], self.y[:-1], strict=False))
        return (self.b[0] * x + past) / self.a[0]

    def commit(self, x: float, y: float) -> None:
        self.x = [x, *self.x[:-1]]
        self.y = [y, *self.y[:-1]]

    def step(self, x: float) -> float:
        y = self.output(x)
        self.commit(x, y)
        return y


def _run_blocks(
    eqs: dict[str, Any], r: np.ndarray, th_M: np.ndarray, th_L: np.ndarray
) -> np.ndarray:
    """The controller as a drive would run it, block by block from the coefficient lists."""
    blocks = {name: _Filter(block) for name, block in eqs["blocks"].items()}
    weights, n = eqs["error_weights"], eqs["n"]
    out = np.zeros(r.size)
    for k in range(r.size):
        e_M, e_L = n * r[k] - th_M[k], r[k] - th_L[k]
        sig = {"e_M": e_M, "e_L": e_L, "theta_M": th_M[k], "theta_L": th_L[k]}
        sig["e_I"] = sum(w * sig[name] for name, w in eqs["integrator_weights"].items())
        for name in ("I_SRC", "omega_M_hat", "omega_L_hat"):
            if name in blocks:
                sig[name] = blocks[name].step(sig[eqs["blocks"][name]["input"]])
        e = sum(w * sig.get(name, 0.0) for name, w in weights.items())
        torque = blocks["C_FB"].step(e)
        if "Q" in blocks:
            p = sum(w * sig[name] for name, w in eqs["momentum_weights"].items())
            z = blocks["Q"].output(0.0)  # b0 = 0: z[k] needs only past inputs
            torque += z - eqs["omega_Q"] * p
            blocks["Q"].commit(torque + eqs["omega_Q"] * p, z)
        out[k] = torque
    return out


def _inputs(steps: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t = np.arange(steps) * IMPL.sample_time
    rng = np.random.default_rng(3)
    r = 0.1 * np.sin(2 * math.pi * 5 * t)
    th_M = KNEE.n * r + 1e-3 * rng.standard_normal(steps)
    th_L = r + 1e-5 * rng.standard_normal(steps)
    return r, th_M, th_L


@pytest.mark.parametrize("ctrl", CONTROLLERS.values(), ids=CONTROLLERS.keys())
def test_difference_equations_reproduce_the_state_space(ctrl: Controller) -> None:
    eqs = difference_equations(ctrl, IMPL)
    json.dumps(eqs)  # ready to paste into firmware tooling
    r, th_M, th_L = _inputs(400)
    sys = controller_ss(ctrl, IMPL)
    _, y, _ = scipy.signal.dlsim(
        (sys.A, sys.B, sys.C, sys.D, IMPL.sample_time), np.column_stack([r, th_M, th_L])
    )
    ours = _run_blocks(eqs, r, th_M, th_L)
    assert_allclose(ours, y[:, 0], rtol=0, atol=1e-9 * np.max(np.abs(y)))
    overall = sum(
        scipy.signal.lfilter(eqs["controller"][name]["b"], eqs["controller"][name]["a"], u)
        for name, u in zip(sys.inputs, (r, th_M, th_L), strict=True)
    )
    # the overall polynomials have up to four roots at z = 1 (β ≠ 0): ill-conditioned, so
    # they hold to 1e-4 only; the blocks above are what a drive should run
    assert_allclose(overall, y[:, 0], rtol=0, atol=1e-4 * np.max(np.abs(y)))


@pytest.mark.parametrize("ctrl", CONTROLLERS.values(), ids=CONTROLLERS.keys())
def test_overall_polynomials_equal_scipy_ss2tf(ctrl: Controller) -> None:
    """The rank-one determinant numerator is scipy's ss2tf computation, bit for bit."""
    sys = controller_ss(ctrl, IMPL)
    overall = difference_equations(ctrl, IMPL)["controller"]
    for j, name in enumerate(sys.inputs):
        num, den = scipy.signal.ss2tf(sys.A, sys.B, sys.C, sys.D, input=j)
        assert overall[name]["b"] == [float(c) for c in num[0]]
        assert overall[name]["a"] == [float(c) for c in den]


def test_block_coefficients() -> None:
    ctrl = SRC_DOB
    blocks = difference_equations(ctrl, IMPL)["blocks"]
    a = math.exp(-ctrl.omega_Q * IMPL.sample_time)
    assert_allclose(blocks["Q"]["b"], [0.0, 1 - a], rtol=1e-15)
    assert_allclose(blocks["Q"]["a"], [1.0, -a], rtol=1e-15)
    assert_allclose(blocks["omega_M_hat"]["b"], [1e4, -1e4], rtol=1e-12)
    assert_allclose(blocks["I_SRC"]["b"], [0.0, 1e-4], rtol=1e-15)
    weights = difference_equations(ctrl, IMPL)["integrator_weights"]
    assert weights == {"e_M": 0.0, "e_L": ctrl.delta}  # β = 0: the B_Mn = 0 design
    assert "omega_L_hat" not in difference_equations(CONTROLLERS["pid+dob"], IMPL)["blocks"]


@pytest.mark.parametrize("ctrl", CONTROLLERS.values(), ids=CONTROLLERS.keys())
def test_digital_controller_tends_to_the_ideal_one(ctrl: Controller) -> None:
    """At frequencies far below Nyquist, the digital controller behaves as the ideal one with
    true velocities ω = jω θ (backward differences and Euler integrators converge)."""
    fast = Implementation(sample_time=1e-7, delay_samples=0)
    w = np.array([3.0, 30.0, 300.0])
    digital = controller_ss(ctrl, fast).freqresp(w)[0]  # from r, θ_M, θ_L
    ideal = controller_ss(ctrl, None).freqresp(w)[0]  # r, θ_M, θ_L, ω_M, ω_L, r_dot
    expected = np.array(
        [ideal[0] + 1j * w * ideal[5], ideal[1] + 1j * w * ideal[3], ideal[2] + 1j * w * ideal[4]]
    )
    assert_allclose(digital, expected, rtol=2e-3)


def test_delay_option_multiplies_by_z_to_the_minus_d() -> None:
    ctrl = SRC_DOB
    impl = Implementation(sample_time=1e-4, delay_samples=2)
    w = np.geomspace(1.0, 3e4, 20)
    plain = controller_ss(ctrl, impl).freqresp(w)
    delayed = controller_ss(ctrl, impl, include_delay=True).freqresp(w)
    assert_allclose(delayed, plain * np.exp(-2j * w * 1e-4), rtol=1e-9)
    with pytest.raises(InputError, match="include_delay"):
        controller_ss(ctrl, None, include_delay=True)


def test_extra_outputs_and_names() -> None:
    sys = controller_ss(CONTROLLERS["src+srcdob"], IMPL, extra_outputs=True)
    assert sys.outputs == ("T_M", "e_SRC", "d_hat")
    assert sys.inputs == ("r", "theta_M", "theta_L")
    assert controller_ss(CONTROLLERS["pid"], None).inputs[-1] == "r_dot"


def test_difference_equations_need_an_implementation() -> None:
    with pytest.raises(InputError, match="impl"):
        difference_equations(CONTROLLERS["src"], None)  # type: ignore[arg-type]
