"""The default knee's recommendation under the default goals (issue 17's targets), re-checked from
``gains.json`` alone by independent code (tests/goal_check.py): the load- and motor-side steps,
the encoder's torque noise and the tracking cycle re-simulated on a plant written from its
equations of motion, the margins from transfer functions in high precision; the goal table
``goals.md`` against the same numbers."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from goal_check import loop_goals, loop_margins, simulate_loop

from srcdob.io import staged_output
from srcdob.optimise.robustness import Box, samples_of
from srcdob.optimise.tables import GainTable, from_json
from srcdob.params import default_study
from srcdob.pipeline import tune_study
from srcdob.reports.outputs import write_tuning
from srcdob.simulate import builtin_scenario

pytestmark = pytest.mark.slow

STUDY = default_study()
# the issue's targets: the paper's §IV gains' worst-case load-step ISE (unit step of d_L) and
# ten times their motor-step ISE (unit step of d_M), J_L in [0.05, 0.3], digital loop
PAPER_LOAD_ISE = 1.98e-10
MOTOR_ISE_LIMIT = 10 * 5.6e-10


@pytest.fixture(scope="module")
def tuned(tmp_path_factory: pytest.TempPathFactory) -> tuple[GainTable, dict[str, Any], Path]:
    out = tmp_path_factory.mktemp("knee") / "tune"
    tuning = tune_study(STUDY)
    with staged_output(out) as stage:
        write_tuning(stage, tuning)
    text = (out / "gains.json").read_text(encoding="utf-8")
    return from_json(text), json.loads(text), out


def _goals(ctrl: Any, J_L: float, table: GainTable, data: dict[str, Any]) -> Any:
    tuning = data["meta"]["tuning"]
    impl = table.implementation
    return loop_goals(
        ctrl,
        table.plant.with_values(J_L=J_L),
        impl,
        horizon=tuning["horizon"],
        load_torque=tuning["load_step_torque"] or table.plant.n,
        motor_torque=tuning["motor_step_torque"],
        counts=tuning["encoder_counts"],
    )


def _samples(data: dict[str, Any]) -> list[float]:
    points = int(data["meta"]["tuning"]["grid_points"])
    return [p.J_L for p in samples_of(Box.from_study(STUDY), points)]


def test_recommendation_meets_the_targets(
    tuned: tuple[GainTable, dict[str, Any], Path],
) -> None:
    """Worst case over the tuner's J_L samples: load-step ISE no worse than the paper's gains'
    1.98e-10, motor-step ISE at most ten times theirs, by the independent loop; and the paper's
    own numbers reproduced by the same loop."""
    table, data, _ = tuned
    robust = table.controller_of(table.rows[0])
    paper = data["meta"]["comparison"][1]
    assert paper["label"].startswith("paper, section IV")
    from srcdob.controllers import make_controller

    paper_ctrl = make_controller("src+srcdob", table.plant, paper["omega_C"], paper["omega_Q"])
    horizon = data["meta"]["tuning"]["horizon"]
    n = table.plant.n
    ise: dict[str, list[float]] = {"load": [], "motor": [], "paper_load": [], "paper_motor": []}
    for J_L in _samples(data):
        ours, theirs = _goals(robust, J_L, table, data), _goals(paper_ctrl, J_L, table, data)
        # RMS over the horizon of a step of height h: ISE per unit step = horizon · (RMS / h)²
        ise["load"].append(horizon * (ours.load_step / n) ** 2)
        ise["motor"].append(horizon * ours.motor_step**2)
        ise["paper_load"].append(horizon * (theirs.load_step / n) ** 2)
        ise["paper_motor"].append(horizon * theirs.motor_step**2)
    assert max(ise["paper_load"]) == pytest.approx(PAPER_LOAD_ISE, rel=0.01)
    assert max(ise["paper_motor"]) == pytest.approx(5.6e-10, rel=0.01)
    assert max(ise["load"]) <= max(ise["paper_load"])
    assert max(ise["load"]) <= PAPER_LOAD_ISE
    assert max(ise["motor"]) <= MOTOR_ISE_LIMIT
    assert max(ise["motor"]) <= 10 * max(ise["paper_motor"])


def test_recommendation_meets_every_hard_goal(
    tuned: tuple[GainTable, dict[str, Any], Path],
) -> None:
    table, data, _ = tuned
    spec = data["meta"]["tuning"]
    robust = table.controller_of(table.rows[0])
    for J_L in _samples(data):
        p = table.plant.with_values(J_L=J_L)
        m = loop_margins(robust, p, table.implementation, points=800)
        assert m.stable
        assert m.Ms <= spec["max_Ms"] * (1 + 1e-3)
        assert m.decay_rate >= spec["min_decay_rate"]
        assert m.damping >= spec["min_damping"]
        g = _goals(robust, J_L, table, data)
        assert g.torque_noise <= spec["max_torque_noise"] * (1 + 1e-9)


def test_goal_table_equals_the_independent_numbers(
    tuned: tuple[GainTable, dict[str, Any], Path],
) -> None:
    """goals.md's recommended and paper columns against the independent loop's worst case
    over the same samples (to the 3 digits the table prints); tracking at the range ends."""
    table, data, out = tuned
    text = (out / "goals.md").read_text(encoding="utf-8")
    rows = {
        line.split(" | ")[0].lstrip("| "): line.split(" | ")
        for line in text.splitlines()
        if line.startswith("| ") and " | soft: " in line
    }
    robust = table.controller_of(table.rows[0])
    worst = {"load_step": 0.0, "motor_step": 0.0, "torque_noise": 0.0}
    for J_L in _samples(data):
        g = _goals(robust, J_L, table, data)
        worst = {k: max(v, getattr(g, k)) for k, v in worst.items()}
    recorded = data["meta"]["comparison"][0]["goals"]
    for key, scale, title in (
        ("load_step", 1e3, "load-side step"),
        ("motor_step", 1e3, "motor-side step"),
        ("torque_noise", 1.0, "torque noise"),
    ):
        assert recorded[key] == pytest.approx(worst[key] * scale, rel=1e-6), key
        row = next(v for k, v in rows.items() if k.startswith(title))
        head = [c.strip() for c in text.split("\n| goal | ")[1].split("\n")[0].split(" | ")]
        column = next(i for i, h in enumerate(head, start=1) if h.startswith("recommended"))
        if head[column - 1].startswith("recommended: interpolating schedule"):
            column += 1  # the robust row beside it
        assert float(row[column].strip()) == pytest.approx(worst[key] * scale, rel=5e-3), key
    scenario = builtin_scenario("tracking", table.implementation.sample_time)
    for J_L in (0.05, 0.3):
        p = table.plant.with_values(J_L=J_L)
        theta_L, _ = simulate_loop(
            robust, p, table.implementation, r=scenario.r, d_M=scenario.d_M, d_L=scenario.d_L
        )
        rms = math.sqrt(float(((scenario.r - theta_L) ** 2).mean()))
        assert rms * 1e3 <= recorded["tracking"] * (1 + 1e-6)


def test_bins_stay_near_the_robust_design_in_noise(
    tuned: tuple[GainTable, dict[str, Any], Path],
) -> None:
    """No schedule bin needs more than twice the robust design's torque noise (independent
    loop at each bin's ends), unless the tuner's notes say why; neighbouring bins within 3×."""
    table, data, _ = tuned
    robust = table.controller_of(table.rows[0])
    noise = max(_goals(robust, J, table, data).torque_noise for J in (0.05, 0.3))
    notes = data["meta"].get("bin_notes", [])
    for k, row in enumerate(table.rows[1:], start=1):
        ctrl = table.controller_of(row)
        lo, hi = row.J_L_range
        worst = max(_goals(ctrl, J, table, data).torque_noise for J in (lo, hi))
        if worst > 2 * noise:
            assert any(note.startswith(f"schedule bin {k}:") for note in notes)
    for a, b in zip(table.rows[1:], table.rows[2:], strict=False):
        for key in ("omega_C", "omega_Q"):
            va, vb = getattr(a, key), getattr(b, key)
            assert max(va, vb) / min(va, vb) <= 3 or data["meta"]["schedule_jumps"]
