"""The identities of the derivation, each checked exactly (``srcdob verify``).

A check is a claim about the derived model — the cancellations (10), (19), (20), the claims of
section III — decided by polynomial arithmetic: the numerator of a difference is the zero
polynomial, a remainder of polynomial division is zero, or the lowest power of s in a
numerator exceeds that in the denominator (final values).  Nothing is sampled.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache

import sympy as sp

from srcdob.symbolic.model import Plant, derive_plant, gen, plant_of
from srcdob.symbolic.placement import pid_multiple_root_gains, placement_symbols
from srcdob.symbolic.ratio import Ratio
from srcdob.symbolic.src import (
    LoopResponses,
    SRCParameters,
    closed_loop,
    design_parameters,
    final_value,
    q_filter,
    resonance_frequencies,
    solve_src_parameters,
    src_plant,
    srcdob_estimate,
    srcdob_nominalised_plant,
)

__all__ = ["CHECKS", "Check", "corrected_srcdob_estimate", "run_checks"]


@dataclass(frozen=True)
class Check:
    """One verified claim: ``holds`` is the outcome of an exact computation."""

    id: str
    equations: tuple[str, ...]
    claim: str
    holds: bool
    detail: str = ""

    def as_dict(self) -> dict[str, object]:
        return {
            "id": self.id,
            "equations": list(self.equations),
            "claim": self.claim,
            "holds": self.holds,
            "detail": self.detail,
        }


CheckFunction = Callable[[], tuple[bool, str]]
CHECKS: list[tuple[str, tuple[str, ...], str, CheckFunction]] = []


def _check(
    id_: str, equations: tuple[str, ...], claim: str
) -> Callable[[CheckFunction], CheckFunction]:
    def register(function: CheckFunction) -> CheckFunction:
        CHECKS.append((id_, equations, claim, function))
        return function

    return register


def _nominal_true_K_free() -> Plant:
    """A true plant equal to the nominal one except its stiffness K (left free)."""
    return plant_of(("J_Mn", "B_Mn", "J_Ln", "B_Ln", "K"))


def _show(value: Ratio | None) -> str:
    return "unbounded" if value is None else str(value.cancelled())


# -- the plant ------------------------------------------------------------------------------
@_check(
    "plant-solves-eom",
    ("1", "2", "3", "4", "5"),
    "P_MM, P_LM, P_ML, P_LL satisfy the equations of motion, with common denominator D_M",
)
def _plant_solves_eom() -> tuple[bool, str]:
    p = derive_plant()
    (m11, m12), (m21, m22) = p.M
    motor = [
        Ratio.of(m11) * p.P_MM + Ratio.of(m12) * p.P_LM - 1,
        Ratio.of(m21) * p.P_MM + Ratio.of(m22) * p.P_LM,
    ]
    load = [
        Ratio.of(m11) * p.P_ML + Ratio.of(m12) * p.P_LL,
        Ratio.of(m21) * p.P_ML + Ratio.of(m22) * p.P_LL - 1,
    ]
    denominators = all(tf.denom == p.D_M for _, tf in p.items())
    return all(r.is_zero() for r in motor + load) and denominators, "M(s)·P = I, exactly"


@_check("plant-reciprocity", ("2", "3"), "P_ML = P_LM (reciprocity of the elastic coupling)")
def _reciprocity() -> tuple[bool, str]:
    p = derive_plant()
    return p.P_ML.equals(p.P_LM), f"both equal {p.P_LM.cancelled()}"


@_check(
    "resonance",
    ("1", "5"),
    "undamped: P_MM has zeros at ±jω_a, ω_a² = n²K/J_L, and poles at 0, 0, ±jω_r, "
    "ω_r² = K/J_M + n²K/J_L",
)
def _resonance() -> tuple[bool, str]:
    freqs = resonance_frequencies()
    s = sp.Symbol("s")
    J_M, J_L, n = sp.symbols("J_M J_L n")
    p = derive_plant()
    undamped = {sp.Symbol("B_M"): 0, sp.Symbol("B_L"): 0}
    numer = sp.expand(
        p.P_MM.numer.as_expr().subs(undamped) - J_L * (s**2 + freqs["omega_a_squared"])
    )
    denom = sp.expand(
        p.D_M.as_expr().subs(undamped) - J_M * J_L * s**2 * (s**2 + freqs["omega_r_squared"])
    )
    ratio = sp.cancel(freqs["omega_r_squared"] / freqs["omega_a_squared"] - 1 - J_L / (n**2 * J_M))
    K = sp.Symbol("K")
    literal = (
        sp.cancel(freqs["omega_a_squared"] - n**2 * K / J_L) == 0
        and sp.cancel(freqs["omega_r_squared"] - (K / J_M + n**2 * K / J_L)) == 0
    )
    ratio = ratio if literal else sp.Integer(1)
    return numer == 0 and denom == 0 and ratio == 0, (
        f"ω_a² = {freqs['omega_a_squared']}, ω_r² = {freqs['omega_r_squared']}, "
        f"(ω_r/ω_a)² = 1 + J_L/(n² J_M)"
    )


# -- SRC ----------------------------------------------------------------------------------------
@_check(
    "src-parameters-unique",
    ("10", "11"),
    "P_SRCn = 1/s² has exactly one solution (α, β, γ, δ), the one of (11), and it does "
    "not involve K",
)
def _src_unique() -> tuple[bool, str]:
    solution, free = solve_src_parameters()
    J_Mn, B_Mn, J_Ln, B_Ln, n = sp.symbols("J_Mn B_Mn J_Ln B_Ln n")
    expected = {"alpha": J_Mn, "beta": B_Mn, "gamma": J_Ln / n, "delta": B_Ln / n}
    same = all(sp.cancel(solution[k] - v) == 0 for k, v in expected.items())
    no_K = not any(sp.Symbol("K_n") in sp.sympify(v).free_symbols for v in solution.values())
    return same and free == 0 and no_K, f"solution {solution}, free parameters: {free}"


@_check("src-plant-nominal", ("9", "10", "11"), "with (11), P_SRCn = 1/s² exactly")
def _src_nominal() -> tuple[bool, str]:
    value = src_plant(derive_plant(nominal=True), design_parameters())
    return value.equals(Ratio.of(1) / gen("s") ** 2), f"P_SRCn = {value.cancelled()}"


@_check(
    "src-robust-to-K",
    ("10", "13"),
    "SRC needs no knowledge of K: with (11) and any true stiffness K, P_SRC = 1/s²",
)
def _src_k() -> tuple[bool, str]:
    value = src_plant(_nominal_true_K_free(), design_parameters())
    return value.equals(Ratio.of(1) / gen("s") ** 2), "true K free, other values nominal"


@_check(
    "theta-src",
    ("13", "14", "15"),
    "s·θ_SRC = (αs+β)θ_M + (γs+δ)θ_L with θ_SRC = T_M·P_SRC, for any plant and α…δ",
)
def _theta_src() -> tuple[bool, str]:
    from srcdob.symbolic.src import free_parameters

    p, params = derive_plant(), free_parameters()
    lhs = gen("s") * src_plant(p, params)
    rhs = params.motor_gain() * p.P_MM + params.load_gain() * p.P_LM
    return lhs.equals(rhs), "per unit T_M"


@_check(
    "closed-loop-7",
    ("7", "8"),
    "θ_L/θ_L^ref of SRC (θ_M^ref = nθ_L^ref) is (7) for any C_FB; its loop gain is (8)",
)
def _g_cn() -> tuple[bool, str]:
    nominal, params = derive_plant(nominal=True), design_parameters()
    C = gen("C_FB")
    loop = closed_loop("src", nominal, params, observer=False, C=C)
    s, n = gen("s"), gen("n")
    printed = (
        nominal.P_LM
        * (n * (params.alpha + params.beta / s) + params.gamma + params.delta / s)
        * C
        / (1 + src_plant(nominal, params) * C)
    )
    return loop.tf("theta_L", "r").equals(printed), "derived from the loop equations"


# -- SRCDOB -----------------------------------------------------------------------------------
def corrected_srcdob_estimate(true: Plant, params: SRCParameters, Q: Ratio) -> dict[str, Ratio]:
    """The corrected eq. (17): coefficients of T_M, d_M, d_L in d̂_SRC, written with the
    modelling errors ΔP = P − P_n of (18), for (11) designed on the nominal plant::

        d̂ = −Q T_M s{ΔP_MM(sα+β) + ΔP_LM(sγ+δ)}
            + Q d_M [1 + s{ΔP_MM(sα+β) + ΔP_LM(sγ+δ)}]
            + Q (d_L/n) [1 + n s{ΔP_ML(sα+β) + ΔP_LL(sγ+δ)}]
    """
    nominal = derive_plant(nominal=True)
    s, n = gen("s"), gen("n")
    a, g = params.motor_gain(), params.load_gain()
    dMM, dLM = true.P_MM - nominal.P_MM, true.P_LM - nominal.P_LM
    dML, dLL = true.P_ML - nominal.P_ML, true.P_LL - nominal.P_LL
    torque_error = s * (dMM * a + dLM * g)
    load_error = s * (dML * a + dLL * g)
    return {
        "T_M": -Q * torque_error,
        "d_M": Q * (1 + torque_error),
        "d_L": Q / n * (1 + n * load_error),
    }


@_check(
    "srcdob-general",
    ("16", "17", "18"),
    "with modelling errors, d̂_SRC of (16) equals the corrected (17)",
)
def _srcdob_general() -> tuple[bool, str]:
    true, params, Q = derive_plant(), design_parameters(), q_filter()
    derived = srcdob_estimate(true, params, Q)
    corrected = corrected_srcdob_estimate(true, params, Q)
    return all(derived[k].equals(corrected[k]) for k in derived), "T_M, d_M and d_L terms"


@_check(
    "srcdob-nominal",
    ("16", "19"),
    "without modelling error, d̂_SRC = Q(d_M + d_L/n): no T_M term and no resonance",
)
def _srcdob_nominal() -> tuple[bool, str]:
    nominal, Q = derive_plant(nominal=True), q_filter()
    est = srcdob_estimate(nominal, design_parameters(), Q)
    holds = est["T_M"].is_zero() and est["d_M"].equals(Q) and est["d_L"].equals(Q / gen("n"))
    return holds, f"d_M: {est['d_M'].cancelled()}, d_L: {est['d_L'].cancelled()}"


@_check(
    "srcdob-nominalisation",
    ("20",),
    "with the SRCDOB closed, θ̇_SRC/T_M' = 1/s = s·P_SRCn for any true plant when Q = 1, "
    "and it tends to 1/s as ω_Q → ∞",
)
def _nominalisation() -> tuple[bool, str]:
    true, params = derive_plant(), design_parameters()
    exact = srcdob_nominalised_plant(true, params, Ratio.of(1)).equals(Ratio.of(1) / gen("s"))
    error = srcdob_nominalised_plant(true, params, q_filter()) - Ratio.of(1) / gen("s")
    w = sp.Symbol("omega_Q")
    numer_degree = sp.Poly(error.numer.as_expr(), w).degree()
    denom_degree = sp.Poly(error.denom.as_expr(), w).degree()
    return exact and numer_degree < denom_degree, (
        f"error degree in ω_Q: numerator {numer_degree} < denominator {denom_degree}"
    )


# -- section III-C: final values (steps of r, d_M, d_L) ----------------------------------------
def _final_e_L(controller: str, b_mn_zero: bool, observer: bool, source: str) -> Ratio | None:
    return final_value(_loop(controller, b_mn_zero, observer).tf("e_L", source))


@cache
def _loop(controller: str, b_mn_zero: bool, observer: bool) -> LoopResponses:
    """The closed loop on the general true plant (every parameter free)."""
    params = design_parameters(b_mn_zero) if controller == "src" else None
    return closed_loop(controller, derive_plant(), params, observer=observer)


def _fvt_check(b_mn_zero: bool) -> tuple[bool, str]:
    results = {}
    for observer in (False, True):
        for source in ("r", "d_M", "d_L"):
            results[(observer, source)] = _final_e_L("src", b_mn_zero, observer, source)
    zero = {k: v is not None and v.is_zero() for k, v in results.items()}
    text = "; ".join(
        f"{'SRC+SRCDOB' if obs else 'SRC'} step {src}: e_L(∞) = {_show(v)}"
        for (obs, src), v in results.items()
    )
    if b_mn_zero:
        return all(zero.values()), text
    # B_Mn ≠ 0: the load step leaves an error, the reference and motor steps do not
    load_error = all(
        not zero[(obs, "d_L")] and results[(obs, "d_L")] is not None for obs in (False, True)
    )
    others = all(zero[(obs, src)] for obs in (False, True) for src in ("r", "d_M"))
    return load_error and others, text


@_check(
    "fvt-bmn-zero",
    ("12", "III-C"),
    "designed with B_Mn = 0 (true B_M, B_L, J, K arbitrary), SRC and SRC+SRCDOB drive the "
    "load-angle error to zero after a step reference, a motor-side and a load-side step",
)
def _fvt_zero() -> tuple[bool, str]:
    return _fvt_check(True)


@_check(
    "fvt-bmn-nonzero",
    ("12", "III-C"),
    "designed with B_Mn ≠ 0, a load-side step leaves e_L(∞) = B_Mn/(K(B_Ln + n²B_Mn)) per unit "
    "d_L; step references and motor-side steps still give e_L(∞) = 0",
)
def _fvt_nonzero() -> tuple[bool, str]:
    holds, text = _fvt_check(False)
    value = _final_e_L("src", False, True, "d_L")
    B_Mn, B_Ln, K, n = (gen(k) for k in ("B_Mn", "B_Ln", "K", "n"))
    expected = B_Mn / (K * (B_Ln + n**2 * B_Mn))
    return holds and value is not None and value.equals(expected), text


@_check(
    "fvt-pid-dob",
    ("V-B",),
    "PID(+DOB) feeds back θ_M only: a load-side step leaves e_L(∞) = 1/(n²K) per unit d_L "
    "(the transmission's deflection); references and motor-side steps give zero",
)
def _fvt_pid() -> tuple[bool, str]:
    texts, holds = [], True
    K, n = gen("K"), gen("n")
    for observer in (False, True):
        for source in ("r", "d_M", "d_L"):
            value = _final_e_L("pid", False, observer, source)
            want = Ratio.of(1) / (n**2 * K) if source == "d_L" else Ratio.of(0)
            holds = holds and value is not None and value.equals(want)
            texts.append(f"{'PID+DOB' if observer else 'PID'} step {source}: {_show(value)}")
    return holds, "; ".join(texts)


# -- closed-loop poles: what the cancellation (10) means ----------------------------------------
def _divides(factor: Ratio, polynomial: Ratio) -> bool:
    s = sp.Symbol("s")
    _, remainder = sp.div(
        sp.Poly(polynomial.numer.as_expr(), s), sp.Poly(factor.numer.as_expr(), s)
    )
    return bool(remainder.is_zero)


@_check(
    "fixed-modes",
    ("10", "III-A"),
    "with exact nominal values the closed-loop characteristic polynomial of SRC(+SRCDOB) with a "
    "PID C_FB is (D_Mn/s)·(s³ + k_d s² + k_p s + k_i)·(s+ω_Q): the plant's resonance poles stay "
    "where they are",
)
def _fixed_modes() -> tuple[bool, str]:
    nominal, s = derive_plant(nominal=True), gen("s")
    plant_part = Ratio.of(nominal.D_M) / s
    feedback = s**3 + gen("k_d") * s**2 + gen("k_p") * s + gen("k_i")
    holds, texts = True, []
    for observer, extra in ((False, Ratio.of(1)), (True, s + gen("omega_Q"))):
        loop = closed_loop("src", nominal, design_parameters(), observer=observer)
        ratio = Ratio.of(loop.characteristic) / (plant_part * feedback * extra)
        constant = ratio.cancelled()
        degree = sp.Poly(loop.characteristic.as_expr(), sp.Symbol("s")).degree()
        # a nonzero constant (a zero determinant would divide anything) and the loop's order
        holds = (
            holds
            and not ratio.is_zero()
            and not sp.sympify(constant).has(sp.Symbol("s"))
            and degree == (7 if observer else 6)
        )
        texts.append(f"{'SRC+SRCDOB' if observer else 'SRC'}: ratio {constant}, degree {degree}")
    return holds, "; ".join(texts)


@_check(
    "fixed-modes-approximate",
    ("III-C",),
    "with the B_Mn = 0 design the resonance factor is a closed-loop factor only when the true "
    "B_M = 0; the conventional PID+DOB loop moves the resonance",
)
def _fixed_modes_approx() -> tuple[bool, str]:
    nominal, s = derive_plant(nominal=True), gen("s")
    resonance = Ratio.of(nominal.D_M) / s
    src_b0 = closed_loop("src", nominal, design_parameters(True), observer=True)
    pid_dob = closed_loop("pid", nominal, None, observer=True)
    with_bm = _divides(resonance, Ratio.of(src_b0.characteristic))
    B_zero = {sp.Symbol("B_Mn"): 0}
    char0 = sp.Poly(src_b0.characteristic.as_expr().subs(B_zero), sp.Symbol("s"))
    res0 = sp.Poly(resonance.cancelled().subs(B_zero), sp.Symbol("s"))
    without_bm = sp.div(char0, res0)[1].is_zero
    moved = not _divides(resonance, Ratio.of(pid_dob.characteristic))
    return (not with_bm) and without_bm and moved, (
        f"divides with B_Mn ≠ 0: {with_bm}; with B_Mn = 0: {without_bm}; PID+DOB moves it: {moved}"
    )


@_check(
    "pid-placement", ("IV",), "the PID gains place the three closed-loop roots of 1/(J s²) at −ω_C"
)
def _placement() -> tuple[bool, str]:
    s, omega_C, J = placement_symbols()
    g = pid_multiple_root_gains()
    residual = sp.expand(J * s**3 + g["kd"] * s**2 + g["kp"] * s + g["ki"] - J * (s + omega_C) ** 3)
    return residual == 0, f"k_d = {g['kd']}, k_p = {g['kp']}, k_i = {g['ki']}"


def run_checks() -> list[Check]:
    """Run every registered check, in order."""
    return [Check(id_, eqs, claim, *function()) for id_, eqs, claim, function in CHECKS]
