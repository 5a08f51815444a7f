"""The symbolic-to-numeric bridge: derived transfer functions compiled once to numpy and casadi.

A transfer function ``N(s)/D(s)`` is compiled as its coefficient lists in s, each coefficient a
function of the named parameters.  numpy evaluates it at complex s (Horner); casadi has no
complex type, so its ``Function`` returns the real and imaginary parts at s = jω, from
``(jω)^k = ω^k·j^k``.  Numeric code receives these compiled objects and never calls sympy.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp

from srcdob.symbolic.model import derive_plant
from srcdob.symbolic.placement import pid_multiple_root_gains
from srcdob.symbolic.ratio import Ratio
from srcdob.symbolic.src import (
    design_parameters,
    q_filter,
    resonance_frequencies,
    src_plant,
    srcdob_estimate,
    srcdob_nominalised_plant,
)

__all__ = [
    "CompiledScalar",
    "CompiledTF",
    "compile_scalar",
    "compile_tf",
    "compiled_model",
    "compiled_scalars",
    "to_casadi",
]


def to_casadi(expr: sp.Expr, symbols: Mapping[sp.Symbol, Any]) -> Any:
    """Translate a polynomial/rational sympy expression into casadi SX arithmetic."""
    if expr.is_Symbol:
        return symbols[expr]
    if expr.is_Integer or expr.is_Rational or expr.is_Float:
        return float(expr)
    args = [to_casadi(a, symbols) for a in expr.args]
    if expr.is_Add:
        total = args[0]
        for a in args[1:]:
            total = total + a
        return total
    if expr.is_Mul:
        total = args[0]
        for a in args[1:]:
            total = total * a
        return total
    if expr.is_Pow:
        base, exponent = args
        return base**exponent
    raise TypeError(f"cannot translate {type(expr).__name__} to casadi")


@dataclass(frozen=True)
class CompiledTF:
    """A transfer function N(s)/D(s) with parameter-dependent coefficients, compiled.

    ``params`` are the parameter names in the order the callables take them.
    """

    name: str
    params: tuple[str, ...]
    expr: sp.Expr
    coefficients: Callable[..., tuple[list[Any], list[Any]]]  # numpy: params -> (num, den)
    casadi: ca.Function  # (omega, *params) -> (re, im) at s = jω

    def __call__(self, s: Any, **values: Any) -> Any:
        """Evaluate at complex ``s`` (numpy broadcasting over s and the parameters)."""
        num, den = self.coefficients(*(values[p] for p in self.params))
        s = np.asarray(s, dtype=complex)
        return _horner(num, s) / _horner(den, s)


def _horner(coefficients: list[Any], s: np.ndarray) -> np.ndarray:
    value = np.zeros(np.broadcast(s, *[np.asarray(c) for c in coefficients]).shape, dtype=complex)
    for c in coefficients:
        value = value * s + c
    return value


def compile_tf(name: str, value: Ratio | sp.Expr) -> CompiledTF:
    """Compile one transfer function in s (a :class:`Ratio` or a sympy expression)."""
    expr = value.cancelled() if isinstance(value, Ratio) else sp.cancel(value)
    s = sp.Symbol("s")
    num_expr, den_expr = sp.fraction(sp.together(expr))
    num = sp.Poly(sp.expand(num_expr), s).all_coeffs()
    den = sp.Poly(sp.expand(den_expr), s).all_coeffs()
    symbols = sorted((expr.free_symbols - {s}), key=lambda x: x.name)
    params = tuple(x.name for x in symbols)
    coefficients = sp.lambdify(symbols, (num, den), modules="numpy")
    sx = {x: ca.SX.sym(x.name) for x in symbols}
    omega = ca.SX.sym("omega")
    parts = []
    for coeffs in (num, den):
        re, im = 0.0, 0.0
        degree = len(coeffs) - 1
        for i, c in enumerate(coeffs):
            k = degree - i
            term = to_casadi(c, sx) * omega**k
            # j^k cycles through 1, j, −1, −j
            if k % 4 == 0:
                re = re + term
            elif k % 4 == 1:
                im = im + term
            elif k % 4 == 2:
                re = re - term
            else:
                im = im - term
        parts.append((re, im))
    (nr, ni), (dr, di) = parts
    mag = dr**2 + di**2
    function = ca.Function(
        name.replace("'", "p").replace("/", "_"),
        [omega, *[sx[x] for x in symbols]],
        [(nr * dr + ni * di) / mag, (ni * dr - nr * di) / mag],
        ["omega", *params],
        ["re", "im"],
    )
    return CompiledTF(name, params, expr, coefficients, function)


@dataclass(frozen=True)
class CompiledScalar:
    """A derived scalar expression (no s), compiled to numpy and to a casadi Function."""

    name: str
    params: tuple[str, ...]
    expr: sp.Expr
    numpy: Callable[..., Any]
    casadi: ca.Function

    def __call__(self, **values: Any) -> Any:
        return self.numpy(*(values[p] for p in self.params))


def compile_scalar(name: str, expr: sp.Expr) -> CompiledScalar:
    """Compile an expression free of s (a gain, a frequency, a parameter formula)."""
    symbols = sorted(expr.free_symbols, key=lambda x: x.name)
    sx = {x: ca.SX.sym(x.name) for x in symbols}
    params = tuple(x.name for x in symbols)
    function = ca.Function(
        name, [sx[x] for x in symbols], [to_casadi(expr, sx)], list(params), [name]
    )
    return CompiledScalar(name, params, expr, sp.lambdify(symbols, expr, "numpy"), function)


@cache
def compiled_scalars() -> dict[str, CompiledScalar]:
    """The derived scalars, compiled once: the SRC parameters (11), the squared anti-resonance
    and resonance frequencies, and the PID gains of the multiple-root placement (section IV)."""
    params = design_parameters()
    exprs: dict[str, sp.Expr] = {
        key: getattr(params, key).cancelled() for key in ("alpha", "beta", "gamma", "delta")
    }
    exprs.update(resonance_frequencies())
    exprs.update(pid_multiple_root_gains())
    return {name: compile_scalar(name, expr) for name, expr in exprs.items()}


@cache
def compiled_model() -> dict[str, CompiledTF]:
    """The derived transfer functions, compiled once: the plant (1)–(4), the SRC plant (13)
    with (11) (true and nominal parameters), the plant nominalised by the SRCDOB (20), and the
    SRCDOB estimate's response to T_M, d_M and d_L on the true plant (16)/(17)."""
    true = derive_plant()
    out = {name: compile_tf(name, tf) for name, tf in true.items()}
    for source, tf in srcdob_estimate(true, design_parameters(), q_filter()).items():
        out[f"dhat_SRC/{source}"] = compile_tf(f"dhat_SRC_{source}", tf)
    for b_mn_zero in (False, True):
        params = design_parameters(b_mn_zero)
        suffix = "_bmn0" if b_mn_zero else ""
        out[f"P_SRC{suffix}"] = compile_tf(f"P_SRC{suffix}", src_plant(true, params))
        out[f"P_SRCDOB{suffix}"] = compile_tf(
            f"P_SRCDOB{suffix}", srcdob_nominalised_plant(true, params, q_filter())
        )
    return out
