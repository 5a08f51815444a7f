"""The certificates' LMIs built once with cvxpy parameters (DPP) and re-solved: DPP holds, a
problem re-solved with new parameter values gives what a problem written here with the numbers as
constants gives, and certificates from reused problems are those from problems built anew."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import cvxpy as cp
import numpy as np
import pytest
import scipy.sparse as sp
from numpy.testing import assert_allclose

from srcdob.controllers import SRCDOB
from srcdob.optimise import certify as cert
from srcdob.optimise import certify_digital as cert_digital
from srcdob.optimise.certify import certify
from srcdob.optimise.lmi import MARGIN, balance, frame, solve
from srcdob.params import Implementation, Study, knee_params

KNEE = knee_params()
IMPL = Implementation(sample_time=1e-4, delay_samples=1)
PAPER = SRCDOB(KNEE, 50 * math.pi, 1200 * math.pi)
STUDY = Study("test", KNEE, uncertainty={"J_L": (0.05, 0.3)})
NARROW = (0.095, 0.105)
PIECE = (0.0783, 0.0979)  # the second of the pieces the knee's range splits into
SOLVER = "CLARABEL"


def _constant_digital_lmi(
    cells: Sequence[Any], E: np.ndarray, G: np.ndarray, rho: float
) -> tuple[Any, Any, list[Any]]:
    """The digital LMI as the maths reads, the numbers as constants: ``P`` with ``I ≼ P ≼ tI``
    and per cell and end ``X = [A ± dA, E]``: ``(XᵀPX + diag(−ρ²P + τ r̄² GᵀG, −τI)) / unit ≺
    −MARGIN I``, ``unit = 1 − (largest spectral radius)²``; minimise ``t + 10⁻³ Σ τ``."""
    N, m = E.shape
    radius = max(float(np.abs(np.linalg.eigvals(cell.A)).max()) for cell in cells)
    unit = max(1.0 - min(radius, 1.0) ** 2, 1e-9)
    P = cp.Variable((N, N), symmetric=True)
    t = cp.Variable()
    constraints = [P >> np.eye(N), P << t * np.eye(N)]
    taus = []
    for cell in cells:
        tau = cp.Variable(nonneg=True)
        taus.append(tau)
        for sign in (-1.0, 1.0):
            X = np.hstack([cell.A + sign * cell.dA, E])
            top = -(rho**2) * P + tau * cell.radius**2 * (G.T @ G)
            block = cp.bmat([[top, np.zeros((N, m))], [np.zeros((m, N)), -tau * np.eye(m)]])  # type: ignore[attr-defined]
            M = X.T @ P @ X + block
            constraints.append((M + M.T) / 2 / unit << -MARGIN * np.eye(N + m))
    return cp.Problem(cp.Minimize(t + 1e-3 * sum(taus)), constraints), P, taus


def _without_zeros(A: sp.csc_array) -> sp.csc_array:
    """The matrix without stored zeros, as :func:`srcdob.optimise.lmi.solve` passes it on."""
    A = A.copy()
    A.eliminate_zeros()
    return A


def test_both_problems_are_dpp() -> None:
    problem, _, _ = cert.continuous_problem(9, 4)
    assert problem.is_dpp()
    digital = cert_digital.digital_problem(11, 4, 3)
    assert digital.problem.is_dpp()
    assert len(digital.problem.parameters()) == 1 + 3 * 3  # ρ², per cell two maps and C


def test_quadratic_map_is_the_quadratic_form() -> None:
    """``vec(P) ↦ vec(XᵀPX)``, symmetrised as the LMI does, is ``XᵀPX`` (times ``per_unit``)
    for random ``X`` (4 × 6) and symmetric ``P`` (rtol 1e-13 of the largest entry)."""
    rng = np.random.default_rng(7)
    X = rng.standard_normal((4, 6))
    S = rng.standard_normal((4, 4))
    P = S + S.T
    L = cert_digital._quadratic_map(X, 0.25)
    assert L.shape == (36, 16)
    M = (L @ P.flatten(order="F")).reshape((6, 6), order="F")
    expected = 0.25 * X.T @ P @ X
    assert_allclose(0.5 * (M + M.T), expected, rtol=0, atol=1e-13 * np.abs(expected).max())


@pytest.mark.parametrize("rho", [1.0, math.exp(-5 * 1e-4)], ids=["stability", "rate"])
def test_resolved_digital_problem_is_the_constant_problem(rho: float) -> None:
    """The parametrised digital LMI, first solved for another piece, then loaded with the cells
    of ``PIECE`` and ``rho``: the solver gets the data of the LMI written with constants (the
    same sparsity, values to 1e-13 of the largest) and returns its status and optimum (rtol
    1e-6), a ``P`` the float64 re-check accepts as it accepts the constant problem's, close to
    it (``P`` minimises ``t`` only up to flat directions: 1e-4 of its largest entry)."""
    other, E, G, _ = cert_digital._digital_cells(PAPER, STUDY, IMPL, *NARROW, cells=2)
    N, m = E.shape
    lmi = cert_digital.digital_problem(N, m, 2)
    lmi.set_rate(1.0, lmi.load(other, E, G))
    assert solve(lmi.problem, SOLVER, fresh=True, drop_zeros=True) == "optimal"
    first = np.array(lmi.P.value)

    cells, E, G, _ = cert_digital._digital_cells(PAPER, STUDY, IMPL, *PIECE, cells=2)
    lmi.set_rate(rho, lmi.load(cells, E, G))
    constant, P, constant_taus = _constant_digital_lmi(cells, E, G, rho)
    data_param = lmi.problem.get_problem_data(SOLVER)[0]
    data_const = constant.get_problem_data(SOLVER)[0]
    A_param, A_const = _without_zeros(data_param["A"]), _without_zeros(data_const["A"])
    assert A_param.shape == A_const.shape
    assert np.array_equal(A_param.indptr, A_const.indptr)
    assert np.array_equal(A_param.indices, A_const.indices)
    scale = float(np.abs(A_const.data).max())
    assert_allclose(A_param.data, A_const.data, rtol=0, atol=1e-13 * scale)
    assert np.array_equal(data_param["b"], data_const["b"])
    assert np.array_equal(data_param["c"], data_const["c"])

    status = solve(lmi.problem, SOLVER, fresh=True, drop_zeros=True)
    constant.solve(solver=SOLVER)
    assert status == constant.status == "optimal"
    assert_allclose(lmi.problem.value, constant.value, rtol=1e-6)
    assert not np.allclose(lmi.P.value, first)  # this piece's solution, not the first one's
    assert_allclose(lmi.P.value, P.value, rtol=0, atol=1e-4 * np.abs(P.value).max())
    for value, multipliers in (
        (lmi.P.value, lmi.taus),
        (P.value, constant_taus),
    ):
        taus = [float(tau.value) for tau in multipliers]
        assert cert_digital._digital_check(cells, E, G, value, taus=taus, rho=rho)


def test_resolved_vertex_problem_is_the_constant_problem() -> None:
    """The parametrised vertex LMI, first solved for another piece, then loaded with the
    scaled vertex matrices of ``PIECE`` and ``λ``: the status and optimum (rtol 1e-6) and ``P``
    (1e-4 of its largest entry) of the LMI written with constants, ``I ≼ P ≼ tI``,
    ``AᵢᵀP + PAᵢ + 2λP ≼ −MARGIN I``."""
    study = Study("vertex", KNEE, uncertainty={"J_L": (0.05, 0.3)})

    def scaled(lo: float, hi: float) -> list[np.ndarray]:
        raw = cert.family_matrices(PAPER, cert.vertex_plants(study, (lo, hi)), None)
        t = balance(raw)
        balanced = [(t[:, None] * A) / t[None, :] for A in raw]
        norm = max(float(np.linalg.norm(A, 2)) for A in balanced)
        R = frame(np.mean(balanced, axis=0) / norm, discrete=False)
        return [R @ (A / norm) @ np.linalg.inv(R) for A in balanced]

    N = len(scaled(*NARROW)[0])
    problem, params, P = cert.continuous_problem(N, 2)
    lam = 1e-3
    for rng, rate in ((NARROW, 0.0), (PIECE, lam)):
        matrices = scaled(*rng)
        for i, A in enumerate(matrices):
            params[f"A{i}"].value = A
        params["lam"].value = rate
        assert solve(problem, SOLVER, fresh=True) == "optimal"

    Q: Any = cp.Variable((N, N), symmetric=True)
    t = cp.Variable()
    eye = np.eye(N)
    constraints = [Q >> eye, Q << t * eye]
    for A in matrices:
        L = A.T @ Q + Q @ A + 2 * lam * Q
        constraints.append((L + L.T) / 2 << -MARGIN * eye)
    constant: Any = cp.Problem(cp.Minimize(t), constraints)
    constant.solve(solver=SOLVER)
    assert constant.status == "optimal"
    assert_allclose(problem.value, constant.value, rtol=1e-6)
    assert_allclose(P.value, Q.value, rtol=0, atol=1e-4 * np.abs(Q.value).max())


@pytest.mark.slow  # about 6 s: every piece built fresh beside the reused problem
def test_reused_digital_problem_gives_the_fresh_result(monkeypatch: pytest.MonkeyPatch) -> None:
    """The digital problem is built once per shape and reused: a piece certified after other
    pieces (other cells, failed solves, bisection solves) is bit for bit the piece certified
    with a problem built anew."""

    def run() -> list[dict[str, object]]:
        return [
            certify(PAPER, STUDY, J_L_range=rng, bisections=b, grid_points=3).as_dict()
            for rng, b in ((NARROW, 3), ((0.05, 0.12), 0), ((0.06, 0.09), 2), (NARROW, 3))
        ]

    reused = run()
    assert reused[0] == reused[-1]
    assert len(reused[1]["pieces"]) > 1  # type: ignore[arg-type]  # the wide range splits
    built: list[tuple[object, ...]] = []

    def fresh(key: tuple[object, ...], build: Any) -> Any:
        built.append(key)
        return build()

    monkeypatch.setattr(cert_digital, "compiled", fresh)
    assert run() == reused
    assert len(built) > 4  # every piece built its own problem
    assert all(key[0] == "digital" for key in built)
