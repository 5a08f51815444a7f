"""The report on studies other than the paper's knee: the true plant inside the study's range,
every sentence from the study (no Table I numbers), and the rule behind the true plant."""

from __future__ import annotations

import math
import re
import tomllib

import pytest

from srcdob.params import Study, default_study, parse_study
from srcdob.pipeline import true_plant, true_plant_rule


def _study(J_L: float, lo: float | None, hi: float | None) -> Study:
    text = (
        'name = "other"\n[plant]\nJ_M = 4e-5\nB_M = 1e-5\n'
        f"J_L = {J_L!r}\nB_L = 10.0\nK = 1.05\nn = 120\n"
        + (f"[uncertainty]\nJ_L = [{lo!r}, {hi!r}]\n" if lo is not None else "")
        + "[implementation]\nsample_time = 1e-4\ndelay_samples = 1\n"
    )
    return parse_study(tomllib.loads(text))


@pytest.mark.parametrize(
    ("J_L", "lo", "hi", "expected", "rule"),
    [
        (0.1, 0.05, 0.3, 0.2, "paper"),  # the paper's knee: 2·J_Ln inside the range
        (0.1, 0.05, 0.2, 0.2, "paper"),  # on its edge
        (0.1, 0.098, 0.103, 0.103, "farthest"),  # a fitted knee: 1.03 against 1/0.98
        (0.1, 0.09, 0.105, 0.09, "farthest"),  # 1/0.9 = 1.11 > 1.05: the lower end
        (0.4, 0.25, 0.6, 0.25, "farthest"),  # the leg's hip: 0.4/0.25 = 1.6 > 1.5
        (0.1, 0.1, 0.1, 0.1, "nominal"),
        (0.1, None, None, 0.1, "nominal"),
    ],
)
def test_the_true_plant_lies_inside_the_range(
    J_L: float, lo: float | None, hi: float | None, expected: float, rule: str
) -> None:
    study = _study(J_L, lo, hi)
    value, found = true_plant_rule(study)
    assert found == rule
    assert value == pytest.approx(expected, rel=1e-12)
    assert pytest.approx(expected, rel=1e-12) == true_plant(study).J_L
    rng = study.range_of("J_L")
    assert rng[0] <= true_plant(study).J_L <= rng[1]
    # the farthest end is the largest load-inertia error in ratio
    if rule == "farthest":
        errors = [abs(math.log(v / J_L)) for v in rng]
        assert abs(math.log(expected / J_L)) == max(errors)


def test_a_given_factor_is_used_as_given() -> None:
    value, rule = true_plant_rule(default_study(), 3.0)
    assert rule == "given"
    assert value == pytest.approx(0.3)


@pytest.mark.slow
def test_a_fitted_study_is_reported_from_its_own_numbers() -> None:
    """A narrow range around a fitted J_L: analysed and simulated at the range's far end (not
    at 2·J_Ln, far outside it), the report says so, and its prose quotes the study's
    frequencies, not Table I's."""
    from srcdob.pipeline import run_study
    from srcdob.plant import antiresonance, resonance
    from srcdob.reports import report as rep

    study = _study(0.0995, 0.098, 0.103)
    results = run_study(study)
    assert results.analysis is not None
    assert results.simulation is not None
    assert results.analysis.true_plant.J_L == 0.103
    assert results.simulation.true_plant.J_L == 0.103
    html = rep.render_html(rep.report_data(results))
    before = html.split('<section id="errata">')[0]  # the errata quote the paper's Table I
    assert "67.0 Hz" not in before
    assert "61.9 Hz" not in before
    f_r = resonance(study.plant) / (2 * math.pi)
    f_a = antiresonance(study.plant) / (2 * math.pi)
    assert f"{f_r:.4g} Hz" in before
    assert f"{f_a:.4g} Hz" in before
    assert "farthest from the nominal" in before
    assert "lies outside the range" in before
    assert not re.search(r"0\.2 kg·m²", before)
