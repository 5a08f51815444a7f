"""Tests of srcdob/optimise/robustness.py: verdicts, worst cases re-checkable by srcdob.margins."""

from __future__ import annotations

import math

import pytest
from numpy.testing import assert_allclose

from srcdob.controllers import SRCDOB, paper_controllers
from srcdob.errors import InputError
from srcdob.margins import margins
from srcdob.optimise.robustness import Box, RobustnessReport, robustness, samples_of
from srcdob.params import default_study

STUDY = default_study()


@pytest.fixture(scope="module")
def paper_report() -> RobustnessReport:
    return robustness(paper_controllers(STUDY.plant)["src+srcdob"], STUDY, points=4)


def test_worst_values_recomputed_by_margins(paper_report: RobustnessReport) -> None:
    ctrl = paper_controllers(STUDY.plant)["src+srcdob"]
    for key, attribute in (("worst_Ms", "Ms"), ("worst_disk_margin", "disk_margin")):
        worst = paper_report.worst[key]
        exact = margins(ctrl, worst.plant, STUDY.implementation)
        assert_allclose(worst.value, getattr(exact, attribute), rtol=1e-12)


def test_refined_worst_not_better_than_grid(paper_report: RobustnessReport) -> None:
    grid_Ms = max(s.Ms for s in paper_report.samples)
    assert paper_report.worst["worst_Ms"].value >= grid_Ms * (1 - 1e-6)
    assert paper_report.verdict == "stable"
    # the paper's point breaks the default Ms <= 2 (measured: 2.43 at J_L = 0.3)
    assert_allclose(paper_report.worst["worst_Ms"].value, 2.43, rtol=5e-3)


def test_undamped_plant_is_never_called_stable() -> None:
    plant = STUDY.plant.with_values(B_M=0.0, B_L=0.0)
    ctrl = SRCDOB(plant, 50 * math.pi, 1200 * math.pi)
    report = robustness(
        ctrl, Box(plant, {"J_L": (0.05, 0.3)}), STUDY.implementation, points=3, refine=False
    )
    assert report.verdict != "stable"
    assert any("damping" in note for note in report.warnings)
    assert math.isnan(report.worst_fields()["worst_Ms"])


@pytest.mark.parametrize(
    ("ranges", "count"),
    [({"J_L": (0.05, 0.3)}, 5), ({"J_L": (0.05, 0.3), "K": (1.0, 1.1)}, 10)],
    ids=["J_L only", "with K corners"],
)
def test_samples_grid_and_corners(ranges: dict[str, tuple[float, float]], count: int) -> None:
    plants = samples_of(Box(STUDY.plant, ranges), 5)
    assert len(plants) == count
    assert_allclose(sorted({p.J_L for p in plants})[::4], [0.05, 0.3], rtol=1e-12)


def test_box_requires_J_L() -> None:
    with pytest.raises(InputError, match="J_L"):
        Box(STUDY.plant, {"K": (1.0, 1.1)})


def test_gain_margin_counts_both_directions() -> None:
    """PID+DOB's GM is a gain-reduction margin (−13 dB from a low-frequency phase crossover):
    the worst case is min(upper, −lower) in dB, and "min_gain_margin_dB" is held to it."""
    from srcdob.optimise.config import TuningSpec

    ctrl = paper_controllers(STUDY.plant)["pid+dob"]
    report = robustness(ctrl, Box(STUDY.plant, {"J_L": (0.2, 0.2)}), STUDY.implementation, points=2)
    m = margins(ctrl, STUDY.plant.with_values(J_L=0.2), STUDY.implementation)
    assert m.gain_margin_dB < 0
    worst = report.worst_fields()
    assert_allclose(
        worst["worst_gain_margin_dB"],
        min(m.gain_margin_upper_dB, -m.gain_margin_lower_dB),
        rtol=1e-12,
    )
    limit = -m.gain_margin_lower_dB + 0.5  # just above the reduction margin
    assert "min_gain_margin_dB" in TuningSpec(min_gain_margin_dB=limit).violated(worst)
    assert "min_gain_margin_dB" not in TuningSpec(min_gain_margin_dB=limit - 1).violated(worst)


def test_one_rule_for_the_loop() -> None:
    """A study's digital implementation by default, the ideal loop asked for by name; a Box has
    no implementation of its own."""
    ctrl = paper_controllers(STUDY.plant)["src+srcdob"]
    digital = robustness(ctrl, STUDY, points=2, refine=False)
    assert digital.impl == STUDY.implementation
    continuous = robustness(ctrl, STUDY, points=2, refine=False, loop="continuous")
    assert continuous.impl is None
    box = Box(STUDY.plant, {"J_L": (0.05, 0.3)})
    assert robustness(ctrl, box, loop="continuous", points=2, refine=False).impl is None
    with pytest.raises(InputError, match="a Box has no implementation"):
        robustness(ctrl, box, points=2)
    with pytest.raises(InputError, match="continuous loop has no implementation"):
        robustness(ctrl, STUDY, STUDY.implementation, loop="continuous")
    with pytest.raises(InputError, match="loop = 'ideal'"):
        robustness(ctrl, STUDY, loop="ideal")  # type: ignore[arg-type]
