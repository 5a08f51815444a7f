"""The numeric bridge (sympy → casadi, the compiled scalars), and the derived transfer
functions against an independent state-space model (sympy evaluated at 30 digits)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from srcdob.symbolic.compile import to_casadi
from srcdob.symbolic.model import derive_plant
from srcdob.symbolic.ratio import Ratio
from srcdob.symbolic.src import (
    design_parameters,
    q_filter,
    src_plant,
    srcdob_estimate,
    srcdob_nominalised_plant,
)


def _derived() -> dict[str, sp.Expr]:
    """The derived transfer functions in s: the plant (1)–(4), the SRC plant (13) and the plant
    nominalised by the SRCDOB (20) (designed with and without B_Mn), the SRCDOB estimate's
    response to T_M, d_M and d_L on the true plant (16)/(17)."""
    true = derive_plant()
    out: dict[str, Ratio] = dict(true.items())
    for source, tf in srcdob_estimate(true, design_parameters(), q_filter()).items():
        out[f"dhat_SRC/{source}"] = tf
    for b_mn_zero in (False, True):
        params = design_parameters(b_mn_zero)
        suffix = "_bmn0" if b_mn_zero else ""
        out[f"P_SRC{suffix}"] = src_plant(true, params)
        out[f"P_SRCDOB{suffix}"] = srcdob_nominalised_plant(true, params, q_filter())
    return {name: tf.cancelled() for name, tf in out.items()}


MODEL = _derived()


def _log(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda x: 10.0**x)


PLANT = st.fixed_dictionaries(
    {
        "J_M": _log(1e-6, 1e-2),
        "B_M": st.one_of(st.just(0.0), _log(1e-7, 1e-3)),
        "J_L": _log(1e-3, 10.0),
        "B_L": st.one_of(st.just(0.0), _log(1e-3, 50.0)),
        "K": _log(0.05, 100.0),
        "n": st.floats(1.0, 200.0),
    }
)
NOMINAL = st.fixed_dictionaries(
    {
        "J_Mn": _log(1e-6, 1e-2),
        "B_Mn": _log(1e-7, 1e-3),
        "J_Ln": _log(1e-3, 10.0),
        "B_Ln": _log(1e-3, 50.0),
        "omega_Q": _log(10.0, 1e4),
    }
)
OMEGA = _log(0.1, 1e4)


def _state_space(p: dict[str, float], omega: float) -> np.ndarray:
    """Independent model: x = (θ_M, ω_M, θ_L, ω_L), inputs T_M and τ_L (acting on the load)."""
    J_M, B_M, J_L, B_L, K, n = (p[k] for k in ("J_M", "B_M", "J_L", "B_L", "K", "n"))
    A = np.array(
        [
            [0, 1, 0, 0],
            [-K / J_M, -B_M / J_M, n * K / J_M, 0],
            [0, 0, 0, 1],
            [n * K / J_L, 0, -(n**2) * K / J_L, -B_L / J_L],
        ]
    )
    B = np.array([[0, 0], [1 / J_M, 0], [0, 0], [0, 1 / J_L]])
    C = np.array([[1, 0, 0, 0], [0, 0, 1, 0]])
    return C @ np.linalg.solve(1j * omega * np.eye(4) - A, B)  # rows θ_M, θ_L; cols T_M, τ_L


def _scale(name: str, values: dict[str, float], omega: float) -> float:
    """Size of the terms that make up the response: Σ|c_k||s|^k over |den(s)|.

    A response near a zero (an anti-resonance) is a difference of such terms, so its rounding
    error scales with this, not with the (tiny) result."""
    s = sp.Symbol("s")
    subs = {sp.Symbol(k): v for k, v in values.items()}
    num, den = sp.fraction(sp.together(MODEL[name]))
    num_c = [complex(c) for c in sp.Poly(sp.expand(num.subs(subs)), s).all_coeffs()]
    den_c = [complex(c) for c in sp.Poly(sp.expand(den.subs(subs)), s).all_coeffs()]
    x = 1j * omega
    size = sum(abs(c) * abs(x) ** (len(num_c) - 1 - i) for i, c in enumerate(num_c))
    return float(size / abs(np.polyval(den_c, x)))


def _all_ways(name: str, values: dict[str, float], omega: float) -> list[complex]:
    expr = MODEL[name]
    subs = {x: values[x.name] for x in expr.free_symbols if x.name != "s"}
    return [complex(sp.N(expr.subs(subs | {sp.Symbol("s"): sp.I * omega}), 30))]


@settings(max_examples=30, deadline=None)
@given(p=PLANT, omega=OMEGA)
def test_plant_tfs_agree(p: dict[str, float], omega: float) -> None:
    H = _state_space(p, omega)
    reference = {"P_MM": H[0, 0], "P_LM": H[1, 0], "P_ML": H[0, 1], "P_LL": H[1, 1]}
    for name, want in reference.items():
        tolerance = 1e-7 * abs(want) + 1e-10 * _scale(name, p, omega)
        for got in _all_ways(name, p, omega):
            assert abs(got - want) <= tolerance, name


@settings(max_examples=20, deadline=None)
@given(p=PLANT, nominal=NOMINAL, omega=OMEGA, b_mn_zero=st.booleans())
def test_src_plant_and_nominalisation_agree(
    p: dict[str, float], nominal: dict[str, float], omega: float, b_mn_zero: bool
) -> None:
    values = p | nominal
    H = _state_space(p, omega)
    s = 1j * omega
    beta = 0.0 if b_mn_zero else nominal["B_Mn"]
    a = nominal["J_Mn"] * s + beta
    g = (nominal["J_Ln"] * s + nominal["B_Ln"]) / p["n"]
    p_src = (a * H[0, 0] + g * H[1, 0]) / s  # eq. (13) from the state-space responses
    Q = nominal["omega_Q"] / (s + nominal["omega_Q"])
    p_dob = s * p_src / (1 - Q + Q * s**2 * p_src)  # eq. (20) with the SRCDOB closed
    suffix = "_bmn0" if b_mn_zero else ""
    for name, want in ((f"P_SRC{suffix}", p_src), (f"P_SRCDOB{suffix}", p_dob)):
        for got in _all_ways(name, values, omega):
            assert abs(got - want) <= 1e-6 * abs(want), name


def test_to_casadi_translates_and_refuses() -> None:
    a, b = sp.symbols("a b")
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [to_casadi(a**2 / (b + a) - 3 * a, {a: x, b: 2.0})])
    assert abs(float(f(1.5)) - (1.5**2 / 3.5 - 4.5)) < 1e-15
    with pytest.raises(TypeError, match="cannot translate"):
        to_casadi(sp.sin(a), {a: 1.0})


@settings(max_examples=20, deadline=None)
@given(p=PLANT, nominal=NOMINAL, omega=OMEGA)
def test_srcdob_estimate_agrees(
    p: dict[str, float], nominal: dict[str, float], omega: float
) -> None:
    """d̂ = Q(T_M − s θ̇_SRC) (16), from the state-space responses, per unit T_M, d_M and d_L."""
    values = p | nominal
    H = _state_space(p, omega)
    s = 1j * omega
    a = nominal["J_Mn"] * s + nominal["B_Mn"]
    g = (nominal["J_Ln"] * s + nominal["B_Ln"]) / p["n"]
    Q = nominal["omega_Q"] / (s + nominal["omega_Q"])
    via_u = s * (a * H[0, 0] + g * H[1, 0])  # s·θ̇_SRC per unit of T_M − d_M
    via_load = s * (a * H[0, 1] + g * H[1, 1])  # per unit of a torque on the load (= −d_L)
    reference = {"T_M": Q * (1 - via_u), "d_M": Q * via_u, "d_L": Q * via_load}
    for source, want in reference.items():
        for got in _all_ways(f"dhat_SRC/{source}", values, omega):
            # T_M's term is Q(1 − s θ̇_SRC/u): a difference of O(|Q|) terms, exactly 0 when the
            # plant is nominal, so its rounding error scales with |Q|, not with the result
            assert abs(got - want) <= 1e-6 * abs(want) + 1e-9 * abs(Q), source


def test_scalars_agree() -> None:
    from srcdob.symbolic.compile import compiled_scalars

    scalars = compiled_scalars()
    values = {"J_Mn": 4e-5, "B_Mn": 1e-5, "J_Ln": 0.1, "B_Ln": 10.0, "n": 120.0,
              "J_M": 4e-5, "J_L": 0.1, "K": 1.05, "omega_C": 50 * math.pi, "J": 1.0}  # fmt: skip
    want = {
        "alpha": 4e-5, "beta": 1e-5, "gamma": 0.1 / 120, "delta": 10.0 / 120,
        "omega_a_squared": 120**2 * 1.05 / 0.1,
        "omega_r_squared": 1.05 / 4e-5 + 120**2 * 1.05 / 0.1,
        "kd": 3 * 50 * math.pi, "kp": 3 * (50 * math.pi) ** 2, "ki": (50 * math.pi) ** 3,
    }  # fmt: skip
    for name, value in want.items():
        c = scalars[name]
        args = {k: values[k] for k in c.params}
        np.testing.assert_allclose(c(**args), value, rtol=1e-13, err_msg=name)
        np.testing.assert_allclose(float(c.casadi(*args.values())), value, rtol=1e-13)
