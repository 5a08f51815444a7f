"""Design goals (issue 17): the goals' values against an independent loop (tests/goal_check.py),
the normalisation and the minimax rule on cases with a known answer, the Pareto front, the
schedule bins kept together, and the classical objectives' old gains."""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from goal_check import loop_goals, loop_margins, simulate_loop

from srcdob import paper_controllers
from srcdob.controllers import make_controller
from srcdob.errors import InputError
from srcdob.optimise.config import TuningSpec
from srcdob.optimise.goals import GOALS, SOFT_GOALS, GoalValues, goal_values
from srcdob.optimise.pareto import pareto_front
from srcdob.optimise.robustness import Box, samples_of
from srcdob.optimise.rule import with_targets
from srcdob.optimise.tune import evaluate, normalised_goals, tune_range, with_spec
from srcdob.params import default_study
from srcdob.pipeline import tuning_spec
from srcdob.simulate import builtin_scenario, simulate

STUDY = default_study()
IMPL = STUDY.implementation
SPEC = tuning_spec(STUDY)
PAPER = paper_controllers(STUDY.plant)["src+srcdob"]
# a small problem for the rule's known answers: a narrow J_L range, two plant samples, the two
# step goals (no cycle to simulate), a short horizon
SMALL = replace(STUDY, uncertainty={"J_L": (0.09, 0.11)})
SMALL_SPEC = with_spec(
    SPEC,
    goals=("load_step", "motor_step"),
    goal_targets=(("load_step", 1.0), ("motor_step", 0.02)),
    grid_points=2,
    multistart=3,
    horizon=0.3,
    pareto_points=0,
)


@pytest.mark.parametrize("J_L", [0.05, 0.3])
def test_goal_values_equal_an_independent_loop(J_L: float) -> None:
    """Steps, peak torque and encoder noise of the paper's design: srcdob's state-space route
    against the drive's step function on a plant written from its equations of motion."""
    p = STUDY.plant.with_values(J_L=J_L)
    ours = goal_values(PAPER, STUDY, SPEC, [p], tracking=False)
    theirs = loop_goals(
        PAPER,
        p,
        IMPL,
        horizon=SPEC.horizon,
        load_torque=SPEC.load_step_height(STUDY.plant.n),
        motor_torque=SPEC.motor_step_torque,
        counts=SPEC.encoder_counts,
    )
    for key in ("load_step", "motor_step", "torque_noise", "peak_torque"):
        assert ours.value(key) == pytest.approx(getattr(theirs, key), rel=1e-9), key


@pytest.mark.parametrize("J_L", [0.05, 0.3])
def test_tracking_goal_equals_a_simulation_of_the_cycle(J_L: float) -> None:
    """The cycle's RMS error by convolution equals srcdob.simulate stepping the loop, and the
    independent loop of tests/goal_check.py."""
    p = STUDY.plant.with_values(J_L=J_L)
    ours = goal_values(PAPER, STUDY, SPEC, [p])
    scenario = builtin_scenario("tracking", IMPL.sample_time)
    run = simulate(PAPER, p, IMPL, scenario)
    assert ours.tracking == pytest.approx(run.rms_error, rel=1e-9)
    theta_L, _ = simulate_loop(PAPER, p, IMPL, r=scenario.r, d_M=scenario.d_M, d_L=scenario.d_L)
    independent = math.sqrt(float(np.mean((scenario.r - theta_L) ** 2)))
    assert ours.tracking == pytest.approx(independent, rel=1e-9)


def test_normalised_goal_is_weight_times_value_over_target() -> None:
    values = GoalValues(2e-3, 4e-5, 1e-3, 0.1, 3.0)
    spec = TuningSpec(
        goal_targets=(
            ("load_step", 1.0),
            ("motor_step", 0.02),
            ("tracking", 0.5),
            ("torque_noise", 0.2),
        ),
        goal_weights=(("motor_step", 3.0),),
    )
    assert dict(normalised_goals(values, spec)) == {
        "load_step": pytest.approx(2.0, rel=1e-15),  # 2 mrad / 1 mrad
        "motor_step": pytest.approx(3 * 0.04 / 0.02, rel=1e-15),
        "tracking": pytest.approx(2.0, rel=1e-15),
        "torque_noise": pytest.approx(0.5, rel=1e-15),
    }


def test_reference_design_is_one_on_every_goal() -> None:
    """The default targets are the paper's §IV values: that design scores exactly 1."""
    full = with_targets(STUDY, SPEC)
    assert set(dict(full.goal_targets)) == set(SOFT_GOALS)
    assert "goal_targets" in full.derived
    ev = evaluate(PAPER, STUDY, full)
    for goal, value in ev.normalised:
        assert value == pytest.approx(1.0, rel=1e-12), goal
    assert ev.objective == pytest.approx(1.0, rel=1e-12)


