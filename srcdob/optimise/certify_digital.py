"""The digital loop's certificate (:mod:`srcdob.optimise.certify`, its module docstring has
the method): 1/J_L cut into cells, each cell's loop matrix its tangent plus a bounded
remainder, one LMI with the S-procedure over all cells of a piece."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from srcdob.arrays import FloatArray
from srcdob.controllers import Controller
from srcdob.errors import InputError
from srcdob.loops import closed_loop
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
from srcdob.params import Implementation, Study, TwoInertiaParams
from srcdob.plant import PLANT_STATES, plant_matrices

__all__ = ["DigitalLMI", "digital_piece", "digital_problem"]

# ---------------------------------------------------------------------------------------------
# digital: cells with a perturbation bound


def _augmented(p: TwoInertiaParams, Ts: float) -> FloatArray:
    """``X = T_s [[A_p, b_T], [0, 0]]`` whose exponential gives the ZOH plant's ``[Φ, Γ_T]``."""
    A, B, _ = plant_matrices(p)
    X = np.zeros((5, 5))
    X[:4, :4], X[:4, 4] = A, B[:, 0]
    return X * Ts


def _lognorm(M: FloatArray) -> float:
    return float(np.linalg.eigvalsh(sym(M)).max())


@dataclass(frozen=True)
class _Cell:
    """One cell of θ = 1/J_L in scaled coordinates: the loop matrix at the centre ``A``, its
    θ-derivative times the half width ``dA`` (so the linearised loop runs over ``A ± dA``), and
    the bound ``radius`` on ``‖Δ‖₂`` of the second-order remainder ``E Δ G``."""

    A: FloatArray
    dA: FloatArray
    radius: float


