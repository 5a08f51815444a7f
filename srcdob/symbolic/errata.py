"""The paper's printed equations, transcribed as printed, compared with the derivation.

Each printed equation's status is computed: ``holds`` when the printed form equals the derived
one exactly; ``convention`` when it equals the derived form of another stated convention;
``wrong`` otherwise (the derived correct form is given).  The numeric statements of the text are
compared with what Table I and the derivation give; three textual findings (Table I's units,
the pole sign and missing section of IV, the two values of ω_C) are stated, not computed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

from srcdob.symbolic.checks import corrected_srcdob_estimate
from srcdob.symbolic.model import derive_plant, gen
from srcdob.symbolic.ratio import Ratio
from srcdob.symbolic.src import (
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

__all__ = ["TABLE_I", "Erratum", "errata"]

# Table I of the paper, read as SI values (its printed units are wrong)
TABLE_I = {"J_M": 4e-5, "B_M": 1e-5, "J_L": 0.1, "B_L": 10.0, "K": 1.05, "n": 120.0}


@dataclass(frozen=True)
class Erratum:
    """One printed equation or numeric statement and how it compares with the derivation."""

    equation: str
    status: str  # "holds", "convention" or "wrong"
    note: str
    printed: str  # LaTeX, as printed
    derived: str  # LaTeX, as derived
    # what ``derived`` is: "corrected" (the form that holds) or "finding" (a statement that
    # is inconsistent, with what differs: there is nothing to correct it to)
    derived_kind: str = "corrected"

    def __post_init__(self) -> None:
        if self.status not in {"holds", "convention", "wrong"}:
            raise ValueError(f"status = {self.status!r}: must be holds, convention or wrong")
        if self.derived_kind not in {"corrected", "finding"}:
            raise ValueError(f"derived_kind = {self.derived_kind!r}: must be corrected or finding")

    def as_dict(self) -> dict[str, str]:
        return {
            "equation": self.equation,
            "status": self.status,
            "note": self.note,
            "printed": self.printed,
            "derived": self.derived,
        }


def _tex(value: Ratio) -> str:
    return str(sp.latex(value.cancelled()))


def _checked(flag: bool) -> str:
    """A computed yes/no of a note in words: "checked" or "NOT confirmed"."""
    return "checked" if flag else "NOT confirmed"


# (5) and (6) as the paper prints them (LaTeX)
PRINTED_5 = (
    r"D_M = J_M J_L s^4 + (J_M B_L + J_L B_M) s^3 + (n^2 J_M K + J_L K + B_M B_L) s^2"
    r" + (n^2 B_M K + B_L K) s"
)
PRINTED_6 = (
    r"D_L = J_M J_L s^4 + (J_M B_L + J_L B_M) s^3 + (J_M K + \frac{J_L K}{n^2} + B_M B_L) s^2"
    r" + (B_M K + \frac{B_L K}{n^2}) s"
)


def _status(same: bool, other_convention: bool = False) -> str:
    return "holds" if same else "convention" if other_convention else "wrong"


# -- the printed forms --------------------------------------------------------------------------
def _printed_denominators() -> tuple[Ratio, Ratio]:
    """D_M (5) and D_L (6), as printed."""
    s, J_M, B_M, J_L, B_L, K, n = (gen(k) for k in ("s", "J_M", "B_M", "J_L", "B_L", "K", "n"))
    D_M = (
        J_M * J_L * s**4
        + (J_M * B_L + J_L * B_M) * s**3
        + (n**2 * J_M * K + J_L * K + B_M * B_L) * s**2
        + (n**2 * B_M * K + B_L * K) * s
    )
    D_L = (
        J_M * J_L * s**4
        + (J_M * B_L + J_L * B_M) * s**3
        + (J_M * K + J_L * K / n**2 + B_M * B_L) * s**2
        + (B_M * K + B_L * K / n**2) * s
    )
    return D_M, D_L


def _load_side_spring() -> tuple[Ratio, Ratio]:
    """The other convention, a spring of stiffness K on the load side of the gear:
    its characteristic polynomial and its θ_M response to a load-side torque."""
    s, J_M, B_M, J_L, B_L, K, n = (gen(k) for k in ("s", "J_M", "B_M", "J_L", "B_L", "K", "n"))
    # J_M s² θ_M + B_M s θ_M = T − (K/n)(θ_M/n − θ_L);  J_L s² θ_L + B_L s θ_L = K(θ_M/n − θ_L) + τ_L
    det = (J_M * s**2 + B_M * s + K / n**2) * (J_L * s**2 + B_L * s + K) - K**2 / n**2
    return det, (K / n) / det


def _plant_errata() -> list[Erratum]:
    p = derive_plant()
    s, J_M, B_M, J_L, B_L, K, n = (gen(k) for k in ("s", "J_M", "B_M", "J_L", "B_L", "K", "n"))
    D_M, D_L = _printed_denominators()
    derived_D = Ratio.of(p.D_M)
    printed = {
        "1": (J_L * s**2 + B_L * s + K * n**2) / D_M,
        "2": K * n / D_M,
        "3": K / D_L,
        "4": (J_M * s**2 + B_M * s + K) / D_M,  # D_P is undefined; read as D_M
    }
    derived = {"1": p.P_MM, "2": p.P_LM, "3": p.P_ML, "4": p.P_LL}
    tex_printed = {
        "1": r"P_{MM} = \frac{J_L s^2 + B_L s + K n^2}{D_M}",
        "2": r"P_{LM} = \frac{K n}{D_M}",
        "3": r"P_{ML} = \frac{K}{D_L}",
        "4": r"P_{LL} = \frac{J_M s^2 + B_M s + K}{D_P}",
    }
    names = {"1": "P_{MM}", "2": "P_{LM}", "3": "P_{ML}", "4": "P_{LL}"}
    notes = {
        "1": "holds (spring on the motor side of the gear, eq. (5) as denominator)",
        "2": "holds",
        "3": "θ_M/d_L = nK/D_M (= P_LM, by reciprocity). K/D_L is not that, and not the "
        "load-side-spring convention of (6) either, where θ_M/d_L = (K/n)/D_L",
        "4": "D_P is defined nowhere; read as D_M the equation holds, so the denominator is D_M "
        "(d_L taken as a torque acting on the load)",
    }
    load_det, load_p_ml = _load_side_spring()
    other = {"3": printed["3"].equals(load_p_ml)}  # would (3) hold in the convention of (6)?
    if other["3"]:
        notes["3"] = "holds in the load-side-spring convention of (6), not in that of (1), (2), (5)"
    out = []
    for eq in ("1", "2", "3", "4"):
        same = printed[eq].equals(derived[eq])
        # an undefined symbol (D_P) is an error even where the reading D_P = D_M holds
        status = "wrong" if eq == "4" else _status(same, other.get(eq, False))
        if eq == "4" and not same:
            notes[eq] = "D_P is undefined, and even read as D_M the equation does not hold"
        out.append(
            Erratum(eq, status, notes[eq], tex_printed[eq], f"{names[eq]} = {_tex(derived[eq])}")
        )
    out.append(
        Erratum(
            "5",
            _status(D_M.equals(derived_D)),
            "holds: D_M = det of the equations of motion",
            PRINTED_5,
            "D_M = " + sp.latex(p.D_M.as_expr()),
        )
    )
    load_side = D_L.equals(load_det)
    out.append(
        Erratum(
            "6",
            _status(D_L.equals(derived_D), load_side),
            "D_L is not the denominator of θ_M/d_L or θ_L/d_L (that is D_M). It is D_M with K "
            "replaced by K/n²: the characteristic polynomial of the other convention, a spring of "
            "stiffness K on the load side of the gear — which with Table I's K would put the "
            "resonance near 0.6 Hz, not 60 Hz",
            PRINTED_6,
            "D_M = " + sp.latex(p.D_M.as_expr()),
        )
    )
    return out


def _src_errata() -> list[Erratum]:
    nominal, params, s, n = derive_plant(nominal=True), design_parameters(), gen("s"), gen("n")
    C = gen("C_FB")
    loop = closed_loop("src", nominal, params, observer=False, C=C)
    p_src = src_plant(nominal, params)
    printed_7 = (
        nominal.P_LM
        * (n * (params.alpha + params.beta / s) + params.gamma + params.delta / s)
        * C
        / (1 + p_src * C)
    )
    loop_gain = C * p_src  # the return ratio at e_SRC: 1 + L is the loop's determinant
    solution, free = solve_src_parameters()
    out = [
        Erratum(
            "7",
            _status(loop.tf("theta_L", "r").equals(printed_7)),
            "holds with θ_M^ref = n θ_L^ref and T_M = C_FB e_SRC",
            r"G_{Cn} = \frac{P_{LMn}\{n(\alpha+\beta/s)+(\gamma+\delta/s)\}C_{FB}}{1+P_{SRCn}C_{FB}}",
            sp.latex(loop.tf("theta_L", "r").cancelled()),
        ),
        Erratum(
            "8",
            _status(loop_gain.equals(C / s**2)),
            "holds as the loop gain (return ratio) of the SRC loop, C_FB/s²; it is not a map "
            "from θ_L^ref to θ_L as the text says",
            r"G_{On} = P_{SRCn} C_{FB}",
            sp.latex(loop_gain.cancelled()),
        ),
        Erratum(
            "9",
            "holds",
            "definition of the SRC plant",
            r"P_{SRCn} = P_{MMn}(\alpha+\beta/s) + P_{LMn}(\gamma+\delta/s)",
            r"P_{SRCn} = P_{MMn}(\alpha+\beta/s) + P_{LMn}(\gamma+\delta/s)",
        ),
        Erratum(
            "10",
            _status(p_src.equals(Ratio.of(1) / s**2)),
            "holds with (11), for any K",
            r"P_{SRCn} = \frac{1}{s^2}",
            _tex(p_src),
        ),
        Erratum(
            "11",
            _status(
                free == 0 and sp.cancel(solution["gamma"] - sp.Symbol("J_Ln") / sp.Symbol("n")) == 0
            ),
            "holds: matching the four coefficients of P_SRCn = 1/s² gives exactly this one "
            "solution, and it does not involve K (on the text's 'infinite number of "
            "solutions' see III-A)",
            r"\alpha = J_{Mn},\ \beta = B_{Mn},\ \gamma = J_{Ln}/n,\ \delta = B_{Ln}/n",
            ",\\ ".join(f"\\{k} = {sp.latex(v)}" for k, v in solution.items()),
        ),
    ]
    for eq, note, tex in (
        ("12", "definition of e_SRC", r"e_{SRC} = (\alpha+\beta/s)e_M + (\gamma+\delta/s)e_L"),
        (
            "13",
            "definition of P_SRC with the true plant",
            r"P_{SRC} = P_{MM}(\alpha+\beta/s) + P_{LM}(\gamma+\delta/s)",
        ),
        ("15", "definition of θ_SRC", r"\theta_{SRC} = T_M P_{SRC}"),
        ("18", "definitions of the modelling errors", r"\Delta P_{XY} = P_{XY} - P_{XYn}"),
        ("21", "definition of the Q filter", r"Q = \frac{\omega_Q}{s+\omega_Q}"),
    ):
        out.append(Erratum(eq, "holds", note, tex, tex))
    free_p, true = design_parameters(), derive_plant()
    lhs = s * src_plant(true, free_p)
    rhs = free_p.motor_gain() * true.P_MM + free_p.load_gain() * true.P_LM
    out.append(
        Erratum(
            "14",
            _status(lhs.equals(rhs)),
            "holds (with disturbances zero)",
            r"\dot\theta_{SRC} = \alpha\dot\theta_M + \beta\theta_M + \gamma\dot\theta_L + \delta\theta_L",
            r"s\,\theta_{SRC} = (\alpha s+\beta)\theta_M + (\gamma s+\delta)\theta_L",
        )
    )
    return out


def _srcdob_errata() -> list[Erratum]:
    nominal, true, params, Q, s, n = (
        derive_plant(True),
        derive_plant(),
        design_parameters(),
        q_filter(),
        gen("s"),
        gen("n"),
    )
    nominal_est = srcdob_estimate(nominal, params, Q)
    holds_16 = nominal_est["d_M"].equals(Q) and nominal_est["d_L"].equals(Q / n)
    out = [
        Erratum(
            "16",
            _status(holds_16),
            "holds with disturbances that oppose the drive (T_M − d_M), the DOB convention; with "
            "aiding disturbances (T_M + d_M) it gives −Q(d_M + d_L/n) and would need Q(s θ̇_SRC − T_M)",
            r"\hat d_{SRC} = Q(T_M - s\dot\theta_{SRC})",
            r"\hat d_{SRC} = Q(T_M - s\dot\theta_{SRC})",
        )
    ]
    # (17) exactly as printed (a = sα + β, g = sγ + δ)
    a, g = params.motor_gain(), params.load_gain()
    dMM, dLM = true.P_MM - nominal.P_MM, true.P_LM - nominal.P_LM
    dML, dLL = true.P_ML - nominal.P_ML, true.P_LL - nominal.P_LL
    J_M = gen("J_M")
    printed = {
        "T_M": Q * (dMM * a + dML * g),
        "d_M": Q * (1 + J_M * s * (dMM * a + dML * g)),
        "d_L": Q / n * (1 + J_M * s * (dLM * a + dLL * g)),
    }
    derived = srcdob_estimate(true, params, Q)
    differing = [k for k in derived if not derived[k].equals(printed[k])]
    corrected = corrected_srcdob_estimate(true, params, Q)
    verified = all(corrected[k].equals(derived[k]) for k in derived)
    # what exactly is wrong: the T_M term is −s × the printed one; with J_M → 1 (d_M) and
    # J_M → n (d_L) the other two hold; the ΔP_ML/ΔP_LM swaps are harmless (P_ML = P_LM)
    sign_and_s = derived["T_M"].equals(-s * printed["T_M"])
    d_M_fixed = derived["d_M"].equals(Q * (1 + s * (dMM * a + dML * g)))
    d_L_fixed = derived["d_L"].equals(Q / n * (1 + n * s * (dLM * a + dLL * g)))
    swaps_harmless = dML.equals(dLM)
    out.append(
        Erratum(
            "17",
            _status(not differing),
            f"the {', '.join(differing)} terms differ (the corrected form: "
            f"{'verified' if verified else 'NOT verified'}). "
            f"The T_M term is −s times the printed one ({_checked(sign_and_s)}: wrong sign, and "
            "without the s it is not a torque); the d_M term holds with s for J_M s "
            f"({_checked(d_M_fixed)}); the d_L term holds with n s for J_M s "
            f"({_checked(d_L_fixed)}). The printed ΔP_ML in the T_M and d_M terms and ΔP_LM in "
            "the d_L term are swapped subscripts, harmless here because P_ML = P_LM "
            f"({_checked(swaps_harmless)}; they would matter under the printed (3))",
            r"\hat d_{SRC} = Q T_M\{\Delta P_{MM}(s\alpha+\beta)+\Delta P_{ML}(s\gamma+\delta)\}"
            r" + Q d_M[1+J_M s\{\Delta P_{MM}(s\alpha+\beta)+\Delta P_{ML}(s\gamma+\delta)\}]"
            r" + Q\frac{d_L}{n}[1+J_M s\{\Delta P_{LM}(s\alpha+\beta)+\Delta P_{LL}(s\gamma+\delta)\}]",
            r"\hat d_{SRC} = -Q T_M s\{\Delta P_{MM}(s\alpha+\beta)+\Delta P_{LM}(s\gamma+\delta)\}"
            r" + Q d_M[1+s\{\Delta P_{MM}(s\alpha+\beta)+\Delta P_{LM}(s\gamma+\delta)\}]"
            r" + Q\frac{d_L}{n}[1+n s\{\Delta P_{ML}(s\alpha+\beta)+\Delta P_{LL}(s\gamma+\delta)\}]",
        )
    )
    out.append(
        Erratum(
            "19",
            _status(holds_16 and nominal_est["T_M"].is_zero()),
            "holds: no resonance term, so ω_Q may exceed the resonance frequency",
            r"\hat d_{SRC} = Q(d_M + d_L/n)",
            f"{_tex(nominal_est['d_M'])}\\,d_M + {_tex(nominal_est['d_L'])}\\,d_L",
        )
    )
    exact = srcdob_nominalised_plant(true, params, Ratio.of(1)).equals(Ratio.of(1) / s)
    out.append(
        Erratum(
            "20",
            _status(exact),
            "holds in the limit Q → 1 (exactly for Q = 1, any true plant)",
            r"\frac{\dot\theta_{SRC}}{T_M'} = \frac{1}{s} = P_{SRCn}s",
            r"\frac{\dot\theta_{SRC}}{T_M'} = \frac{sP_{SRC}}{1-Q+Qs^2P_{SRC}} \to \frac{1}{s}",
        )
    )
    return out


def _knee_frequencies() -> dict[str, float]:
    values = {sp.Symbol(k): v for k, v in TABLE_I.items()}
    freqs = resonance_frequencies()
    return {k: math.sqrt(float(v.subs(values))) / (2 * math.pi) for k, v in freqs.items()}


def _text_errata() -> list[Erratum]:
    hz = _knee_frequencies()
    f_r, f_a = hz["omega_r_squared"], hz["omega_a_squared"]
    src_b0 = final_value(
        closed_loop("src", derive_plant(), design_parameters(True)).tf("e_L", "d_L")
    )
    no_error = src_b0 is not None and src_b0.is_zero()
    _, free = solve_src_parameters()
    c, nominal = gen("c"), derive_plant(nominal=True)
    p11 = design_parameters()
    scaled = SRCParameters(p11.alpha / c, p11.beta / c, p11.gamma / c, p11.delta / c)
    scaled_family = src_plant(nominal, scaled).equals(Ratio.of(1) / (c * gen("s") ** 2))
    near = abs(f_r - 60.0) / 60.0 <= 0.05
    return [
        Erratum(
            "II-B",
            _status(near),
            f"Table I gives an undamped resonance of {f_r:.1f} Hz and anti-resonance of "
            f"{f_a:.1f} Hz (P_MM): the resonance is {(f_r - 60) / f_r:.1%} above 60 Hz; 60 Hz "
            f"is near the anti-resonance ({abs(f_a - 60) / f_a:.1%} below it), which is "
            "perhaps what the text calls the resonance",
            r"\text{resonance at 60 Hz}",
            f"f_r = {f_r:.2f}\\,\\mathrm{{Hz}},\\ f_a = {f_a:.2f}\\,\\mathrm{{Hz}}",
        ),
        Erratum(
            "Table I",
            "wrong",
            "units: J_M, J_L printed in Nm/s² are kg·m²; B_M, B_L printed in Nm/s are "
            "N·m·s/rad; K printed in N/m is N·m/rad (the motor-side belt stiffness)",
            r"[\mathrm{Nm/s^2}],\ [\mathrm{Nm/s}],\ [\mathrm{N/m}]",
            r"[\mathrm{kg\,m^2}],\ [\mathrm{N\,m\,s/rad}],\ [\mathrm{N\,m/rad}]",
        ),
        Erratum(
            "IV, VI",
            _status(50 * math.pi == 50 * 2 * math.pi),
            "section IV places the SRC poles at 50π rad/s (25 Hz), the conclusion at "
            "50·2π rad/s (50 Hz); srcdob evaluates both readings",
            r"\omega_C = -50\pi\ \text{(IV)},\quad \omega_C = -50\times2\pi\ \text{(VI)}",
            r"\text{two values:}\ 50\pi\ \text{rad/s (25 Hz) and}\ 100\pi\ \text{rad/s (50 Hz)}",
            "finding",
        ),
        Erratum(
            "IV",
            "wrong",
            "the poles are placed at s = −ω_C with ω_C > 0; '−30×2π' gives ω_C the pole's "
            "sign; also 'section IV-C' does not exist (the experiments are section V)",
            r"\omega_C = -30\times 2\pi",
            r"s = -\omega_C,\ \omega_C = 30\times2\pi",
        ),
        Erratum(
            "III-A",
            _status(free > 0, free == 0 and scaled_family),
            "'normally there are an infinite number of solutions': for P_SRCn = 1/s², as (10) "
            "states, the four coefficient equations have exactly one solution; the text holds "
            "only if any c/s² is allowed, for which (11)/c is a one-parameter family",
            r"\infty\ \text{solutions}",
            r"\text{unique:}\ (\alpha,\beta,\gamma,\delta) = (J_{Mn}, B_{Mn}, J_{Ln}/n, B_{Ln}/n)",
        ),
        Erratum(
            "V-B",
            _status(not no_error),
            "'a steady-state error arises by load side disturbance torque in the control "
            "system combining SRC and SRCDOB' contradicts section III-C and the final-value "
            "theorem: designed with B_Mn = 0, e_L(∞) = 0 for a load step",
            r"e_L(\infty) \ne 0",
            r"e_L(\infty) = 0\ (B_{Mn} = 0\ \text{design})",
        ),
    ]


ERRATA_SOURCES: tuple[Callable[[], list[Erratum]], ...] = (
    _plant_errata,
    _src_errata,
    _srcdob_errata,
    _text_errata,
)


def _order(erratum: Erratum) -> tuple[int, int, str]:
    return (
        (0, int(erratum.equation), "") if erratum.equation.isdigit() else (1, 0, erratum.equation)
    )


def errata() -> list[Erratum]:
    """Every printed equation (1)–(21) and the contradicting numeric statements, in order."""
    found = [e for source in ERRATA_SOURCES for e in source()]
    return sorted(found, key=_order)
