"""The interpolating gain schedule (issue 11, item 3): ω_C(J_L), ω_Q(J_L) smooth in ln J_L, every
frozen J_L meeting the constraints, the objective close to the best narrow-bin design there,
written to gains.json, schedule.csv and gains.h; binned rows that jump are flagged."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from srcdob.optimise.schedule import ScheduledDesign, neighbour_jumps, tune_schedule
from srcdob.optimise.tables import GainTable
from srcdob.optimise.tune import evaluate, tune_range, with_spec
from srcdob.params import default_study
from srcdob.pipeline import tuning_spec
from srcdob.reports.gain_tables import schedule_csv, to_c_header

STUDY = default_study()
# the classical objective, whose narrow-bin optima the schedule interpolates (issue 11); the
# design goals' schedule, anchored at the robust design, is tested in tests/test_goals.py
SPEC = with_spec(tuning_spec(STUDY), objective="disturbance")


@pytest.fixture(scope="module")
def design() -> ScheduledDesign:
    return tune_schedule(STUDY, SPEC, check_points=200)


def test_schedule_meets_every_constraint_at_200_frozen_J_L(design: ScheduledDesign) -> None:
    lo, hi = STUDY.range_of("J_L")
    assert len(design.checks) == 200
    Js = [row["J_L"] for row in design.checks]
    assert Js[0] == lo
    assert Js[-1] == hi
    assert design.meets_constraints, design.violations[:3]
    for row in design.checks:
        assert row["stable"]
        assert row["violated"] == []
        assert row["worst_Ms"] <= SPEC.max_Ms * (1 + 1e-9)
        assert row["worst_disk_margin"] >= SPEC.min_disk_margin * (1 - 1e-9)
        assert row["worst_decay_rate"] >= SPEC.min_decay_rate
        assert row["worst_damping"] >= SPEC.min_damping


def test_schedule_is_smooth(design: ScheduledDesign) -> None:
    """A polynomial of degree ≤ 2 in ln J_L: neighbouring frozen J_L differ by little."""
    assert design.degree <= 2
    for a, b in zip(design.checks, design.checks[1:], strict=False):
        for key in ("omega_C", "omega_Q"):
            assert max(a[key], b[key]) / min(a[key], b[key]) < 1.05


@pytest.mark.parametrize("where", [0.17, 0.41, 0.63, 0.88], ids=lambda w: f"x{w}")
def test_objective_within_1_2_of_a_narrow_bin_design(design: ScheduledDesign, where: float) -> None:
    """At J_L between the anchors, the schedule's objective at the frozen J_L is at most 1.2 ×
    that of the best fixed design tuned for a narrow bin there (tuned here, not an anchor)."""
    lo, hi = STUDY.range_of("J_L")
    J = lo * (hi / lo) ** where
    reference = tune_range(STUDY, with_spec(SPEC, grid_points=3), (J / 1.02, J * 1.02), J)
    frozen = with_spec(SPEC, grid_points=2)
    best = evaluate(reference.evaluation.controller, STUDY, frozen, (J, J), refine=False)
    ours = evaluate(design.controller_at(STUDY, J), STUDY, frozen, (J, J), refine=False)
    assert ours.feasible
    assert ours.objective <= 1.2 * best.objective


def test_omega_follows_the_coefficients(design: ScheduledDesign) -> None:
    for row in design.checks[::37]:
        x = design.x(row["J_L"])
        wC = math.exp(sum(c * x**i for i, c in enumerate(design.omega_C_coefficients)))
        lo, hi = design.bounds[0]
        assert row["omega_C"] == pytest.approx(min(max(wC, lo), hi), rel=1e-12)


def _table_with(design: ScheduledDesign) -> GainTable:
    from srcdob.pipeline import gain_row

    robust = tune_range(STUDY, with_spec(SPEC, multistart=1))
    return GainTable(
        STUDY.plant,
        STUDY.uncertainty,
        STUDY.implementation,
        SPEC.controller,
        (gain_row(robust, STUDY),),
        {"scheduled": design.as_dict()},
    )


def test_schedule_csv_and_header_compile(design: ScheduledDesign, tmp_path: Path) -> None:
    table = _table_with(design)
    csv = schedule_csv(table.meta["scheduled"]).splitlines()
    # every head names its unit, in gains.csv's form (SRC's k_p acts on e_SRC: 1/s²)
    heads = csv[0].split(",")
    assert heads[:4] == ["J_L [kg*m^2]", "omega_C [rad/s]", "omega_Q [rad/s]", "alpha [kg*m^2]"]
    assert "kp [1/s^2]" in heads
    assert "worst_phase_margin_deg [deg]" in heads
    assert all(re.fullmatch(r"\w+ \[[^\]]+\]", h) for h in heads), heads
    assert len(csv) == 1 + 200
    header = to_c_header(table)
    assert "#define SRCDOB_GAINS_SCHED_POINTS 200" in header
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine")
    (tmp_path / "gains.h").write_text(header, encoding="utf-8")
    program = tmp_path / "main.c"
    program.write_text(
        '#include <math.h>\n#include <stdio.h>\n#include "gains.h"\n'
        "int main(void) {\n"
        "    int i; double x, s = 0.0;\n"
        "    x = log(srcdob_gains_sched_J_L[7] / srcdob_gains_sched_center)"
        " / srcdob_gains_sched_half_span;\n"
        "    for (i = SRCDOB_GAINS_SCHED_DEGREE; i >= 0; --i)"
        " s = s * x + srcdob_gains_sched_omega_C_coef[i];\n"
        '    printf("%.17g %.17g\\n", exp(s), srcdob_gains_sched_omega_C[7]);\n'
        "    return 0;\n}\n",
        encoding="utf-8",
    )
    flags = ["-std=c99", "-Wall", "-Werror", "-Wextra", "-pedantic"]
    subprocess.run([cc, *flags, str(program), "-o", str(tmp_path / "main"), "-lm"], check=True)
    out = subprocess.run([str(tmp_path / "main")], check=True, capture_output=True, text=True)
    from_coefficients, tabulated = (float(v) for v in out.stdout.split())
    assert from_coefficients == pytest.approx(tabulated, rel=1e-12)


def test_neighbour_jumps_flag_the_issue_s_example() -> None:
    rows = [((0.05, 0.0783), 717.0, 768.0), ((0.0783, 0.1225), 57.0, 3399.0)]
    jumps = neighbour_jumps(rows)
    assert len(jumps) == 2  # ω_C by 12.6, ω_Q by 4.4
    assert "omega_C 717 and 57" in jumps[0]
    assert neighbour_jumps([((0.05, 0.1), 100.0, 100.0), ((0.1, 0.2), 250.0, 90.0)]) == []


def test_point_range_has_no_schedule_axis() -> None:
    """A range that is a point has no axis: x is 0 and ω the constant terms (clipped)."""
    bounds = (SPEC.omega_C_bounds, SPEC.omega_Q_bounds)
    d = ScheduledDesign(
        "src+srcdob", (0.1, 0.1), 0.1, 0.0, (6.0,), (7.0,), bounds, True, (), (), ()
    )
    assert d.x(0.2) == 0.0
    assert d.omega(0.1) == pytest.approx((math.exp(6.0), math.exp(7.0)))
    assert d.degree == 0
