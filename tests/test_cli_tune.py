"""Tests of ``srcdob tune``: the tables, re-checking rows from gains.json alone, bad input."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest
from numpy.testing import assert_allclose

from srcdob.cli import main
from srcdob.margins import margins
from srcdob.optimise.tables import from_json

STUDY = """name = "knee"
[plant]
J_M = 4e-5
B_M = 1e-5
J_L = 0.1
B_L = 10.0
K = 1.05
n = 120
[uncertainty]
J_L = [0.05, 0.3]
[implementation]
sample_time = 1e-4
delay_samples = 1
[tuning]
grid_points = 3
multistart = 2
bins = 2
"""


@pytest.fixture(scope="module")
def tuned(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, Path, str]:
    root = tmp_path_factory.mktemp("tune")
    config = root / "study.toml"
    config.write_text(STUDY, encoding="utf-8")
    out = root / "out"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(["tune", "--config", str(config), "--out", str(out)])
    return code, out, stdout.getvalue()


def test_summary_table_on_stdout(tuned: tuple[int, Path, str]) -> None:
    _, _, text = tuned
    lines = text.splitlines()
    # first the search bounds the study did not give, derived from its 10 kHz sampling
    assert lines[0].startswith("omega_C_bounds = [31.4159, 1256.64] rad/s (not in [tuning]")
    assert lines[1].startswith("omega_Q_bounds = [62.8319, 9424.78] rad/s (not in [tuning]")
    derived = [line.split(" = ")[0] for line in lines if "(not in [tuning]" in line]
    # then the goals' settings the study did not give, each with its reason
    for name in ("encoder_counts", "max_torque_noise", "goal_targets"):
        assert name in derived
    lines = lines[len(derived) :]
    for head in (
        "ω_C rad/s",
        "(Hz)",
        "objective",
        "Ms",
        "disk α",
        "GM dB",
        "PM deg",
        "decay 1/s",
        "binding constraint (where)",
    ):
        assert head in lines[0]
    assert lines[1].startswith("robust design for the whole range")
    assert any(line.startswith("paper") and "violates:" in line for line in lines)


def test_writes_every_table(tuned: tuple[int, Path, str]) -> None:
    code, out, _ = tuned
    assert code == 0
    names = sorted(p.name for p in out.iterdir() if p.name != ".srcdob-output")
    assert names == [
        "comparison.md",
        "fig_pareto.pdf",
        "fig_pareto.png",
        "fig_pareto.svg",
        "gains.csv",
        "gains.h",
        "gains.json",
        "gains.md",
        "gains.tex",
        "goals.md",
        "pareto.csv",
        "schedule.csv",
    ]
    data = json.loads((out / "gains.json").read_text(encoding="utf-8"))
    assert len(data["rows"]) == 3  # robust + 2 bins
    scheduled = data["meta"]["scheduled"]  # the interpolating schedule beside the bins
    assert len(scheduled["table"]) == len((out / "schedule.csv").read_text().splitlines()) - 1
    assert scheduled["degree"] <= 2
    comparison = (out / "comparison.md").read_text(encoding="utf-8")
    assert "paper" in comparison
    # the objective of the table is the tuned one (goals: the largest normalised goal, no
    # unit), and the rows' values are the gain table's objective
    assert data["meta"]["objective"].startswith("goals: the largest of weight")
    head = next(line for line in comparison.splitlines() if line.startswith("| design"))
    assert "objective (normalised)" in head
    assert "rad²·s" not in head


def test_rows_recheckable_from_gains_json(tuned: tuple[int, Path, str]) -> None:
    _, out, _ = tuned
    table = from_json((out / "gains.json").read_text(encoding="utf-8"))
    for row in table.rows:
        ctrl = table.controller_of(row)
        for key, where, attribute in (
            ("worst_Ms", "worst_Ms_J_L", "Ms"),
            ("worst_disk_margin", "worst_disk_margin_J_L", "disk_margin"),
        ):
            plant = table.plant.with_values(J_L=getattr(row, where))
            m = margins(ctrl, plant, table.implementation)
            assert m.stable == row.stable
            assert_allclose(getattr(m, attribute), getattr(row, key), rtol=1e-9)
        # the classical margins: |PM| and the gain margin in either direction, min(upper, −lower)
        m = margins(
            ctrl, table.plant.with_values(J_L=row.worst_gain_margin_J_L), table.implementation
        )
        assert_allclose(m.gain_margin_abs_dB, row.worst_gain_margin_dB, rtol=1e-9)
        m = margins(
            ctrl, table.plant.with_values(J_L=row.worst_phase_margin_J_L), table.implementation
        )
        assert_allclose(abs(m.phase_margin_deg), row.worst_phase_margin_deg, rtol=1e-9)


@pytest.mark.parametrize(
    ("extra", "field"),
    [("max_ms = 2.0\n", "tuning.max_ms"), ("omega_C_bounds = [0.0, 10.0]\n", "omega_C_bounds")],
    ids=["unknown key", "bound <= 0"],
)
def test_bad_input_exit_2_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: str, field: str
) -> None:
    config = tmp_path / "bad.toml"
    config.write_text(STUDY + extra, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["tune", "--config", str(config), "--out", str(out)]) == 2
    assert field in capsys.readouterr().err
    assert not out.exists()


def test_infeasible_exit_1_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "hard.toml"
    config.write_text(STUDY + "max_Ms = 1.05\nomega_C_bounds = [628.3, 1256.6]\n", encoding="utf-8")
    out = tmp_path / "out"
    assert main(["tune", "--config", str(config), "--out", str(out), "--no-schedule"]) == 1
    err = capsys.readouterr().err
    assert "best achievable worst-case Ms" in err
    assert "Traceback" not in err
    assert not out.exists()