def test_minimax_is_invariant_to_a_common_target_scale() -> None:
    """Scaling every target by c leaves the design and divides the largest normalised goal by
    c (the rule is homogeneous); a weight w is a target divided by w."""
    base = tune_range(SMALL, SMALL_SPEC)
    scaled = tune_range(
        SMALL,
        replace(SMALL_SPEC, goal_targets=tuple((g, 4 * v) for g, v in SMALL_SPEC.goal_targets)),
    )
    weighted = tune_range(
        SMALL,
        replace(
            SMALL_SPEC,
            goal_targets=tuple((g, 4 * v) for g, v in SMALL_SPEC.goal_targets),
            goal_weights=(("load_step", 4.0), ("motor_step", 4.0)),
        ),
    )
    a, b, c = (r.evaluation for r in (base, scaled, weighted))
    assert b.controller.omega_C == pytest.approx(a.controller.omega_C, rel=1e-4)
    assert b.controller.omega_Q == pytest.approx(a.controller.omega_Q, rel=1e-4)
    assert b.objective == pytest.approx(a.objective / 4, rel=1e-4)
    assert c.objective == pytest.approx(a.objective, rel=1e-4)


def test_a_negligible_goal_leaves_the_other_alone() -> None:
    """With the motor-side target 10⁶ times looser, the minimax is the best load-side design:
    the same as tuning for the load-side goal alone."""
    loose = replace(SMALL_SPEC, goal_targets=(("load_step", 1.0), ("motor_step", 2e4)))
    both = tune_range(SMALL, loose).evaluation
    alone = tune_range(SMALL, replace(loose, goals=("load_step",))).evaluation
    assert both.goals is not None
    assert alone.goals is not None
    assert both.goals.load_step == pytest.approx(alone.goals.load_step, rel=1e-4)
    assert dict(both.normalised)["load_step"] == pytest.approx(both.objective, rel=1e-12)


def test_recommended_design_meets_the_noise_limit_it_was_given() -> None:
    tight = replace(SMALL_SPEC, max_torque_noise=0.03)
    ev = tune_range(SMALL, tight).evaluation
    assert ev.feasible
    assert ev.goals is not None
    assert ev.goals.torque_noise <= 0.03 * (1 + 1e-9)
    loose = tune_range(SMALL, SMALL_SPEC).evaluation
    assert loose.goals is not None
    assert loose.goals.torque_noise > 0.03  # the limit binds: without it the rule goes above


def test_a_bin_anchored_on_the_noise_limit_is_tuned() -> None:
    """The robust design of a stiff hip sits on the torque-noise limit; a schedule bin started
    from it (nominal J_L at the bin's centre) lands a hair above the limit in the exact check
    while the surrogate says it is met. Each round tightens the limit by at least 0.1 %, so the
    bin is tuned within the limit (it used to fail as infeasible after three rounds that moved
    the limit by 1e-5 each)."""
    from srcdob.params import parse_study
    from srcdob.pipeline._common import check_study

    hip = parse_study(
        {
            "name": "hip",
            "implementation": {"sample_time": 1e-4, "delay_samples": 1},
            "tuning": {"multistart": 1, "grid_points": 3},
            "plant": {"J_M": 1e-4, "B_M": 2e-5, "J_L": 0.4, "B_L": 20.0, "K": 4.0, "n": 100},
            "uncertainty": {"J_L": [0.25, 0.6]},
        }
    )
    spec = check_study(hip)
    robust = tune_range(hip, spec).evaluation
    assert robust.goals is not None
    assert robust.goals.torque_noise == pytest.approx(spec.max_torque_noise, rel=1e-3)  # binds
    anchor = (robust.controller.omega_C, float(robust.controller.omega_Q or 0))
    lo, hi = 0.25, math.sqrt(0.25 * 0.6)
    ev = tune_range(hip, spec, (lo, hi), math.sqrt(lo * hi), anchor=anchor, starts=[anchor])
    assert ev.evaluation.feasible
    assert ev.evaluation.goals is not None
    assert ev.evaluation.goals.torque_noise <= spec.max_torque_noise * (1 + 1e-9)


