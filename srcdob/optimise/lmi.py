"""The LMI machinery both certificates share (:mod:`srcdob.optimise.certify`): scaling the
matrices into a frame where the solver's ``P`` is near the identity, the problems built once per
shape (:func:`compiled`), solving, and accepting a ``P`` only when a float64 eigenvalue re-check
proves it; the bisection of the rate.

Both LMIs are cvxpy problems built with ``cp.Parameter`` objects (DPP): everything a piece, a
vertex, a cell or a bisection step changes is a parameter value, so cvxpy canonicalises a problem
once per shape and thread, and each later solve only substitutes the values into the compiled
problem data (a sparse product) instead of canonicalising the problem anew.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import scipy.linalg

from srcdob import validate
from srcdob._threads import PerThread
from srcdob.arrays import FloatArray
from srcdob.errors import InputError

__all__ = [
    "MARGIN",
    "REL_ROUNDING",
    "Piece",
    "balance",
    "compiled",
    "frame",
    "proven",
    "refine",
    "solve",
    "sym",
]

MARGIN = 1e-6  # strictness of the LMIs in normalised units, far above the solver's 1e-8
REL_ROUNDING = 1e-13  # rounding allowance of the re-check per state (≈ 500 eps), relative
_MAX_COMPILED = 8  # problems kept per thread (one per shape; a run needs two)

_T = TypeVar("_T")


@dataclass(frozen=True)
class Piece:
    """One interval ``[J_L_lo, J_L_hi]`` and what is proven on it: ``proven``, the certified
    ``decay_rate`` in 1/s (``None`` if not proven; 0 if stability is proven but the margin is
    below the decay-rate bisection's resolution), the condition number of ``P`` in the scaled
    coordinates, the solver ``status`` of the deciding solve."""

    J_L_lo: float
    J_L_hi: float
    proven: bool
    decay_rate: float | None
    condition_number: float | None
    status: str

    def __post_init__(self) -> None:
        ends = (self.J_L_lo, self.J_L_hi)
        why = "must be 0 < lo <= hi"
        validate.interval("J_L_lo", *ends, sign="positive", reason=why, shown=ends)
        if self.proven and self.decay_rate is None:
            raise InputError("decay_rate", None, "a proven piece needs its decay rate")


def balance(matrices: Sequence[FloatArray]) -> FloatArray:
    """Diagonal scaling ``t`` (powers of 2) balancing the sum of ``|A_i|``: ``T A T⁻¹`` with
    ``T = diag(t)`` has rows and columns of comparable norms."""
    total = np.sum([np.abs(A) for A in matrices], axis=0)
    _, (scale, _) = scipy.linalg.matrix_balance(total, permute=False, separate=True)
    return np.asarray(1.0 / scale, dtype=float)  # matrix_balance returns D with D⁻¹ M D


def lyapunov_frame(A: FloatArray, discrete: bool) -> FloatArray:
    """Upper-triangular ``R`` with ``P₀ = RᵀR`` the Lyapunov solution of ``A`` (``AᵀP₀A − P₀ =
    −I`` or ``AᵀP₀ + P₀A = −I``): in the coordinates ``R x`` the identity is a Lyapunov matrix of
    ``A``, so the LMI's ``P`` stays near ``I`` and well conditioned for the solver."""
    if discrete:
        P0 = scipy.linalg.solve_discrete_lyapunov(A.T, np.eye(len(A)))
    else:
        P0 = scipy.linalg.solve_continuous_lyapunov(A.T, -np.eye(len(A)))
    P0 = sym(P0)
    P0 = P0 / np.linalg.norm(P0, 2)
    return np.asarray(scipy.linalg.cholesky(P0), dtype=float)


def frame(A: FloatArray, discrete: bool) -> FloatArray:
    """:func:`lyapunov_frame`, or the identity when ``A`` itself is not stable."""
    try:
        return lyapunov_frame(A, discrete)
    except (np.linalg.LinAlgError, scipy.linalg.LinAlgError, ValueError):
        return np.eye(len(A))


def sym(M: Any) -> Any:
    return 0.5 * (M + M.T)


_COMPILED: PerThread[Any] = PerThread(_MAX_COMPILED)


def compiled(key: Hashable, build: Callable[[], _T]) -> _T:
    """The problem ``build()`` made once per ``key`` (its kind and shape) and thread: cvxpy
    canonicalises a DPP problem at its first solve and later solves only substitute the
    parameter values. Whoever reuses it sets every parameter before solving and solves the
    first time for a piece with ``fresh=True`` (:func:`solve`), so that a piece's result does not
    depend on what was solved before it."""
    result: _T = _COMPILED.get(key, build)
    return result


def solve(problem: Any, solver: str, fresh: bool = False, drop_zeros: bool = False) -> str:
    """Solve; ``fresh``: from a new solver instance and no previous point (as a problem built
    anew), the first solve of a piece; later solves of a piece may reuse the solver.

    ``drop_zeros``: remove the explicit zeros from the constraint matrix before the solver sees
    it (cvxpy keeps a parameter's zero entries as stored entries, a problem built from constants
    has none; Clarabel treats a stored entry as structure, so they would change its KKT system
    and hence, in the last bits, its iterates). The same three steps as ``problem.solve``:
    ``get_problem_data``, ``solve_via_data``, ``unpack_results``."""
    import cvxpy as cp

    with warnings.catch_warnings():
        # the status already says "optimal_inaccurate"; the float64 re-check decides anyway
        warnings.filterwarnings("ignore", "Solution may be inaccurate", UserWarning)
        try:
            if drop_zeros:
                data, chain, inverse = problem.get_problem_data(solver, solver_opts={})
                A = data["A"].copy()
                A.eliminate_zeros()
                solution = chain.solve_via_data(problem, {**data, "A": A}, not fresh, False, {})
                problem.unpack_results(solution, chain, inverse)
            else:
                problem.solve(solver=solver, warm_start=not fresh)
        except cp.error.SolverError as err:
            return f"solver_error: {err}"
        except ValueError as err:  # cvxpy refuses data with NaN or Inf: nothing to prove with
            if "NaN or Inf" not in str(err):
                raise
            return (
                "not attempted: the LMI data are not finite (the cells' remainder bound "
                "overflows: the sampled loop varies too fast over this J_L piece)"
            )
    return str(problem.status)


def proven(
    status: str, P: Any, check: Callable[[FloatArray], bool]
) -> tuple[str, FloatArray | None]:
    """The solver's status, and its ``P`` when the float64 re-check ``check`` proves it."""
    if status in ("optimal", "optimal_inaccurate") and P.value is not None:
        value = np.asarray(sym(P.value), dtype=float)
        if check(value):
            return status, value
        return f"{status} (rejected by the eigenvalue re-check)", None
    return status, None


def refine(
    attempt: Callable[[float], tuple[str, FloatArray | None]],
    good: float,
    bad: float,
    steps: int,
    best: FloatArray,
) -> tuple[float, FloatArray]:
    """``steps`` bisections of the rate parameter between a proven ``good`` and an
    unprovable ``bad`` value; the last proven value and its ``P``."""
    for _ in range(steps):
        mid = 0.5 * (good + bad)
        _, value = attempt(mid)
        if value is None:
            bad = mid
        else:
            good, best = mid, value
    return good, best
