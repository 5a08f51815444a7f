"""The plant derived from the equations of motion, and the SRC/SRCDOB derivations."""

from __future__ import annotations

import sympy as sp

from srcdob.symbolic.model import derive_plant, gen
from srcdob.symbolic.ratio import Ratio
from srcdob.symbolic.src import (
    closed_loop,
    design_parameters,
    final_value,
    q_filter,
    solve_src_parameters,
    src_plant,
    srcdob_estimate,
)

S, J_M, B_M, J_L, B_L, K, N = sp.symbols("s J_M B_M J_L B_L K n")


def test_plant_matches_hand_derivation() -> None:
    p = derive_plant()
    D = (J_M * S**2 + B_M * S + K) * (J_L * S**2 + B_L * S + N**2 * K) - N**2 * K**2
    want = {
        "P_MM": (J_L * S**2 + B_L * S + N**2 * K) / D,
        "P_LM": N * K / D,
        "P_ML": N * K / D,
        "P_LL": (J_M * S**2 + B_M * S + K) / D,
    }
    for name, tf in p.items():
        assert sp.cancel(tf.cancelled() - want[name]) == 0, name
    assert sp.expand(p.D_M.as_expr() - D) == 0


def test_nominal_plant_uses_subscript_n() -> None:
    names = derive_plant(nominal=True).P_MM.free_names()
    assert names == {"s", "J_Mn", "B_Mn", "J_Ln", "B_Ln", "K_n", "n"}


def test_src_parameters() -> None:
    solution, free = solve_src_parameters()
    assert free == 0
    assert solution["gamma"] == sp.Symbol("J_Ln") / N
    assert design_parameters(b_mn_zero=True).beta.is_zero()


def test_src_plant_not_nominal_with_bmn_zero_design() -> None:
    # designing with B_Mn = 0 on a plant whose B_Mn ≠ 0 does not give exactly 1/s²
    value = src_plant(derive_plant(nominal=True), design_parameters(True))
    assert not value.equals(Ratio.of(1) / gen("s") ** 2)


def test_srcdob_estimate_detects_modelling_error() -> None:
    est = srcdob_estimate(derive_plant(), design_parameters(), q_filter())
    assert not est["T_M"].is_zero()  # a true plant ≠ nominal leaks T_M into the estimate


def test_final_value_pole_at_zero() -> None:
    s = gen("s")
    assert final_value(Ratio.of(1) / s) is None
    zero, half = final_value(s / (s + 1)), final_value((s + 2) / (s + 4))
    assert zero is not None
    assert zero.is_zero()
    assert half is not None
    assert half.equals(Ratio.of(1) / 2)


def test_pid_dob_load_step_error_is_transmission_deflection() -> None:
    loop = closed_loop("pid", derive_plant(), None, observer=True)
    value = final_value(loop.tf("e_L", "d_L"))
    assert value is not None
    assert sp.cancel(value.cancelled() - 1 / (N**2 * K)) == 0


def test_closed_loop_characteristic_degree() -> None:
    # plant (4) + SRC integrators (1) + PID integrator (1) + Q filter (1) = 7
    loop = closed_loop("src", derive_plant(), design_parameters(), observer=True)
    assert sp.Poly(loop.characteristic.as_expr(), S).degree() == 7