def test_a_bin_whose_anchor_meets_its_constraints_gets_the_anchor_exactly() -> None:
    """A schedule bin is moved towards the robust design within the slack: where the robust
    design itself meets every constraint of that NLP (margins on the bin's samples, the slack
    against the bin's optimum, the caps), the bin's gains are the robust design's, bit for bit
    (a solve from it would end a solver tolerance away); a cap it breaks sends the bin to the
    NLP."""
    robust = tune_range(SMALL, SMALL_SPEC).evaluation
    anchor = (robust.controller.omega_C, float(robust.controller.omega_Q or 0))
    lo, hi = 0.09, math.sqrt(0.09 * 0.11)
    centre = math.sqrt(lo * hi)
    binned = tune_range(SMALL, SMALL_SPEC, (lo, hi), centre, anchor=anchor, starts=[anchor])
    ctrl = binned.evaluation.controller
    assert (ctrl.omega_C, ctrl.omega_Q) == anchor
    assert any(status == "the anchor (within the slack)" for _, _, status in binned.runs)
    assert binned.evaluation.feasible
    far = (0.3 * anchor[0], anchor[1])  # its goals are well beyond the slack
    moved = tune_range(SMALL, SMALL_SPEC, (lo, hi), centre, anchor=far, starts=[anchor])
    assert all(status != "the anchor (within the slack)" for _, _, status in moved.runs)
    assert moved.evaluation.controller.omega_C > far[0] * 1.01


def test_goal_tables_in_the_study_file_as_the_readme_writes_them() -> None:
    """``goal_weights = { motor_step = 0.5 }`` and ``goal_targets = { load_step = 1.6 }`` (the
    README's example) reach the design rule; a date or a nested table inside them is exit 2."""
    import tomllib

    from srcdob.params import parse_study

    base = tomllib.loads(
        (Path(__file__).parents[1] / "srcdob" / "data" / "knee.toml").read_text("utf-8")
    )
    text = "goal_weights = { motor_step = 0.5 }\ngoal_targets = { load_step = 1.6 }\n"
    study = parse_study(base | {"tuning": tomllib.loads(text)})
    spec = TuningSpec.from_study(study)
    assert spec.weight("motor_step") == 0.5
    assert spec.weight("load_step") == 1.0
    assert spec.target("load_step") == 1.6
    for bad, field in (
        ("goal_weights = { motor_step = 1979-05-27 }", "tuning.goal_weights"),
        ("goal_targets = { load_step = { a = 1 } }", "tuning.goal_targets"),
        ("goal_weights = { nothing = 1 }", "goal_weights.nothing"),
    ):
        with pytest.raises(InputError, match=re.escape(field)):
            TuningSpec.from_study(parse_study(base | {"tuning": tomllib.loads(bad)}))


def test_classical_objective_gives_its_old_gains() -> None:
    """objective = "disturbance" is the rule of the previous versions: the same robust design
    (ω_C = 65.45, ω_Q = 483.3 rad/s on the knee, as before this issue)."""
    result = tune_range(STUDY, with_spec(SPEC, objective="disturbance"))
    ctrl = result.evaluation.controller
    assert ctrl.omega_C == pytest.approx(65.4524880896181, rel=1e-6)
    assert ctrl.omega_Q == pytest.approx(483.25947306194143, rel=1e-6)
    assert result.evaluation.goals is None  # no goals asked for


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"goals": ["load_step", "speed"]}, "goals"),
        ({"goals": []}, "goals"),
        ({"goals": ["load_step", "load_step"]}, "goals"),
        ({"goal_targets": {"load_step": -1.0}}, "goal_targets.load_step"),
        ({"goal_weights": {"noise": 1.0}}, "goal_weights.noise"),
        ({"encoder_counts": 1}, "encoder_counts"),
        ({"max_torque_noise": 0.0}, "max_torque_noise"),
        ({"schedule_slack": 0.9}, "schedule_slack"),
        ({"pareto_points": 99}, "pareto_points"),
    ],
)
def test_bad_goal_settings_name_the_field(changes: dict[str, object], field: str) -> None:
    with pytest.raises(InputError) as err:
        TuningSpec.from_mapping(changes)
    assert field in str(err.value)


def test_goal_units_and_columns() -> None:
    assert [GOALS[g].unit for g in SOFT_GOALS] == ["mrad", "mrad", "mrad", "N·m"]
    assert GOALS["torque_noise"].column == "torque_noise_Nm"


# ---------------------------------------------------------------------------------------------
# slow: brute force, the front, the default knee


@pytest.mark.slow
def test_minimax_is_no_worse_than_a_brute_force_grid() -> None:
    """Every design of an 11 × 11 log grid over the search box that meets the hard goals
    (exact check) has a largest normalised goal at least the tuner's (to 0.5 %)."""
    tuned = tune_range(SMALL, SMALL_SPEC).evaluation
    (loC, hiC), (loQ, hiQ) = SMALL_SPEC.omega_C_bounds, SMALL_SPEC.omega_Q_bounds
    best = math.inf
    for wC, wQ in itertools.product(np.geomspace(loC, hiC, 11), np.geomspace(loQ, hiQ, 11)):
        ctrl = make_controller("src+srcdob", SMALL.plant, float(wC), float(wQ))
        ev = evaluate(ctrl, SMALL, SMALL_SPEC, tracking=False)
        if ev.feasible:
            best = min(best, ev.objective)
    assert math.isfinite(best)
    assert tuned.objective <= best * 1.005