def _digital_cells(
    ctrl: Controller, study: Study, impl: Implementation, lo: float, hi: float, *, cells: int
) -> tuple[list[_Cell], FloatArray, FloatArray, FloatArray]:
    """Cells of equal width in ``θ = 1/J_L`` over ``[lo, hi]`` (J_L), the scaled ``E``, ``G`` and
    the similarity ``W`` (a cell's ``A`` is ``W A_loop W⁻¹``).

    With ``M(θ) = exp(X(θ))`` (``X = T_s [[A_p, b_T], [0, 0]]``, affine in θ, slope ``X₁``) the loop
    matrix is ``A(θ) = R + E M(θ)[:4] G``. Taylor with integral remainder: ``M(θ) = M(θ_c) +
    (θ − θ_c) M'(θ_c) + Δ`` with ``‖Δ‖ ≤ (θ − θ_c)²/2 ‖X₁‖² exp(max μ(X))`` (the second
    derivative of ``exp`` is a simplex integral of ``e^{s₁X} X₁ e^{s₂X} X₁ e^{s₃X}``, of area
    1/2, ``‖e^{sX}‖ ≤ e^{s μ(X)}``, and the log-norm ``μ`` is convex in θ, so its maximum over the
    cell is at an end).
    """
    Ts = impl.sample_time
    edges = np.linspace(1.0 / hi, 1.0 / lo, cells + 1)
    centres = 0.5 * (edges[:-1] + edges[1:])
    loops = [closed_loop(ctrl, study.plant.with_values(J_L=1.0 / c), impl) for c in centres]
    system = loops[0].system
    if system.states[:4] != PLANT_STATES:
        raise InputError("loop states", system.states[:4], f"expected {PLANT_STATES} first")
    N = system.A.shape[0]
    E = np.zeros((N, 4))
    E[:4, :4] = np.eye(4)
    G = np.zeros((5, N))
    G[:4, :4] = np.eye(4)
    G[4] = system.C[system.outputs.index("T_M")]  # the torque applied to the ZOH
    t = balance([lp.system.A for lp in loops])

    def X(theta: float) -> FloatArray:
        return _augmented(study.plant.with_values(J_L=1.0 / theta), Ts)

    # X is affine in θ: its slope from two points a factor 2 apart (also for a one-point range,
    # whose single cell has zero width and zero remainder: the LMI at that plant)
    X1 = (X(2 * edges[0]) - X(edges[0])) / edges[0]
    # scaling of the augmented state: plant states as in the loop, the torque balanced
    s_p = t[:4]
    gamma = float(np.linalg.norm(s_p * X(centres[0])[:4, 4]))
    g_row = float(np.linalg.norm(G[4] / t))
    s_u = math.sqrt(gamma / g_row) if gamma > 0 and g_row > 0 else 1.0
    s_a = np.append(s_p, s_u)

    def scale_aug(M: FloatArray) -> FloatArray:
        return np.asarray((s_a[:, None] * M) / s_a[None, :])

    E_s = (t[:, None] * E) / s_p[None, :]
    G_s = (s_a[:, None] * G) / t[None, :]
    X1_norm = float(np.linalg.norm(scale_aug(X1), 2))
    mu = [_lognorm(scale_aug(X(th))) for th in edges]
    out = []
    for k, lp in enumerate(loops):
        half = 0.5 * (edges[k + 1] - edges[k])
        _, dM = scipy.linalg.expm_frechet(X(centres[k]), X1)
        dA = E @ dM[:4] @ G * half
        growth = max(mu[k], mu[k + 1])  # the bound overflows for fast modes over long samples
        radius = (
            0.5 * half**2 * X1_norm**2 * math.exp(growth) * (1 + 1e-9)
            if growth < _MAX_LOG_GROWTH
            else math.inf
        )
        out.append(
            _Cell(
                (t[:, None] * lp.system.A) / t[None, :],
                (t[:, None] * dA) / t[None, :],
                radius,
            )
        )
    R = frame(out[len(out) // 2].A, discrete=True)
    Rinv = np.linalg.inv(R)
    out = [_Cell(R @ c.A @ Rinv, R @ c.dA @ Rinv, c.radius) for c in out]
    return out, R @ E_s, G_s @ Rinv, R * t[None, :]


def _s_matrix(
    A: FloatArray,
    E: FloatArray,
    G: FloatArray,
    P: FloatArray,
    *,
    rho2: float,
    tau: float,
    radius: float,
) -> FloatArray:
    """``[A E]ᵀ P [A E] + diag(−ρ² P + τ r̄² GᵀG, −τ I)``: negative definite iff (S-procedure)
    ``(A + EΔG)ᵀ P (A + EΔG) ≺ ρ² P`` for every ``‖Δ‖₂ ≤ r̄``."""
    N, m = E.shape
    AE = np.hstack([A, E])
    M = AE.T @ P @ AE
    M[:N, :N] += -rho2 * P + tau * radius**2 * (G.T @ G)
    M[N:, N:] -= tau * np.eye(m)
    return np.asarray(M, dtype=float)


def _unit(cells: Sequence[_Cell]) -> float:
    """The slack of a slow sampled loop, about ``1 − |z|²`` (1e-3 at 10 kHz): each LMI is
    expressed in units of it so that the solver's tolerance (1e-8) is small against the slack."""
    radius = max(float(np.abs(np.linalg.eigvals(cell.A)).max()) for cell in cells)
    return max(1.0 - min(radius, 1.0) ** 2, 1e-9)


def _quadratic_map(X: FloatArray, per_unit: float) -> FloatArray:
    """The matrix of ``vec(P) ↦ vec(XᵀPX) · per_unit`` on symmetric ``P`` (column-major
    ``vec``: rows ``vec(M)[i + j n]``, columns ``vec(P)[k + l N]``), laid out so that cvxpy forms
    the float64 coefficients it forms for ``XᵀPX / unit`` with a constant ``X``.

    The coefficient of ``P_kl`` (``k ≤ l``) in entry ``(i, j)`` is ``X_ki X_lj + X_li X_kj`` (one
    product when ``k = l``), times ``per_unit = 1 / unit`` (cvxpy divides by a constant as a
    product by its reciprocal). It is held once: at column ``(k, l)``, not ``(l, k)``, and at row
    ``(i, j)`` with ``i ≤ j``, doubled when ``i < j`` because the LMI's symmetrisation halves it,
    not at ``(j, i)``; the mirrored positions are 0. The map spread over both halves is the same
    on symmetric matrices, but cvxpy would sum rounded halves, other coefficients in the last
    bits."""
    N, n = X.shape
    product = np.einsum("ki,lj->ijkl", X, X)  # X_ki X_lj
    column_upper = np.triu(np.ones((N, N), dtype=bool), 1)[None, None]
    column_diagonal = np.eye(N, dtype=bool)[None, None]
    coefficient = np.where(column_upper, product + product.transpose(0, 1, 3, 2), 0.0)
    coefficient = np.where(column_diagonal, product, coefficient) * per_unit
    row = np.triu(np.ones((n, n)), 1)[:, :, None, None]
    coefficient = np.where(row > 0, 2.0 * coefficient, 0.0) + np.where(
        np.eye(n, dtype=bool)[:, :, None, None], coefficient, 0.0
    )
    return np.asarray(coefficient.transpose(1, 0, 3, 2).reshape(n * n, N * N), dtype=float)


@dataclass(frozen=True)
class DigitalLMI:
    """The digital LMI of :func:`digital_problem`: the problem, its variables ``P``, ``t`` (in
    the objective) and ``taus``, and its parameters, set by :meth:`load` (the cells) and
    :meth:`set_rate` (ρ). Parameters: ``maps[k]``, the maps ``vec(P) ↦ vec(XᵀPX)`` of cell
    ``k``'s two ends ``X = [A ∓ dA, E]`` (:func:`_quadratic_map`); ``multipliers[k]``, the
    coefficient ``diag(r̄_k² GᵀG, −I)`` of the cell's ``τ_k``; ``rho2``, ``ρ²``; all in units
    of the loop's slack (:func:`_unit`)."""

    problem: Any
    P: Any
    taus: tuple[Any, ...]
    rho2: Any
    maps: tuple[tuple[Any, Any], ...]
    multipliers: tuple[Any, ...]

    def load(self, cells: Sequence[_Cell], E: FloatArray, G: FloatArray) -> float:
        """Set the cells' parameters (one cell per entry of :attr:`maps`); the LMI's unit."""
        N, m = E.shape
        unit = _unit(cells)
        per_unit = 1.0 / unit
        for cell, ends, multiplier in zip(cells, self.maps, self.multipliers, strict=True):
            for sign, lift in zip((-1.0, 1.0), ends, strict=True):
                lift.value = _quadratic_map(np.hstack([cell.A + sign * cell.dA, E]), per_unit)
            C = np.zeros((N + m, N + m))
            C[:N, :N] = cell.radius**2 * (G.T @ G)
            C[N:, N:] = -np.eye(m)
            multiplier.value = C * per_unit
        return unit

    def set_rate(self, rho: float, unit: float) -> None:
        """The rate parameter ``ρ²`` in the ``unit`` that :meth:`load` returned."""
        self.rho2.value = rho**2 * (1.0 / unit)


def digital_problem(n_states: int, n_inputs: int, n_cells: int) -> DigitalLMI:
    """The digital LMI for ``n_cells`` cells, built once and re-solved (DPP): common ``P`` with,
    per cell and for both ends ``A ± dA`` of its linearised loop, the S-procedure LMI
    (:func:`_s_matrix`) with a common ``τ ≥ 0`` per cell (the matrix is convex in the linear
    coordinate, so the ends cover the cell), in units of the loop's slack; minimise
    ``t + 10⁻³ Σ τ`` with ``I ≼ P ≼ t I``.

    ``XᵀPX`` with the data ``X`` a parameter would be parameter × variable × parameter, which
    DPP does not allow: it is written as the linear map of ``vec(P)`` that it is, the map a
    parameter (:func:`_quadratic_map`). Once the explicit zeros of the parameters are dropped
    (:func:`srcdob.optimise.lmi.solve` with ``drop_zeros``) the solver receives the data of the
    LMI built with the cells' numbers as constants: to the bit at ``ρ = 1`` (the stability test);
    at the bisection's ``ρ < 1`` a coefficient with a ``ρ²`` term may differ by a rounding of
    that term (cvxpy multiplies ``ρ²``, ``1/unit`` and the factors of its cone format in another
    order when ``1/unit`` is a constant)."""
    import cvxpy as cp

    N, m = n_states, n_inputs
    n = N + m
    P = cp.Variable((N, N), symmetric=True, name="P")
    t = cp.Variable(name="t")
    rho2 = cp.Parameter(nonneg=True, name="rho2")
    vec_P = cp.vec(P, order="F")  # type: ignore[attr-defined]
    P_block = cp.bmat(  # type: ignore[attr-defined]
        [[P, np.zeros((N, m))], [np.zeros((m, N)), np.zeros((m, m))]]
    )
    constraints = [P >> np.eye(N), P << t * np.eye(N)]
    taus, maps, multipliers = [], [], []
    for k in range(n_cells):
        tau = cp.Variable(nonneg=True, name=f"tau{k}")
        multiplier = cp.Parameter((n, n), name=f"C{k}")
        ends = (
            cp.Parameter((n * n, N * N), name=f"L{k}_lower"),
            cp.Parameter((n * n, N * N), name=f"L{k}_upper"),
        )
        for lift in ends:
            quadratic = cp.reshape(lift @ vec_P, (n, n), order="F")  # type: ignore[attr-defined]
            M = quadratic - rho2 * P_block + tau * multiplier
            constraints.append(sym(M) << -MARGIN * np.eye(n))
        taus.append(tau)
        maps.append(ends)
        multipliers.append(multiplier)
    # a small weight on the multipliers keeps them O(‖P‖): unbounded τ would only inflate the
    # rounding allowance of the float64 re-check
    objective = cp.Minimize(t + 1e-3 * sum(taus))
    return DigitalLMI(
        cp.Problem(objective, constraints), P, tuple(taus), rho2, tuple(maps), tuple(multipliers)
    )


def _digital_check(
    cells: Sequence[_Cell],
    E: FloatArray,
    G: FloatArray,
    P: FloatArray,
    *,
    taus: Sequence[float],
    rho: float,
) -> bool:
    """The proof, in float64: ``P ≻ 0``, ``τ_k ≥ 0`` and every cell's two S-procedure matrices
    negative definite (then ``xᵀA(θ)ᵀPA(θ)x < ρ² xᵀPx`` for every θ in the cell)."""
    if np.linalg.eigvalsh(P).min() <= 0:
        return False
    for cell, tau in zip(cells, taus, strict=True):
        if tau < 0:
            return False
        for sign in (-1.0, 1.0):
            A = cell.A + sign * cell.dA
            M = _s_matrix(A, E, G, P, rho2=rho**2, tau=tau, radius=cell.radius)
            # forming M and its eigenvalues are backward stable: errors ≲ N eps (‖M‖ + terms)
            scale = (np.linalg.norm(A, 2) + 1) ** 2 * np.linalg.norm(P, 2) + np.linalg.norm(M, 2)
            if np.linalg.eigvalsh(sym(M)).max() >= -REL_ROUNDING * len(M) * scale:
                return False
    return True


# ln of the largest factor exp(μ) of a cell's remainder bound that is worth an LMI: beyond it the
# radius (squared in the LMI) is far too large to prove anything, or not even a float64
_MAX_LOG_GROWTH = 200.0


def digital_piece(
    ctrl: Controller,
    study: Study,
    impl: Implementation,
    lo: float,
    hi: float,
    *,
    cells: int,
    solver: str,
    bisections: int,
) -> Piece:
    grid, E, G, _ = _digital_cells(ctrl, study, impl, lo, hi, cells=cells)
    if not all(cell.radius**2 < 1e100 for cell in grid):  # nothing an LMI could prove
        return Piece(
            lo,
            hi,
            False,
            None,
            None,
            "not attempted: the cells' remainder bound is not finite (the sampled loop varies "
            "too fast over this J_L piece for the linearisation to bound it)",
        )
    N, m = E.shape
    lmi = compiled(("digital", N, m, len(grid)), lambda: digital_problem(N, m, len(grid)))
    unit = lmi.load(grid, E, G)
    solves = 0

    def attempt(rho: float) -> tuple[str, FloatArray | None]:
        nonlocal solves
        lmi.set_rate(rho, unit)
        status = solve(lmi.problem, solver, fresh=solves == 0, drop_zeros=True)
        solves += 1

        def check(value: FloatArray) -> bool:
            tau_values = [float(tau.value) for tau in lmi.taus]
            return _digital_check(grid, E, G, value, taus=tau_values, rho=rho)

        return proven(status, lmi.P, check)

    status, best = attempt(1.0)
    if best is None:
        return Piece(lo, hi, False, None, None, status)
    # no P can prove a radius below the largest spectral radius at the cell centres
    bad = max(float(np.abs(np.linalg.eigvals(cell.A)).max()) for cell in grid)
    good, best = refine(attempt, 1.0, bad, bisections, best)
    decay = max(0.0, -math.log(good) / impl.sample_time)  # 0: stable, rate not quantified
    return Piece(lo, hi, True, decay, float(np.linalg.cond(best)), status)
