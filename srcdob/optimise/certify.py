"""Robust-stability certificates over a range of J_L by common quadratic Lyapunov functions (cvxpy).

Continuous loop (``impl=None``): with the plant state ``(θ_M, ω_M, θ_L, ω_L)`` of
:func:`srcdob.plant.plant_ss` the closed-loop matrix is affine in each of ``1/J_L``, ``K``,
``B_L``, ``1/J_M``, ``B_M`` separately (multi-affine; the controller does not depend on the true
plant). For a fixed ``P`` the matrix ``AᵀP + PA + 2λP`` is then multi-affine too, its largest
eigenvalue is convex along every coordinate, so its maximum over the parameter box is at a vertex:
an LMI at the vertices proves quadratic stability with decay rate λ on the whole box.

Digital loop (``impl`` given, only ``J_L`` uncertain): the ZOH plant ``exp(X(θ) T_s)`` is not
affine in ``θ = 1/J_L``. The range of θ is cut into cells; on a cell with centre ``θ_c`` and
half width ``h`` the loop matrix is exactly ``A(θ) = A(θ_c) + s dA + E Δ G`` (``s ∈ [−1, 1]``,
``dA = h A'(θ_c)`` from the Fréchet derivative of ``exp``; ``E`` injects into the plant states,
``G`` reads the plant states and the applied torque) with the second-order remainder
``‖Δ‖₂ ≤ r̄ = h²/2 ‖X₁‖² exp(max μ(X))`` (``μ`` the logarithmic norm, convex in θ so maximal at
the cell ends). The S-procedure turns "``A(θ)ᵀPA(θ) ≼ ρ²P`` for every ``‖Δ‖ ≤ r̄``" into an LMI
(lossless for a full-block Δ), imposed at both ends ``s = ±1`` with one multiplier (the matrix is
convex in ``s``). A common ``P`` over all cells proves stability with ``|z| ≤ ρ``, i.e. decay
rate ``−ln ρ / T_s``, for every ``J_L`` in the range, not only at the cell centres.

Both: a diagonal similarity (balancing of the vertex/cell matrices) scales the state, the
matrices are normalised (continuous: by their norm; digital: each LMI in units of the loop's
slack ``1 − |z|²``), and a second similarity by the Cholesky factor of the Lyapunov solution at
the centre of the range makes ``P ≈ I`` a near-solution, because the knee's numbers span many
decades. The solver's ``P`` is re-checked in float64 by eigenvalues with a rounding allowance
(that check, not the solver status, is the proof). When the LMI over the
whole range fails, the range is split at its geometric mean up to a depth limit and each piece is
certified on its own; the verdict says plainly what is and what is not proven.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from srcdob import validate
from srcdob._threads import single_blas_thread
from srcdob.arrays import FloatArray
from srcdob.controllers import Controller
from srcdob.errors import InputError
from srcdob.loops import closed_loop
from srcdob.optimise.certify_digital import digital_piece
from srcdob.optimise.lmi import (
    MARGIN,
    REL_ROUNDING,
    Piece,
    balance,
    compiled,
    frame,
    proven,
    refine,
    solve,
    sym,
)
from srcdob.params import Implementation, Loop, Study, TwoInertiaParams

__all__ = [
    "DEFAULT_SOLVER",
    "Certificate",
    "Piece",
    "certify",
    "continuous_problem",
    "family_matrices",
    "vertex_plants",
]

DEFAULT_SOLVER = "CLARABEL"

_CONTINUOUS_ASSUMPTIONS = (
    "Ideal continuous-time loop (true velocities, exact integrators, no delay). The true plant "
    "ranges over the box of the study's uncertainty (J_L and any of K, B_L, J_M, B_M), n fixed; "
    "the closed-loop matrix is multi-affine in (1/J_L, K, B_L, 1/J_M, B_M), so an LMI at the box "
    "vertices covers the whole box (checked numerically at the midpoint). Proven: a common "
    "quadratic Lyapunov function V = xᵀPx with dV/dt ≤ −2λV for every plant in each certified "
    "interval (time-invariant parameters, and also arbitrarily time-varying ones)."
)
_DIGITAL_ASSUMPTIONS = (
    "Digital loop of docs/design.md (ZOH plant, backward-difference velocities, forward-Euler "
    "integrators, exact Q, the stated delay); only J_L uncertain, other parameters nominal. "
    "The range of 1/J_L is cut into cells; within a cell the loop matrix differs from "
    "its tangent at the cell centre by E Δ G with ‖Δ‖₂ bounded through the second derivative "
    "of the matrix exponential (log-norm bound, 1e-9 relative safety for rounding); the "
    "S-procedure makes the LMI hold for every such Δ along the tangent. Proven: a common P "
    "with A(θ)ᵀPA(θ) ≼ ρ²P for every J_L in each certified "
    "interval, hence Schur stability with |z| ≤ ρ (decay rate −ln ρ / T_s)."
)


@dataclass(frozen=True)
class Certificate:
    """The result of :func:`certify`.

    ``method`` names the test, ``assumptions`` says what the proof rests on, ``proven`` is true
    when the whole range is covered by certified pieces, ``verdict`` says in words what is and is
    not proven. ``decay_rate`` (1/s) is the smallest certified decay rate over the pieces (when
    ``proven``), ``condition_number`` the largest condition number of a certified ``P`` (scaled
    coordinates), ``pieces`` the intervals tried at their final depth, ``grid_stable`` whether the
    loop is stable by eigenvalues at the ``grid_points`` sample values of J_L.
    """

    method: str
    controller: str
    J_L_range: tuple[float, float]
    assumptions: str
    proven: bool
    verdict: str
    solver: str
    status: str
    decay_rate: float | None
    condition_number: float | None
    pieces: tuple[Piece, ...]
    grid_stable: bool
    grid_points: int

    def __post_init__(self) -> None:
        why = "must be 'continuous' or 'digital'"
        validate.choice("method", self.method, ("continuous", "digital"), reason=why)
        if not self.pieces:
            raise InputError("pieces", self.pieces, "must not be empty")
        if self.proven != all(piece.proven for piece in self.pieces):
            raise InputError("proven", self.proven, "must say whether every piece is proven")
        if self.proven and self.decay_rate is None:
            raise InputError("decay_rate", None, "a proven certificate needs its decay rate")

    @property
    def intervals(self) -> tuple[tuple[float, float], ...]:
        """The certified J_L intervals (merged where they touch)."""
        merged: list[list[float]] = []
        for piece in self.pieces:
            if not piece.proven:
                continue
            if merged and math.isclose(merged[-1][1], piece.J_L_lo, rel_tol=1e-12):
                merged[-1][1] = piece.J_L_hi
            else:
                merged.append([piece.J_L_lo, piece.J_L_hi])
        return tuple((lo, hi) for lo, hi in merged)

    def as_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "controller": self.controller,
            "J_L_range": list(self.J_L_range),
            "assumptions": self.assumptions,
            "proven": self.proven,
            "verdict": self.verdict,
            "solver": self.solver,
            "status": self.status,
            "decay_rate": self.decay_rate,
            "condition_number": self.condition_number,
            "intervals": [list(i) for i in self.intervals],
            "pieces": [vars(piece) for piece in self.pieces],
            "grid_stable": self.grid_stable,
            "grid_points": self.grid_points,
        }


# ---------------------------------------------------------------------------------------------
# the parameter family


_AFFINE_KEYS = ("J_L", "K", "B_L", "J_M", "B_M")


def vertex_plants(study: Study, J_L_range: tuple[float, float]) -> list[TwoInertiaParams]:
    """The true plants at the vertices of the uncertainty box, with J_L over ``J_L_range``
    (``1/J_L`` and ``1/J_M`` have the same vertices as J_L and J_M)."""
    if "n" in study.uncertainty and study.range_of("n")[0] != study.range_of("n")[1]:
        raise InputError("uncertainty.n", study.uncertainty["n"], "certificates need n fixed")
    ranges = {key: study.range_of(key) for key in _AFFINE_KEYS}
    ranges["J_L"] = J_L_range
    plants: list[dict[str, float]] = [{}]
    for key, (lo, hi) in ranges.items():
        ends = (lo,) if lo == hi else (lo, hi)
        plants = [{**v, key: end} for v in plants for end in ends]
    return [study.plant.with_values(**v) for v in plants]


def family_matrices(
    ctrl: Controller, plants: Sequence[TwoInertiaParams], impl: Implementation | None
) -> list[FloatArray]:
    """Closed-loop ``A`` of ``ctrl`` around each plant (states of
    :func:`srcdob.loops.closed_loop`)."""
    return [np.asarray(closed_loop(ctrl, p, impl).system.A) for p in plants]


# ---------------------------------------------------------------------------------------------
# continuous time: vertices


def continuous_problem(n_states: int, n_vertices: int) -> tuple[Any, dict[str, Any], Any]:
    """The vertex LMI as a DPP cvxpy problem: parameters ``A0 … A{m−1}`` (normalised, scaled
    vertex matrices) and ``lam`` (normalised decay rate, ≥ 0); variables ``P`` and ``t``:
    minimise ``t`` subject to ``I ≼ P ≼ t I`` and ``A_iᵀP + PA_i + 2 lam P ≼ −ε I``."""
    import cvxpy as cp

    P = cp.Variable((n_states, n_states), symmetric=True, name="P")
    t = cp.Variable(name="t")
    lam = cp.Parameter(nonneg=True, name="lam")
    A = [cp.Parameter((n_states, n_states), name=f"A{i}") for i in range(n_vertices)]
    eye = np.eye(n_states)
    constraints = [P >> eye, P << t * eye]
    constraints += [sym(Ai.T @ P + P @ Ai + 2 * lam * P) << -MARGIN * eye for Ai in A]
    problem = cp.Problem(cp.Minimize(t), constraints)
    params = {"lam": lam, **{f"A{i}": Ai for i, Ai in enumerate(A)}}
    return problem, params, P


def _continuous_problem_cached(n_states: int, n_vertices: int) -> tuple[Any, dict[str, Any], Any]:
    """:func:`continuous_problem`, built once per shape and thread
    (:func:`srcdob.optimise.lmi.compiled`)."""
    return compiled(
        ("continuous", n_states, n_vertices), lambda: continuous_problem(n_states, n_vertices)
    )


def _continuous_check(matrices: Sequence[FloatArray], P: FloatArray, lam: float) -> bool:
    """The proof: ``P ≻ 0`` and ``A_iᵀP + PA_i + 2λP ≺ 0`` at every vertex, in float64."""
    if np.linalg.eigvalsh(P).min() <= 0:
        return False
    for A in matrices:
        L = A.T @ P + P @ A + 2 * lam * P
        bound = REL_ROUNDING * len(A) * (2 * np.linalg.norm(A, 2) + 2 * lam) * np.linalg.norm(P, 2)
        if np.linalg.eigvalsh(sym(L)).max() >= -bound:
            return False
    return True


def _continuous_piece(
    ctrl: Controller, study: Study, lo: float, hi: float, *, solver: str, bisections: int
) -> Piece:
    raw = family_matrices(ctrl, vertex_plants(study, (lo, hi)), None)
    t = balance(raw)
    scaled = [(t[:, None] * A) / t[None, :] for A in raw]
    nu = max(float(np.linalg.norm(A, 2)) for A in scaled)
    normal = [A / nu for A in scaled]
    R = frame(np.mean(normal, axis=0), discrete=False)
    Rinv = np.linalg.inv(R)
    normal = [R @ A @ Rinv for A in normal]
    problem, params, P = _continuous_problem_cached(len(t), len(normal))
    for i, A in enumerate(normal):
        params[f"A{i}"].value = A
    solves = 0

    def attempt(lam: float) -> tuple[str, FloatArray | None]:
        nonlocal solves
        params["lam"].value = lam
        status = solve(problem, solver, fresh=solves == 0)
        solves += 1
        return proven(status, P, lambda value: _continuous_check(normal, value, lam))

    status, best = attempt(0.0)
    if best is None:
        return Piece(lo, hi, False, None, None, status)
    # the decay rate cannot exceed the slowest vertex's eigenvalue decay
    upper = min(-float(np.linalg.eigvals(A).real.max()) for A in normal)
    good, best = refine(attempt, 0.0, upper, bisections, best)
    return Piece(lo, hi, True, good * nu, float(np.linalg.cond(best)), status)


# ---------------------------------------------------------------------------------------------
# the public entry point


def _grid_stability(
    ctrl: Controller,
    study: Study,
    impl: Implementation | None,
    lo: float,
    hi: float,
    *,
    points: int,
) -> bool:
    """Stability by eigenvalues at ``points`` values of J_L (geometric), other parameters at
    every vertex of their ranges."""
    values = np.geomspace(lo, hi, points) if hi > lo else np.array([lo])
    plants = [v for J in values for v in vertex_plants(study, (float(J), float(J)))]
    return all(closed_loop(ctrl, p, impl).is_stable for p in plants)


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def _verdict(
    pieces: Sequence[Piece],
    J_L_range: tuple[float, float],
    grid_ok: bool,
    points: int,
    method: str,
) -> str:
    lo, hi = J_L_range
    proven = [p for p in pieces if p.proven]
    test = (
        "common quadratic Lyapunov function at the vertices"
        if method == "continuous"
        else "common quadratic Lyapunov function over cells with a perturbation bound"
    )
    grid = (
        f"stability at the {points} grid points holds by eigenvalues"
        if grid_ok
        else f"the loop is UNSTABLE at some of the {points} grid points (eigenvalues)"
    )
    if len(proven) == len(pieces):
        rate = min(float(p.decay_rate) for p in proven if p.decay_rate is not None)
        decay = (
            f"decay rate ≥ {_fmt(rate)} 1/s"
            if rate > 0
            else "decay rate not quantified (no bisection steps, or below their resolution)"
        )
        where = f"J_L ∈ [{_fmt(lo)}, {_fmt(hi)}]"
        if len(pieces) == 1:
            return f"quadratically stable on {where}, {decay} ({method} loop)"
        return (
            f"stable for every constant {where}: quadratically stable on each of "
            f"{len(pieces)} separately certified pieces (no single P covers the whole "
            f"range), {decay} ({method} loop)"
        )
    if not grid_ok:
        return f"NOT stable: {grid}; robust stability over J_L ∈ [{_fmt(lo)}, {_fmt(hi)}] is false"
    covered = ", ".join(f"[{_fmt(p.J_L_lo)}, {_fmt(p.J_L_hi)}]" for p in proven) or "none"
    return (
        f"LMI infeasible: the {test} is conservative; {grid}; robust stability over "
        f"J_L ∈ [{_fmt(lo)}, {_fmt(hi)}] is NOT proven; certified sub-intervals: {covered}"
    )


@single_blas_thread
def certify(
    ctrl: Controller,
    study: Study,
    *,
    loop: Loop = "digital",
    impl: Implementation | None = None,
    J_L_range: tuple[float, float] | None = None,
    solver: str = DEFAULT_SOLVER,
    max_depth: int = 5,
    cells: int = 2,
    bisections: int = 10,
    grid_points: int = 41,
) -> Certificate:
    """Certify robust stability of ``ctrl`` over the study's J_L range (or ``J_L_range``).

    The study's digital loop by default (``impl`` to try another implementation), the ideal
    continuous loop with ``loop="continuous"``. Continuous: a vertex LMI; digital: cells of
    ``1/J_L`` with a perturbation bound (only J_L may be uncertain). When the LMI over an
    interval fails, the interval is split at its geometric mean up to ``max_depth`` times.
    ``bisections`` steps refine the certified decay rate. Deterministic for the same inputs and
    solver.
    """
    if not isinstance(study, Study):
        raise InputError("study", study, "must be a Study")
    if impl is not None and not isinstance(impl, Implementation):
        raise InputError("impl", impl, "must be an Implementation or None")
    if loop == "continuous" and impl is not None:
        raise InputError("impl", impl, "the continuous loop has no implementation")
    own = study.implementation_for(loop)  # checks loop
    impl = impl if impl is not None else own
    lo, hi = J_L_range if J_L_range is not None else study.range_of("J_L")
    why = "must satisfy 0 < low <= high"
    validate.interval("J_L_range", lo, hi, sign="positive", reason=why, shown=(lo, hi))
    validate.choice("solver", solver, ("CLARABEL", "SCS"), reason="must be CLARABEL or SCS")
    for name, value, minimum in (
        ("max_depth", max_depth, 0),
        ("cells", cells, 1),
        ("bisections", bisections, 0),
        ("grid_points", grid_points, 2),
    ):
        validate.integer(name, value, minimum=minimum, reason=f"must be an integer >= {minimum}")
    if impl is not None:
        varying = [
            k
            for k in study.uncertainty
            if k != "J_L" and study.range_of(k)[0] != study.range_of(k)[1]
        ]
        if varying:
            raise InputError(
                f"uncertainty.{varying[0]}",
                study.uncertainty[varying[0]],
                "the digital certificate handles J_L only",
            )
    method = "continuous" if impl is None else "digital"
    grid_ok = _grid_stability(ctrl, study, impl, lo, hi, points=grid_points)

    def piece(a: float, b: float) -> Piece:
        if impl is None:
            return _continuous_piece(ctrl, study, a, b, solver=solver, bisections=bisections)
        return digital_piece(
            ctrl, study, impl, a, b, cells=cells, solver=solver, bisections=bisections
        )

    def split(a: float, b: float, depth: int) -> list[Piece]:
        result = piece(a, b)
        if result.proven or depth >= max_depth or not grid_ok:
            return [result]
        middle = math.sqrt(a * b)  # geometric: the modes' frequencies scale with J_L^(-1/2)
        return split(a, middle, depth + 1) + split(middle, b, depth + 1)

    pieces = tuple(split(lo, hi, 0))
    proven = all(p.proven for p in pieces)
    rates = [p.decay_rate for p in pieces if p.decay_rate is not None]
    conds = [p.condition_number for p in pieces if p.condition_number is not None]
    return Certificate(
        method=method,
        controller=ctrl.name,
        J_L_range=(lo, hi),
        assumptions=_CONTINUOUS_ASSUMPTIONS if impl is None else _DIGITAL_ASSUMPTIONS,
        proven=proven,
        verdict=_verdict(pieces, (lo, hi), grid_ok, grid_points, method),
        solver=solver,
        status=", ".join(dict.fromkeys(p.status for p in pieces)),
        decay_rate=min(rates) if proven and rates else None,
        condition_number=max(conds) if conds else None,
        pieces=pieces,
        grid_stable=grid_ok,
        grid_points=grid_points,
    )
