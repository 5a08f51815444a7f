"""The symbolic-to-numeric bridge: derived scalar formulas compiled once to numpy and casadi.

:func:`to_casadi` translates a rational sympy expression into casadi arithmetic (the tuner's
gains of the multiple-root placement, :meth:`srcdob.digital.ControllerParameters.retuned`);
:func:`compiled_scalars` compiles the derived scalars (the SRC parameters, the resonance
frequencies, the PID gains).  Frequency responses are not compiled from the symbolic transfer
functions: the controller's is :mod:`srcdob.frequency`, the plant's :mod:`srcdob.loops`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any

import casadi as ca
import sympy as sp

from srcdob.symbolic.placement import pid_multiple_root_gains
from srcdob.symbolic.src import (
    design_parameters,
    resonance_frequencies,
)

__all__ = [
    "CompiledScalar",
    "compile_scalar",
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
