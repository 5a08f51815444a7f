"""Pole placement of the feedback controllers, derived by coefficient matching (section IV).

A PID ``C(s) = k_p + k_i/s + k_d s`` on a plant ``1/(J s²)`` gives the closed-loop
characteristic polynomial ``J s³ + k_d s² + k_p s + k_i``; placing all three roots at
``s = −ω_C`` ("a multiple root", section IV) fixes the gains.  For SRC the plant is the nominal
SRC plant ``P_SRCn = 1/s²`` (eq. (10)), so ``J = 1``; for the conventional PID (+ DOB) it is the
rigid body of ``P_MMn`` as the DOB nominalises it, ``J = J_Mn + J_Ln/n²``.

>>> gains = pid_multiple_root_gains()
>>> gains["kd"], gains["kp"], gains["ki"]
(3*J*omega_C, 3*J*omega_C**2, J*omega_C**3)
"""

from __future__ import annotations

from functools import cache

import sympy as sp

__all__ = ["pid_multiple_root_gains", "placement_symbols"]


@cache
def placement_symbols() -> tuple[sp.Symbol, sp.Symbol, sp.Symbol]:
    """``(s, omega_C, J)``: Laplace variable, placed root, inertia of the plant 1/(J s²)."""
    s = sp.Symbol("s")
    omega_C, J = sp.symbols("omega_C J", positive=True)
    return s, omega_C, J


@cache
def pid_multiple_root_gains() -> dict[str, sp.Expr]:
    """PID gains placing the three closed-loop roots of ``1/(J s²)`` at ``−ω_C``."""
    s, omega_C, J = placement_symbols()
    kp, ki, kd = sp.symbols("k_p k_i k_d")
    # closed loop of C = (kd s² + kp s + ki)/s around 1/(J s²): J s³ + kd s² + kp s + ki
    characteristic = sp.Poly(J * s**3 + kd * s**2 + kp * s + ki, s)
    target = sp.Poly(J * (s + omega_C) ** 3, s)
    equations = [
        a - b for a, b in zip(characteristic.all_coeffs(), target.all_coeffs(), strict=True)
    ]
    if equations[0] != 0:  # the leading coefficients are both J by construction
        raise ArithmeticError("characteristic and target polynomials differ in degree")
    (solution,) = sp.linsolve(equations[1:], [kd, kp, ki])
    return {"kd": solution[0], "kp": solution[1], "ki": solution[2]}
