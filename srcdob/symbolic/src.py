"""SRC and SRCDOB derived exactly: parameters (11), SRC plant (9)/(13), θ_SRC (14)/(15),
the SRCDOB estimate (16)/(17)/(19), nominalisation (20), closed loops and final values (III-C).

Every result is a :class:`~srcdob.symbolic.ratio.Ratio`; an identity is checked by asking
whether the numerator of a difference is the zero polynomial.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp
from sympy.polys.rings import PolyElement

from srcdob.symbolic.model import Plant, derive_plant, gen, polynomial_determinant
from srcdob.symbolic.ratio import Ratio, poly_ring

__all__ = [
    "LoopResponses",
    "SRCParameters",
    "closed_loop",
    "design_parameters",
    "final_value",
    "free_parameters",
    "pid",
    "q_filter",
    "resonance_frequencies",
    "solve_src_parameters",
    "src_plant",
    "srcdob_estimate",
    "srcdob_nominalised_plant",
]


@dataclass(frozen=True)
class SRCParameters:
    """α, β, γ, δ of eq. (11)."""

    alpha: Ratio
    beta: Ratio
    gamma: Ratio
    delta: Ratio

    def motor_gain(self) -> Ratio:
        """(αs + β): multiplies θ_M in θ̇_SRC (eq. 14)."""
        return self.alpha * gen("s") + self.beta

    def load_gain(self) -> Ratio:
        """(γs + δ): multiplies θ_L in θ̇_SRC (eq. 14)."""
        return self.gamma * gen("s") + self.delta


def free_parameters() -> SRCParameters:
    return SRCParameters(gen("alpha"), gen("beta"), gen("gamma"), gen("delta"))


@cache
def design_parameters(b_mn_zero: bool = False) -> SRCParameters:
    """Eq. (11) from the nominal values; ``b_mn_zero`` designs with B_Mn = 0 (section III-C)."""
    n = gen("n")
    beta = Ratio.of(0) if b_mn_zero else gen("B_Mn")
    return SRCParameters(gen("J_Mn"), beta, gen("J_Ln") / n, gen("B_Ln") / n)


def src_plant(plant: Plant, params: SRCParameters) -> Ratio:
    """P_SRC = P_MM (α + β/s) + P_LM (γ + δ/s), eqs. (9) and (13)."""
    return (plant.P_MM * params.motor_gain() + plant.P_LM * params.load_gain()) / gen("s")


@cache
def solve_src_parameters() -> tuple[dict[str, sp.Expr], int]:
    """Solve P_SRCn = 1/s² for (α, β, γ, δ) by matching the coefficients in s.

    The condition is ``(αs+β) N_MM + (γs+δ) N_LM − D_M/s = 0`` with N the numerators of (1),
    (2): four equations, linear in the four unknowns.  Returns the solution and the dimension
    of the solution set (0: the solution is unique).
    """
    nominal = derive_plant(nominal=True)
    residual = src_plant(nominal, free_parameters()) * gen("s") ** 2 - 1
    s = sp.Symbol("s")
    coefficients = sp.Poly(residual.numer.as_expr(), s).all_coeffs()
    unknowns = sp.symbols("alpha beta gamma delta")
    (solution,) = sp.linsolve(coefficients, unknowns)
    free = set().union(*(sp.sympify(v).free_symbols for v in solution)) & set(unknowns)
    return dict(zip(("alpha", "beta", "gamma", "delta"), solution, strict=True)), len(free)


def q_filter() -> Ratio:
    """Q = ω_Q / (s + ω_Q), eq. (21)."""
    return gen("omega_Q") / (gen("s") + gen("omega_Q"))


def srcdob_estimate(true: Plant, params: SRCParameters, Q: Ratio) -> dict[str, Ratio]:
    """d̂_SRC = Q (T_M − s θ̇_SRC) (eq. 16) as coefficients of T_M, d_M and d_L.

    θ̇_SRC = (αs+β) θ_M + (γs+δ) θ_L (eq. 14) on the true plant, where
    θ_M = P_MM (T_M − d_M) − P_ML d_L and θ_L = P_LM (T_M − d_M) − P_LL d_L.
    """
    s = gen("s")
    a, g = params.motor_gain(), params.load_gain()
    via_torque = s * (a * true.P_MM + g * true.P_LM)  # s·θ̇_SRC per unit of T_M − d_M
    via_load = s * (a * true.P_ML + g * true.P_LL)  # s·θ̇_SRC per unit of −d_L
    return {"T_M": Q * (1 - via_torque), "d_M": Q * via_torque, "d_L": Q * via_load}


def srcdob_nominalised_plant(true: Plant, params: SRCParameters, Q: Ratio) -> Ratio:
    """θ̇_SRC / T_M' with the SRCDOB closed (T_M = T_M' + d̂), disturbances zero (eq. 20).

    T_M = T_M' + Q (T_M − s² P_SRC T_M)  ⇒  θ̇_SRC/T_M' = s P_SRC / (1 − Q + Q s² P_SRC).
    """
    s = gen("s")
    p_src = src_plant(true, params)
    return s * p_src / (1 - Q + Q * s**2 * p_src)


@dataclass(frozen=True)
class LoopResponses:
    """Closed-loop transfer functions ``(signal, input) -> Ratio`` and the characteristic
    polynomial (the determinant of the loop's polynomial system matrix)."""

    matrix: dict[tuple[str, str], Ratio]
    characteristic: PolyElement

    def tf(self, signal: str, source: str) -> Ratio:
        return self.matrix[(signal, source)]


@dataclass(frozen=True)
class _Structure:
    """How a controller combines the two angles: SRC (eqs. (12), (14)) or motor-only PID."""

    error_motor: Ratio  # s_e·e = error_motor·(n r − θ_M) + error_load·(r − θ_L)
    error_load: Ratio
    error_scale: Ratio  # s for SRC (the integrators of eq. (12)), 1 for the PID
    momentum_motor: Ratio  # p = momentum_motor·θ_M + momentum_load·θ_L (observer input)
    momentum_load: Ratio


def _structure(controller: str, params: SRCParameters | None) -> _Structure:
    s, n = gen("s"), gen("n")
    if controller == "src":
        if params is None:
            raise ValueError("the SRC loop needs its parameters")
        a, g = params.motor_gain(), params.load_gain()
        return _Structure(a, g, s, a, g)
    if controller == "pid":
        J_t = gen("J_Mn") + gen("J_Ln") / n**2  # rigid body of P_MMn, as the DOB nominalises it
        return _Structure(Ratio.of(1), Ratio.of(0), Ratio.of(1), J_t * s, Ratio.of(0))
    raise ValueError(f"unknown controller {controller!r}")


def _polynomial_row(row: list[Ratio]) -> list[PolyElement]:
    """A row of the system matrix scaled by the lcm of its denominators (free of s, e.g. n),
    which leaves the roots in s unchanged."""
    lcm = poly_ring().one
    for entry in row:
        lcm = lcm.lcm(entry.denom)
    if lcm.degree(poly_ring().gens[0]) > 0:
        raise ValueError("a system-matrix row must be polynomial in s")
    return [entry.numer * lcm.exquo(entry.denom) for entry in row]


def pid() -> Ratio:
    """C_FB = k_p + k_i/s + k_d s with free gains."""
    s = gen("s")
    return (gen("k_d") * s**2 + gen("k_p") * s + gen("k_i")) / s


def _system_rows(true: Plant, st: _Structure, C: Ratio, observer: bool) -> list[list[PolyElement]]:
    """Polynomial system matrix of the loop; its determinant is the characteristic polynomial.

    Signals: θ_M, θ_L, e, T' (output of C_FB), d̂, T_M.  Rows: the two equations of motion,
    the error (12), C_FB, the observer (16)/(21), and T_M = T' + d̂.
    """
    s, wq = gen("s"), gen("omega_Q")
    one, zero = Ratio.of(1), Ratio.of(0)
    C_num, C_den = Ratio.of(C.numer), Ratio.of(C.denom)
    M = [[Ratio.of(entry) for entry in row] for row in true.M]
    rows = [
        [*M[0], zero, zero, zero, -one],
        [*M[1], zero, zero, zero, zero],
        [st.error_motor, st.error_load, st.error_scale, zero, zero, zero],  # (12)
        [zero, zero, -C_num, C_den, zero, zero],  # den(C)·T' = num(C)·e
        [wq * s * st.momentum_motor, wq * s * st.momentum_load, zero, zero, s + wq, -wq]
        if observer  # (s + ω_Q) d̂ = ω_Q (T_M − s p)   (16), (21)
        else [zero, zero, zero, zero, one, zero],
        [zero, zero, zero, -one, -one, one],  # T_M = T' + d̂
    ]
    return [_polynomial_row(row) for row in rows]


@cache
def closed_loop(
    controller: str,
    true: Plant,
    params: SRCParameters | None = None,
    observer: bool = True,
    C: Ratio | None = None,
) -> LoopResponses:
    """Continuous closed loop of SRC(+SRCDOB) (``"src"``) or PID(+DOB) (``"pid"``).

    C_FB defaults to a PID with free gains (:func:`pid`); the observer (if any) has Q of (21) and
    sets T_M = T' + d̂.  With u = T_M − d_M the loop reduces to one scalar equation
    ``T_M (1 − Q + C H_e + Q H_p) = C R r + (C H_e + Q H_p) d_M + (C G_e + Q G_p) d_L``,
    H and G being the responses of the error and observer signals to u and to −d_L.
    Results are cached (the arguments are immutable and compared by identity).
    """
    s, n = gen("s"), gen("n")
    st = _structure(controller, params)
    C = pid() if C is None else C
    Q = q_filter() if observer else Ratio.of(0)
    H_e = (st.error_motor * true.P_MM + st.error_load * true.P_LM) / st.error_scale
    G_e = (st.error_motor * true.P_ML + st.error_load * true.P_LL) / st.error_scale
    H_p = s * (st.momentum_motor * true.P_MM + st.momentum_load * true.P_LM)
    G_p = s * (st.momentum_motor * true.P_ML + st.momentum_load * true.P_LL)
    R = (st.error_motor * n + st.error_load) / st.error_scale
    loop_gain = C * H_e + Q * H_p
    delta = 1 - Q + loop_gain
    torque = {"r": C * R / delta, "d_M": loop_gain / delta, "d_L": (C * G_e + Q * G_p) / delta}
    matrix: dict[tuple[str, str], Ratio] = {}
    for source, T_M in torque.items():
        u = T_M - (1 if source == "d_M" else 0)
        load = 1 if source == "d_L" else 0
        reference = 1 if source == "r" else 0
        matrix[("T_M", source)] = T_M
        matrix[("theta_M", source)] = true.P_MM * u - true.P_ML * load
        matrix[("theta_L", source)] = true.P_LM * u - true.P_LL * load
        matrix[("e_M", source)] = n * reference - matrix[("theta_M", source)]
        matrix[("e_L", source)] = reference - matrix[("theta_L", source)]
    return LoopResponses(matrix, polynomial_determinant(_system_rows(true, st, C, observer)))


def _s_valuation(poly: PolyElement) -> tuple[int, PolyElement]:
    """Lowest power k of s in ``poly`` and its coefficient (a polynomial free of s)."""
    terms = poly.terms()
    k = min(monom[0] for monom, _ in terms)
    R = poly_ring()
    coefficient = R.zero
    for monom, coeff in terms:
        if monom[0] == k:
            coefficient += R({(0, *monom[1:]): coeff})
    return k, coefficient


def final_value(transfer: Ratio) -> Ratio | None:
    """G(0) = lim_{s→0} s·G(s)·(1/s): the final value of the step response; ``None`` if G has
    a pole at s = 0 (the response grows without bound).

    (The final-value theorem needs a stable closed loop; the numeric analysis checks that.)
    """
    if transfer.is_zero():
        return Ratio.of(0)
    k_num, c_num = _s_valuation(transfer.numer)
    k_den, c_den = _s_valuation(transfer.denom)
    if k_num < k_den:
        return None
    if k_num > k_den:
        return Ratio.of(0)
    return Ratio.of(c_num) / Ratio.of(c_den)


def resonance_frequencies() -> dict[str, sp.Expr]:
    """Undamped anti-resonance ω_a² (zeros of P_MM) and resonance ω_r² (poles of P_MM)."""
    plant = derive_plant()
    undamped = {sp.Symbol("B_M"): 0, sp.Symbol("B_L"): 0}
    s, w2 = sp.Symbol("s"), sp.Symbol("omega2")
    zeros = plant.P_MM.numer.as_expr().subs(undamped).subs(s**2, -w2)
    poles = sp.cancel(plant.D_M.as_expr().subs(undamped) / s**2).subs(s**2, -w2)
    return {
        "omega_a_squared": _linear_root(zeros, w2),
        "omega_r_squared": sp.expand(_linear_root(poles, w2)),
    }


def _linear_root(expr: sp.Expr, x: sp.Symbol) -> sp.Expr:
    """The root ``−b/a`` of ``expr = a x + b`` (a polynomial of degree 1 in ``x``): exact
    polynomial arithmetic, where ``sp.solve`` would simplify its answer (the same expression,
    at many times the cost)."""
    poly = sp.Poly(expr, x)
    if poly.degree() != 1:
        raise ValueError(f"expected a polynomial of degree 1 in {x}, got degree {poly.degree()}")
    a, b = poly.all_coeffs()
    return -b / a
