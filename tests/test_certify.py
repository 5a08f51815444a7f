"""Tests of srcdob.optimise.certify: affinity, DPP, certificates that must hold and must fail."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from srcdob.controllers import SRCDOB, Controller
from srcdob.errors import InputError
from srcdob.loops import closed_loop
from srcdob.optimise import certify as cert
from srcdob.optimise import certify_digital as cert_digital
from srcdob.optimise.certify import Certificate, Piece, certify, family_matrices
from srcdob.params import Implementation, Loop, Study, knee_params

KNEE = knee_params()
IMPL = Implementation(sample_time=1e-4, delay_samples=1)
PAPER = SRCDOB(KNEE, 50 * math.pi, 1200 * math.pi)
FAST = SRCDOB(KNEE, 400 * math.pi, 1200 * math.pi)  # digitally unstable at every J_L
NARROW = (0.095, 0.105)


def _study(**uncertainty: tuple[float, float]) -> Study:
    return Study("test", KNEE, uncertainty=uncertainty or {"J_L": (0.05, 0.3)})


def _decay(ctrl: Controller, J_L: float, impl: Implementation | None) -> float:
    poles = closed_loop(ctrl, KNEE.with_values(J_L=J_L), impl).poles
    if impl is None:
        return float(-poles.real.max())
    return float(-math.log(np.abs(poles).max()) / impl.sample_time)


@pytest.mark.parametrize(
    ("key", "lo", "hi", "reciprocal"),
    [
        ("J_L", 0.05, 0.3, True),
        ("K", 0.5, 2.0, False),
        ("B_L", 1.0, 20.0, False),
        ("J_M", 2e-5, 8e-5, True),
        ("B_M", 0.0, 1e-4, False),
    ],
    ids=["1/J_L", "K", "B_L", "1/J_M", "B_M"],
)
def test_closed_loop_matrix_is_affine(key: str, lo: float, hi: float, reciprocal: bool) -> None:
    """The continuous loop matrix at the midpoint of the parameter (1/J for inertias) is the
    mean of the two end matrices, to rounding (rtol 1e-9 of the matrix norm)."""
    mid = 2.0 / (1.0 / lo + 1.0 / hi) if reciprocal else 0.5 * (lo + hi)
    ends = family_matrices(PAPER, [KNEE.with_values(**{key: v}) for v in (lo, hi)], None)
    (middle,) = family_matrices(PAPER, [KNEE.with_values(**{key: mid})], None)
    scale = max(float(np.linalg.norm(A)) for A in ends)
    assert_allclose(middle, 0.5 * (ends[0] + ends[1]), atol=1e-9 * scale, rtol=0)


def test_multi_affine_in_J_L_and_K_together() -> None:
    """Jointly the matrix is bilinear, not affine, in (1/J_L, K): the box centre is the mean of
    the four vertices (rtol 1e-9), which is what the vertex argument needs."""
    study = _study(J_L=(0.05, 0.3), K=(0.8, 1.3))
    vertices = family_matrices(PAPER, cert.vertex_plants(study, (0.05, 0.3)), None)
    assert len(vertices) == 4
    (centre,) = family_matrices(PAPER, [KNEE.with_values(J_L=2 / (20 + 1 / 0.3), K=1.05)], None)
    scale = max(float(np.linalg.norm(A)) for A in vertices)
    assert_allclose(centre, np.mean(vertices, axis=0), atol=1e-9 * scale, rtol=0)


def test_problems_are_dpp() -> None:
    problem, params, _ = cert.continuous_problem(7, 2)
    assert problem.is_dcp(dpp=True)
    assert set(params) == {"lam", "A0", "A1"}
    cells, E, _, _ = cert_digital._digital_cells(PAPER, _study(), IMPL, *NARROW, cells=2)
    N, m = E.shape
    digital = cert_digital.digital_problem(N, m, len(cells))
    assert digital.problem.is_dcp(dpp=True)
    assert digital.rho2.is_nonneg()
    assert len(digital.maps) == len(digital.multipliers) == len(digital.taus) == 2


@pytest.mark.parametrize("impl", [None, IMPL], ids=["continuous", "digital"])
def test_narrow_range_around_nominal_is_certified(impl: Implementation | None) -> None:
    loop: Loop = "continuous" if impl is None else "digital"
    """The paper's SRC + SRCDOB on J_L in [0.095, 0.105]: proven; the certified decay rate is
    positive and no larger than the eigenvalue decay rate at the range ends."""
    c = certify(PAPER, _study(), loop=loop, J_L_range=NARROW, cells=2, bisections=6, max_depth=0)
    assert c.proven, c.verdict
    assert c.verdict.startswith("quadratically stable on J_L ∈ [0.095, 0.105]")
    assert c.intervals == (NARROW,)
    assert c.solver == "CLARABEL"
    assert c.decay_rate is not None
    assert 0 < c.decay_rate <= min(_decay(PAPER, J, impl) for J in NARROW) * (1 + 1e-9)
    assert c.condition_number is not None
    assert c.condition_number >= 1


@pytest.mark.parametrize("impl", [None, IMPL], ids=["continuous", "digital"])
def test_one_point_range(impl: Implementation | None) -> None:
    """A range [a, a] (allowed in a study) is one plant: certified by the LMI at that plant
    (regression: the digital cell slope divided by the zero width of the range)."""
    loop: Loop = "continuous" if impl is None else "digital"
    c = certify(PAPER, _study(), loop=loop, J_L_range=(0.1, 0.1), bisections=4)
    assert c.proven, c.verdict
    assert c.intervals == ((0.1, 0.1),)
    assert c.decay_rate is not None
    assert 0 < c.decay_rate <= _decay(PAPER, 0.1, impl) * (1 + 1e-9)


def test_cell_bound_covers_the_true_loop() -> None:
    """Inside a cell the true digital loop matrix is the linearised one plus E Δ G with
    ‖Δ‖₂ within the stated radius (5 interior points of one wide cell; the structure to 1e-9)."""
    cells, E, G, W = cert_digital._digital_cells(PAPER, _study(), IMPL, 0.08, 0.12, cells=1)
    (cell,) = cells
    lo, hi = 1 / 0.12, 1 / 0.08
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    A_c = closed_loop(PAPER, KNEE.with_values(J_L=1 / centre), IMPL).system.A
    assert_allclose(W @ A_c @ np.linalg.inv(W), cell.A, atol=1e-9)
    worst = 0.0
    for th in np.linspace(lo, hi, 7)[1:-1]:
        A_true = closed_loop(PAPER, KNEE.with_values(J_L=1 / th), IMPL).system.A
        diff = W @ A_true @ np.linalg.inv(W) - (cell.A + (th - centre) / half * cell.dA)
        delta = np.linalg.pinv(E) @ diff @ np.linalg.pinv(G)
        assert_allclose(E @ delta @ G, diff, atol=1e-9 * max(1.0, float(np.linalg.norm(diff))))
        worst = max(worst, float(np.linalg.norm(delta, 2)))
    assert 0 < worst <= cell.radius
    assert cell.radius < 100 * worst  # the bound is not vacuous


def test_unstable_vertex_is_not_proven() -> None:
    """J_L up to 3 (30 J_Ln) destabilises the paper's continuous loop: proven False, no
    splitting, a verdict that says the loop is not stable."""
    c = certify(PAPER, _study(J_L=(0.1, 3.0)), loop="continuous", grid_points=5)
    assert not c.proven
    assert not c.grid_stable
    assert len(c.pieces) == 1
    assert c.decay_rate is None
    assert c.verdict.startswith("NOT stable: the loop is UNSTABLE at some of the 5 grid points")


def test_digital_unstable_design_is_not_proven() -> None:
    c = certify(FAST, _study(), impl=IMPL, J_L_range=NARROW, cells=2, grid_points=3)
    assert not c.proven
    assert not c.grid_stable
    assert "NOT stable" in c.verdict


def test_conservative_test_says_so() -> None:
    """Over the whole default range one common P does not exist (the resonance moves from
    about 240 to 590 rad/s with little damping): without splitting the verdict says the test
    is conservative, that the grid is stable, and that robust stability is NOT proven."""
    c = certify(PAPER, _study(), loop="continuous", max_depth=0, grid_points=9)
    assert not c.proven
    assert c.grid_stable
    assert c.verdict.startswith("LMI infeasible: the common quadratic Lyapunov function")
    assert "stability at the 9 grid points holds by eigenvalues" in c.verdict
    assert "is NOT proven" in c.verdict
    assert c.pieces[0].status.startswith("infeasible")


def test_splitting_certifies_pieces() -> None:
    """Split twice at geometric means: the lowest quarter [0.05, 0.0783] certifies on its own,
    the others do not yet (measured); not proven overall, and the verdict lists the piece."""
    c = certify(PAPER, _study(), loop="continuous", max_depth=2, bisections=4, grid_points=9)
    assert len(c.pieces) == 4
    assert [p.proven for p in c.pieces] == [True, False, False, False]
    assert_allclose(c.pieces[0].J_L_hi, (0.05**3 * 0.3) ** 0.25, rtol=1e-12)
    assert not c.proven
    assert "certified sub-intervals: [0.05, 0.07825]" in c.verdict


def test_pieces_that_cover_the_range_prove_it() -> None:
    """[0.05, 0.0979] needs one split (measured); both halves certify, so the range is proven
    for every constant J_L, and the verdict says that no single P covers it."""
    c = certify(
        PAPER,
        _study(),
        loop="continuous",
        J_L_range=(0.05, 0.0979),
        max_depth=1,
        bisections=4,
        grid_points=5,
    )
    assert c.proven
    assert len(c.pieces) == 2
    assert c.intervals == ((0.05, 0.0979),)
    assert c.verdict.startswith(
        "stable for every constant J_L ∈ [0.05, 0.0979]: quadratically stable on each of 2"
    )
    assert c.decay_rate == min(p.decay_rate for p in c.pieces if p.decay_rate is not None)


def test_deterministic() -> None:
    first = certify(
        PAPER, _study(), loop="continuous", J_L_range=NARROW, bisections=4, grid_points=3
    )
    second = certify(
        PAPER, _study(), loop="continuous", J_L_range=NARROW, bisections=4, grid_points=3
    )
    assert first.as_dict() == second.as_dict()


def test_reused_vertex_problem_gives_the_fresh_result(monkeypatch: pytest.MonkeyPatch) -> None:
    """The vertex problem is compiled once per shape and reused: a piece certified after other
    pieces (other parameter values, a failed solve, bisection solves) is bit for bit the piece
    certified with a problem built anew."""

    def run() -> list[dict[str, object]]:
        return [
            certify(
                PAPER, _study(), loop="continuous", J_L_range=rng, bisections=b, grid_points=3
            ).as_dict()
            for rng, b in ((NARROW, 3), ((0.05, 0.3), 0), ((0.06, 0.09), 2), (NARROW, 3))
        ]

    reused = run()
    assert reused[0] == reused[-1]
    built: list[object] = []
    original = cert.continuous_problem

    def fresh(n_states: int, n_vertices: int) -> tuple[object, dict[str, object], object]:
        built.append((n_states, n_vertices))
        return original(n_states, n_vertices)

    monkeypatch.setattr(cert, "_continuous_problem_cached", fresh)
    assert run() == reused
    assert len(built) > 4  # every piece built its own problem


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"J_L_range": (0.2, 0.1)}, "J_L_range"),
        ({"J_L_range": (0.0, 0.1)}, "J_L_range"),
        ({"solver": "MOSEK"}, "solver"),
        ({"cells": 0}, "cells"),
        ({"max_depth": -1}, "max_depth"),
        ({"grid_points": True}, "grid_points"),
    ],
    ids=["inverted", "zero", "solver", "cells", "depth", "bool"],
)
def test_bad_input_names_the_field(kwargs: dict[str, object], field: str) -> None:
    with pytest.raises(InputError) as err:
        certify(PAPER, _study(), loop="continuous", **kwargs)  # type: ignore[arg-type]
    assert err.value.field == field


def test_digital_refuses_other_uncertain_parameters() -> None:
    with pytest.raises(InputError) as err:
        certify(PAPER, _study(J_L=(0.05, 0.3), K=(1.0, 1.1)), impl=IMPL)
    assert err.value.field == "uncertainty.K"


def test_certificate_validation() -> None:
    piece = Piece(0.1, 0.2, False, None, None, "infeasible")
    with pytest.raises(InputError) as err:
        Certificate(
            "continuous",
            "src",
            (0.1, 0.2),
            "",
            True,
            "",
            "CLARABEL",
            "",
            1.0,
            None,
            (piece,),
            True,
            3,
        )
    assert err.value.field == "proven"
    with pytest.raises(InputError):
        Piece(0.2, 0.1, False, None, None, "x")
    with pytest.raises(InputError):
        Certificate(
            "hybrid",
            "src",
            (0.1, 0.2),
            "",
            False,
            "",
            "CLARABEL",
            "",
            None,
            None,
            (piece,),
            True,
            3,
        )


def test_one_rule_for_the_loop() -> None:
    """The study's digital loop unless the continuous one is asked for by name."""
    study = Study("test", KNEE, uncertainty={"J_L": NARROW}, implementation=IMPL)
    fast = {"max_depth": 0, "bisections": 0, "grid_points": 2}
    assert certify(PAPER, study, **fast).method == "digital"  # type: ignore[arg-type]
    assert certify(PAPER, study, loop="continuous", **fast).method == "continuous"  # type: ignore[arg-type]
    with pytest.raises(InputError, match="continuous loop has no implementation"):
        certify(PAPER, study, loop="continuous", impl=IMPL)
    with pytest.raises(InputError, match="loop = 'ideal'"):
        certify(PAPER, study, loop="ideal")  # type: ignore[arg-type]


def test_a_fast_sampled_resonance_is_not_proven_and_does_not_crash() -> None:
    """A 515 Hz resonance sampled at 144 Hz (found by the random studies of
    tests/test_study_matrix.py): the cells' remainder bound overflows; the piece is reported
    as not attempted, never a ValueError/OverflowError from cvxpy or math.exp."""
    from srcdob.controllers import make_controller
    from srcdob.optimise.certify_digital import digital_piece
    from srcdob.params import parse_study

    study = parse_study(
        {
            "name": "fast resonance",
            "plant": {"J_M": 4e-05, "B_M": 1.1944815806960688e-05, "J_L": 0.00243297604,
                      "B_L": 0.07265362665137157, "K": 209.98293185266144, "n": 7.799},
            "uncertainty": {"J_L": [0.00121648802, 0.00729892812]},
            "implementation": {"sample_time": 0.006949270326615705, "delay_samples": 2},
        }
    )  # fmt: skip
    ctrl = make_controller("src+srcdob", study.plant, 9.1, 0.9042)
    lo, hi = study.range_of("J_L")
    piece = digital_piece(
        ctrl, study, study.implementation, lo, hi, cells=8, solver="CLARABEL", bisections=0
    )
    assert not piece.proven
    assert "not finite" in piece.status
