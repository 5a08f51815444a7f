"""Tests of srcdob/optimise/tune.py and srcdob/optimise/objective.py: the surrogate equals the exact
objective, the optimum against a brute-force grid (the casadi controller model against the
digital controller: test_frequency.py)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from srcdob.controllers import PIDDOB, SRCDOB, make_controller, paper_controllers
from srcdob.errors import CheckFailed
from srcdob.optimise.config import TuningSpec
from srcdob.optimise.objective import LoopModel, exact_disturbance
from srcdob.optimise.problem import Problem
from srcdob.optimise.robustness import Box, modes_meet, samples_of
from srcdob.optimise.tune import (
    REFERENCE_KEPT,
    TuningResult,
    _modes_pass,
    evaluate,
    tune_range,
    with_spec,
)
from srcdob.params import default_study, parse_study

STUDY = default_study()
IMPL = STUDY.implementation


@pytest.mark.parametrize("label", ["src+srcdob", "pid+dob"])
def test_surrogate_matches_exact_objective(label: str) -> None:
    ctrl = paper_controllers(STUDY.plant)[label]
    assert isinstance(ctrl, SRCDOB | PIDDOB)  # the observer types: ω_Q is a number
    plants = samples_of(Box.from_study(STUDY), 3)
    model = LoopModel.build(
        ctrl.name, STUDY.plant, IMPL, plants, horizon=1.0, motor_weight=1 / 120**2
    )
    J = np.array(model.function([math.log(ctrl.omega_C), math.log(ctrl.omega_Q)])[2]).ravel()
    exact = [exact_disturbance(ctrl, p, IMPL, 1.0, 1 / 120**2)[0] for p in plants]
    assert_allclose(J, exact, rtol=3e-3)  # measured ≤ 0.13 %


@pytest.fixture(scope="module")
def small() -> tuple[TuningSpec, TuningResult]:
    spec = TuningSpec.from_mapping(
        {"objective": "disturbance", "grid_points": 3, "multistart": 3}, IMPL
    )
    return spec, tune_range(STUDY, spec)


def test_optimum_against_brute_force_grid(small: tuple[TuningSpec, TuningResult]) -> None:
    spec, result = small
    plants = samples_of(Box.from_study(STUDY), spec.grid_points)
    model = LoopModel.build(
        spec.controller,
        STUDY.plant,
        IMPL,
        plants,
        horizon=spec.horizon,
        motor_weight=spec.effective_motor_weight(STUDY.plant.n),
    )
    problem = Problem(model, spec, spec.max_Ms, spec.min_disk_margin)
    best = math.inf
    grid = np.linspace(0, 1, 13)
    for s in itertools.product(grid, grid):
        violation, _, t = problem.scan_point(s)
        if violation <= 0:
            best = min(best, math.exp(t))
    tuned_ctrl = result.evaluation.controller
    assert isinstance(tuned_ctrl, SRCDOB)  # the default spec tunes SRC + SRCDOB
    tuned = math.exp(
        problem.scan_point(
            (np.log([tuned_ctrl.omega_C, tuned_ctrl.omega_Q]) - problem.lo)
            / (problem.hi - problem.lo)
        )[2]
    )
    assert tuned <= best * 1.01
    assert result.evaluation.feasible
    assert not spec.violated(result.evaluation.report.worst_fields())


def test_infeasible_spec_raises_check_failed() -> None:
    spec = TuningSpec.from_mapping(
        {
            "max_Ms": 1.05,
            "omega_C_bounds": [2 * math.pi * 100, 2 * math.pi * 200],
            "grid_points": 2,
            "multistart": 1,
        },
        IMPL,
    )
    with pytest.raises(CheckFailed, match="best achievable worst-case Ms"):
        tune_range(STUDY, spec)


def test_pid_dob_steady_state_error_reported() -> None:
    spec = TuningSpec.from_mapping(
        {"objective": "disturbance", "controller": "pid+dob", "grid_points": 2}, IMPL
    )
    ev = evaluate(paper_controllers(STUDY.plant)["pid+dob"], STUDY, spec, refine=False)
    n, K = STUDY.plant.n, STUDY.plant.K
    assert_allclose(ev.steady_state_error, 1 / (n**2 * K), rtol=1e-6)


STIFF = parse_study({
    "name": "stiff", "plant": {**STUDY.plant.as_dict(), "K": 3.0},
    "uncertainty": {"J_L": [0.05, 0.3]},
    "implementation": {"sample_time": 2e-4, "delay_samples": 1},
    # the fixed 10 kHz bounds the regressions below were found with (the 5 kHz sampling would
    # derive [2π·2.5, 2π·100] and [2π·5, 2π·750])
    "tuning": {"omega_C_bounds": [2 * math.pi * 5, 2 * math.pi * 200],
               "omega_Q_bounds": [2 * math.pi * 10, 2 * math.pi * 1500]},
})  # fmt: skip


def test_starts_from_stable_scan_points() -> None:
    """Regression: on a stiffer, slower-sampled joint (K = 3, T_s = 2e-4) the surrogate's
    best-ranked scan points are all unstable on J_L ∈ [0.05, 0.0783]; the tuner must still
    find the stable designs there (ω_C = 65, ω_Q = 480 rad/s is one), not call it infeasible."""
    spec = TuningSpec.from_study(STIFF)
    result = tune_range(STIFF, spec, (0.05, 0.0783), nominal_J_L=math.sqrt(0.05 * 0.0783))
    assert result.evaluation.feasible
    assert result.evaluation.report.verdict == "stable"


def test_infeasible_message_quotes_stable_designs_only() -> None:
    """Margins of an unstable loop mean nothing: on the stiff joint with Ms ≤ 1.05 the best
    quoted Ms must come from a design stable on every sample (the unfiltered scan said 1)."""
    spec = with_spec(TuningSpec.from_study(STIFF), max_Ms=1.05)
    with pytest.raises(CheckFailed) as err:
        tune_range(STIFF, spec, (0.05, 0.0783), nominal_J_L=math.sqrt(0.05 * 0.0783))
    text = str(err.value)
    quoted = float(text.split("best achievable worst-case Ms = ")[1].split(maxsplit=1)[0])
    assert quoted > 1.05


@pytest.mark.parametrize("label", ["src+srcdob", "pid+dob"])
@pytest.mark.parametrize("digital", [True, False])
def test_batched_mode_check_decides_as_modes_meet(label: str, digital: bool) -> None:
    """The tuner's batched eigenvalue screening takes modes_meet's decision, design by
    design, for passing and failing designs alike (and the stability-only variant)."""
    impl = IMPL if digital else None
    spec = TuningSpec.from_study(STUDY)
    plants = samples_of(Box.from_study(STUDY), 5)
    decisions = []
    for wC, wQ in itertools.product(
        np.geomspace(*spec.omega_C_bounds, 6), np.geomspace(*spec.omega_Q_bounds, 6)
    ):
        ctrl = make_controller(label, STUDY.plant, float(wC), float(wQ))
        limits = ((spec.min_damping, spec.min_decay_rate), (0.0, 1e-9), (0.3, 50.0))
        for damping, decay in limits:
            expected = modes_meet(ctrl, plants, impl, damping, decay)
            assert _modes_pass(ctrl, plants, impl, damping, decay) == expected, (wC, wQ)
            decisions.append(expected)
    assert any(decisions)
    assert not all(decisions)


def test_lazy_screening_keeps_the_starts() -> None:
    """Only as many scan points are screened as starts are needed: the starts are still the
    best-ranked scan points that pass the eigenvalue check (checked against all 49)."""
    spec = TuningSpec.from_mapping(
        {"objective": "disturbance", "grid_points": 3, "multistart": 3}, IMPL
    )
    rng = (0.05, 0.0783)
    nominal = STUDY.plant.with_values(J_L=math.sqrt(rng[0] * rng[1]))
    plants = samples_of(Box.from_study(STUDY, rng), spec.grid_points)
    model = LoopModel.build(
        spec.controller,
        nominal,
        IMPL,
        plants,
        horizon=spec.horizon,
        motor_weight=spec.effective_motor_weight(STUDY.plant.n),
    )
    problem = Problem(model, spec, spec.max_Ms, spec.min_disk_margin)
    grid = [(i + 0.5) / 7 for i in range(7)]
    points = list(itertools.product(grid, grid))
    scores = [problem.scan_point(s) for s in points]
    assert problem.scan_points(points) == scores
    ranked = [
        s
        for _, s in sorted(
            zip(scores, points, strict=True),
            key=lambda item: (item[0][0] > 0, item[0][0] if item[0][0] > 0 else item[0][1]),
        )
    ]

    def ok(s: tuple[float, float]) -> bool:
        ctrl = make_controller(spec.controller, nominal, *problem.omega(s))
        return modes_meet(ctrl, plants, IMPL, spec.min_damping, spec.min_decay_rate)

    expected = ([s for s in ranked if ok(s)] + [s for s in ranked if not ok(s)])[:3]
    result = tune_range(STUDY, spec, rng, nominal_J_L=nominal.J_L)
    starts = [start for start, _, _ in result.runs[:3]]
    # the first round's starts, in rank order (it may stop after two that agree)
    assert len(starts) >= 2
    assert starts == [problem.omega(s) for s in expected][: len(starts)]


def test_a_loop_model_is_built_once_per_set_of_arguments() -> None:
    from srcdob.optimise.rule import goal_inputs
    from srcdob.optimise.tune import loop_model
    from srcdob.pipeline._common import check_study

    spec = check_study(STUDY)
    inputs = goal_inputs(STUDY, spec)[0]
    assert goal_inputs(STUDY, spec)[0] is inputs  # the same object: it keys the models
    assert goal_inputs(STUDY, with_spec(spec, encoder_counts=2**12))[0] is not inputs
    plants = samples_of(Box.from_study(STUDY), 3)
    again = [p.with_values(J_L=p.J_L) for p in plants]  # equal values, other objects
    args = ("src+srcdob", STUDY.plant, IMPL)
    kw = {"horizon": 1.0, "motor_weight": 1e-4, "b_mn_zero": True, "goals": inputs}
    model = loop_model(*args, tuple(plants), **kw)
    assert loop_model(*args, tuple(again), **kw) is model
    other = loop_model(*args, tuple(plants[:2]), **kw)
    assert other is not model
    assert other.plants == tuple(plants[:2])
    # what the reused model computes is what a model built afresh computes
    fresh = LoopModel.build(
        "src+srcdob", STUDY.plant, IMPL, plants, horizon=1.0, motor_weight=1e-4, goals=inputs
    )
    assert model.combined is not None
    assert fresh.combined is not None
    for u in ([math.log(700.0), math.log(800.0)], [math.log(50.0), math.log(3000.0)]):
        for a, b in zip(model.combined(u), fresh.combined(u), strict=True):
            assert np.array_equal(np.array(a), np.array(b))
    # what is shared cannot be changed in place
    for array in (model.omega, inputs.omega, inputs.dr, inputs.d_L):
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 0.0


def test_loop_models_are_kept_per_thread() -> None:
    import threading

    from srcdob.optimise.rule import goal_inputs
    from srcdob.optimise.tune import loop_model
    from srcdob.pipeline._common import check_study

    inputs = goal_inputs(STUDY, check_study(STUDY))[0]
    plants = tuple(samples_of(Box.from_study(STUDY), 2))
    kw = {"horizon": 1.0, "motor_weight": 1e-4, "b_mn_zero": True, "goals": inputs}
    here = loop_model("src+srcdob", STUDY.plant, IMPL, plants, **kw)
    there: list[object] = []
    thread = threading.Thread(
        target=lambda: there.append(loop_model("src+srcdob", STUDY.plant, IMPL, plants, **kw))
    )
    thread.start()
    thread.join()
    assert there[0] is not here  # another thread builds its own
    assert loop_model("src+srcdob", STUDY.plant, IMPL, plants, **kw) is here


def test_the_tuned_design_is_never_worse_than_its_reference() -> None:
    """Objective goals on PID+DOB with Ms ≤ 1.3: the paper's PID+DOB gains (section IV, ω_C =
    30·2π, ω_Q = 25·2π) meet every hard goal and define the targets (objective 1); the ends
    are ranked by the surrogate, which put one 0.02 % worse by the exact check. The exact
    check keeps the reference then, and says so in the runs."""
    from dataclasses import replace

    base = default_study()
    study = replace(base, tuning={**base.tuning, "controller": "pid+dob", "max_Ms": 1.3})
    spec = TuningSpec.from_study(study)
    result = tune_range(study, spec)
    ev = result.evaluation
    paper = make_controller("pid+dob", study.plant, 30 * 2 * math.pi, 25 * 2 * math.pi)
    reference = evaluate(paper, study, spec)
    assert reference.feasible
    assert ev.objective <= reference.objective
    assert ev.objective == pytest.approx(1.0, abs=1e-9)  # the reference's goals are the targets
    assert (ev.controller.omega_C, ev.controller.omega_Q) == pytest.approx(
        (paper.omega_C, paper.omega_Q), rel=1e-12
    )
    assert result.runs[-1][2] == REFERENCE_KEPT
    # the kept evaluation (its margins computed once, its goals' values the reference's own)
    # is the one evaluating the reference afresh gives, field for field
    assert ev.disturbance == reference.disturbance
    assert ev.steady_state_error == reference.steady_state_error
    assert ev.report.worst_fields() == reference.report.worst_fields()
    assert repr(ev.goals) == repr(reference.goals)
    assert ev.normalised == reference.normalised
    assert ev.violated == reference.violated


def test_a_filled_specs_reference_is_its_own_studys() -> None:
    """Two studies that differ at a J_L end where no soft goal's worst case lies fill their
    specs with the same targets; each keeps its own reference design, its goals' values over
    its own plants (the tuner's reference check reuses them: another study's would judge the
    reference on plants that are not this study's)."""
    from dataclasses import replace

    from srcdob.optimise.rule import targets_and_reference

    base = default_study()
    tuning = {"controller": "pid+dob", "goals": ["load_step"], "grid_points": 9}
    one = replace(base, tuning=tuning)
    two = replace(base, tuning=tuning, uncertainty={"J_L": (0.03, 0.3)})
    filled_one, ref_one = targets_and_reference(one, TuningSpec.from_study(one))
    filled_two, ref_two = targets_and_reference(two, TuningSpec.from_study(two))
    assert filled_one == filled_two  # the premise: the same targets
    assert ref_one is not None
    assert ref_two is not None
    assert targets_and_reference(two, filled_two)[1] is ref_two
    assert targets_and_reference(one, filled_one)[1] is ref_one
    assert math.isclose(ref_two.plants[0].J_L, 0.03)
    assert math.isclose(ref_one.plants[0].J_L, 0.05)