@pytest.mark.slow
def test_pareto_front_is_monotone_and_meets_the_hard_goals() -> None:
    """The front of load- against motor-side rejection: along it one goal falls as the other
    rises, and every point, re-checked by the independent loop (steps by simulation; Ms, decay
    rate and damping from the transfer-function roots and response), meets the hard goals and
    its cap."""
    # the whole range: there the best load-side design is far from the best motor-side one
    study = STUDY
    spec = replace(SMALL_SPEC, grid_points=3, pareto_points=4, multistart=2, horizon=SPEC.horizon)
    front = pareto_front(study, spec)
    points = front.front()
    assert len(points) >= 3
    for a, b in itertools.pairwise(points):  # by increasing motor-side value
        assert b.y >= a.y
        assert b.x <= a.x * (1 + 1e-9)
    samples = [p.J_L for p in samples_of(Box.from_study(study), spec.grid_points)]
    for point in points:
        ctrl = make_controller("src+srcdob", study.plant, point.omega_C, point.omega_Q)
        worst_x, worst_y = 0.0, 0.0
        for J_L in samples:
            p = study.plant.with_values(J_L=J_L)
            m = loop_margins(ctrl, p, IMPL, points=600)
            assert m.stable
            assert m.Ms <= spec.max_Ms * (1 + 1e-3)
            assert m.decay_rate >= spec.min_decay_rate * (1 - 1e-6)
            assert m.damping >= spec.min_damping * (1 - 1e-6)
            g = loop_goals(
                ctrl,
                p,
                IMPL,
                horizon=spec.horizon,
                load_torque=spec.load_step_height(study.plant.n),
                motor_torque=spec.motor_step_torque,
                counts=spec.encoder_counts,
            )
            assert g.torque_noise <= spec.max_torque_noise * (1 + 1e-6)
            worst_x, worst_y = max(worst_x, g.load_step * 1e3), max(worst_y, g.motor_step * 1e3)
        assert worst_x == pytest.approx(point.x, rel=1e-6)
        assert worst_y == pytest.approx(point.y, rel=1e-6)
        if point.cap is not None:
            assert worst_y <= point.cap * (1 + 1e-6)


def test_block_simulation_with_shared_powers_is_the_step_by_step_recursion() -> None:
    from srcdob.optimise.goals import _block_outputs, _powers

    rng = np.random.default_rng(3)
    n = 9
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    A = Q @ np.diag(rng.uniform(-0.999, 0.999, n)) @ Q.T  # stable, one slow mode or so
    powers = _powers(A)
    for m, r in ((1, 1), (2, 1), (1, 3), (3, 2)):
        B, C = rng.standard_normal((n, m)), rng.standard_normal((r, n))
        N = 1234  # not a multiple of the block
        alone = _block_outputs(A, B, C, N)
        shared = _block_outputs(A, B, C, N, powers)
        assert np.array_equal(alone, shared)  # the same numbers, to the bit
        x, expected = np.zeros((n, m)), np.empty((N, r, m))
        for k in range(N):  # x[k+1] = A x[k] + B (a unit step on each column)
            expected[k] = C @ x
            x = A @ x + B
        scale = np.max(np.abs(expected))
        assert np.max(np.abs(shared - expected)) <= 1e-12 * scale


def test_losses_say_nothing_is_compared_when_no_goal_has_two_values(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A design without goal values (objective disturbance: the soft goals are "–") is not
    "not worse on any goal": the sentence says there is nothing to compare."""
    from srcdob.reports import goal_table
    from srcdob.reports.goal_table import GoalColumn, GoalRow

    rows = [
        GoalRow("load step", "soft", "load_step", "mrad", "", False),
        GoalRow("phase margin", "hard", "phase_margin_deg", "°", "≥ 30", True),
    ]
    monkeypatch.setattr(goal_table, "_rows", lambda tuning: rows)
    empty = GoalColumn("tuned", "range", {})
    paper = GoalColumn("paper", "range", {"load_step": 2.0, "phase_margin_deg": 40.0})
    text = goal_table._losses(None, empty, paper)  # type: ignore[arg-type]
    assert text == "No goal has a value for both it and paper: nothing to compare."
    better = GoalColumn("tuned", "range", {"load_step": 1.0, "phase_margin_deg": 45.0})
    assert goal_table._losses(None, better, paper) == (  # type: ignore[arg-type]
        "Not worse than paper on any of the 2 goals with values."
    )
    worse = GoalColumn("tuned", "range", {"load_step": 3.0, "phase_margin_deg": 45.0})
    assert goal_table._losses(None, worse, paper).startswith(  # type: ignore[arg-type]
        "Worse than paper: load step 1.5×"
    )
