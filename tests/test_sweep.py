"""Design sweeps (srcdob sweep): the same results bit for bit serially, on 2 local processes
and on a Dask LocalCluster; a worker killed mid-sweep; --resume after an interrupted sweep;
bad --grid specifications. Kept small: a 4-task grid on a study with tiny [tuning] settings."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from srcdob.cli import main
from srcdob.io import dumps_json
from srcdob.optimise.sweep import KILL_ENV, KILL_ONCE_ENV, parse_grid, plan_sweep
from srcdob.params import load_study
from srcdob.pipeline import Sweep, SweepRow, sweep_study
from srcdob.reports.sweep import TaskFiles

STUDY = """\
name = "tiny"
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
multistart = 1
grid_points = 3
"""
GRID = ["max_Ms=1.2,2.0", "controller=src+srcdob,pid+dob"]


@pytest.fixture(scope="module")
def config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("study") / "tiny.toml"
    path.write_text(STUDY, encoding="utf-8")
    return path


def _records(rows: Sequence[SweepRow]) -> list[dict[str, Any]]:
    """The rows' JSON records as a file holds them."""
    return [json.loads(dumps_json(r.record())) for r in rows]


def _results(rows: Sequence[Mapping[str, Any]] | Sequence[SweepRow]) -> list[dict[str, Any]]:
    """The rows without what differs between runs: the wall time and the attempts."""
    records = [r if isinstance(r, Mapping) else json.loads(dumps_json(r.record())) for r in rows]
    return [{k: v for k, v in r.items() if k not in ("seconds", "attempts")} for r in records]


@pytest.fixture(scope="module")
def serial(config: Path, tmp_path_factory: pytest.TempPathFactory) -> Sweep:
    out = tmp_path_factory.mktemp("serial")
    return sweep_study(load_study(config), GRID, journal=TaskFiles(out), workers=1)


def test_serial_sweep_rows(serial: Sweep) -> None:
    assert [r.settings for r in serial.rows] == [
        {"max_Ms": 1.2, "controller": "src+srcdob"},
        {"max_Ms": 1.2, "controller": "pid+dob"},
        {"max_Ms": 2.0, "controller": "src+srcdob"},
        {"max_Ms": 2.0, "controller": "pid+dob"},
    ]
    assert serial.ran == 4
    assert serial.resumed == 0
    for row in _records(serial.rows):
        assert row["status"] in ("feasible", "infeasible")
        if row["status"] == "feasible":
            assert row["worst_Ms"] <= row["max_Ms"] * (1 + 1e-9)
            assert row["omega_C"] > 0
        else:
            assert row["infeasible"]


def test_the_front_is_of_the_objective_the_tasks_were_tuned_for(serial: Sweep) -> None:
    """The Pareto figure plots the tuned objective's value (the study's: goals), not the
    disturbance metric beside it: each controller's dots are its feasible tasks' values."""
    from srcdob.reports.sweep import pareto_figure

    assert {r.objective_kind for r in serial.rows} == {"goals"}
    ax = pareto_figure(serial).axes[0]
    assert ax.get_ylabel() == "largest normalised goal"
    lines = {str(line.get_label()): line for line in ax.get_lines()}
    dots = [
        list(zip(np.asarray(line.get_xdata()), np.asarray(line.get_ydata()), strict=True))
        for name, line in lines.items()
        if name.startswith("_")
    ]
    for name, label in (("src+srcdob", "SRC+SRCDOB"), ("pid+dob", "PID+DOB")):
        feasible = [r for r in serial.rows if r.controller == name and r.status == "feasible"]
        expected = sorted((float(r.settings["max_Ms"]), float(r.objective or 0)) for r in feasible)
        assert expected in dots, (name, expected)
        front = np.asarray(lines[f"{label} front"].get_ydata(), dtype=float)
        assert list(front) == list(np.minimum.accumulate([y for _, y in expected]))
        assert [r.disturbance for r in feasible] != [y for _, y in expected]  # another quantity


def test_a_task_file_without_its_objective_still_loads_and_renders(serial: Sweep) -> None:
    """Task files of an older srcdob record no objective_kind: they load, and the front shows
    their disturbance under that name, as that version did, never a kind it does not know."""
    from dataclasses import replace

    from srcdob.reports.sweep import pareto_figure, sweep_markdown

    records = _records(serial.rows)
    for record in records:
        del record["objective_kind"]
    rows = tuple(SweepRow.from_record(r) for r in records)
    assert all(r.objective_kind is None for r in rows)
    old = replace(serial, rows=rows)
    ax = pareto_figure(old).axes[0]
    assert ax.get_ylabel() == "worst-case disturbance [rad²·s]"  # what that version plotted
    feasible = sorted(
        (float(r.settings["max_Ms"]), float(r.disturbance or 0))
        for r in rows
        if r.controller == "src+srcdob" and r.status == "feasible"
    )
    dots = [
        list(zip(np.asarray(line.get_xdata()), np.asarray(line.get_ydata()), strict=True))
        for line in ax.get_lines()
        if str(line.get_label()).startswith("_")
    ]
    assert feasible in dots
    text = sweep_markdown(old)
    assert "None" not in text
    assert "Each task is tuned for" not in text  # nothing known to say


def test_two_local_processes_equal_serial(serial: Sweep, config: Path, tmp_path: Path) -> None:
    local = sweep_study(load_study(config), GRID, journal=TaskFiles(tmp_path), workers=2)
    assert _results(local.rows) == _results(serial.rows)
    # the journal holds exactly the rows
    for row in _records(local.rows):
        stored = json.loads((tmp_path / f"{row['id']}.json").read_text(encoding="utf-8"))
        assert stored == row


@pytest.mark.slow
def test_dask_local_cluster_equals_serial(serial: Sweep, config: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        remote = sweep_study(
            load_study(config),
            GRID,
            journal=TaskFiles(tmp_path),
            scheduler=cluster.scheduler_address,
        )
    assert _results(remote.rows) == _results(serial.rows)


def _cli(
    config: Path, out: Path, *extra: str, env: Mapping[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    args = [sys.executable, "-m", "srcdob.cli", "sweep", "--config", str(config), "--out"]
    args += [str(out), *(a for g in GRID for a in ("--grid", g)), "--quiet", *extra]
    return subprocess.run(
        args, capture_output=True, text=True, env={**os.environ, **(env or {})}, check=False
    )


@pytest.mark.slow
def test_killed_worker_is_retried(serial: Sweep, config: Path, tmp_path: Path) -> None:
    victim = serial.rows[1].id
    marker = tmp_path / "killed"
    out = tmp_path / "out"
    done = _cli(config, out, "--workers", "2", env={KILL_ENV: victim, KILL_ONCE_ENV: str(marker)})
    assert done.returncode == 0, done.stderr
    assert marker.read_text(encoding="utf-8") == victim  # the task did kill its worker
    summary = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    assert _results(summary["rows"]) == _results(serial.rows)
    attempts = {r["id"]: r["attempts"] for r in summary["rows"]}
    assert attempts[victim] == 2
    assert sorted(p.name for p in (out / "tasks").glob("*.json")) == sorted(
        f"{r.id}.json" for r in serial.rows
    )


@pytest.mark.slow
def test_task_that_always_kills_is_reported(serial: Sweep, config: Path, tmp_path: Path) -> None:
    victim = serial.rows[2].id
    out = tmp_path / "out"
    done = _cli(config, out, "--workers", "2", env={KILL_ENV: victim})
    assert done.returncode == 1, done.stderr
    summary = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    rows = {r["id"]: r for r in summary["rows"]}
    assert rows[victim]["status"] == "failed"
    assert rows[victim]["error"] == "worker process died while running this task"
    assert rows[victim]["attempts"] >= 2
    others = [r for r in serial.rows if r.id != victim]
    assert _results([rows[r.id] for r in others]) == _results(others)
    assert not (out / "tasks" / f"{victim}.json").exists()  # failures are not journaled


@pytest.mark.slow
def test_resume_runs_only_what_is_missing(serial: Sweep, config: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    # serially in this process: the third task kills the sweep itself (an interrupted sweep)
    crashed = _cli(config, out, "--workers", "1", env={KILL_ENV: serial.rows[2].id})
    assert crashed.returncode < 0  # killed by a signal
    assert not (out / "sweep.json").exists()
    journal = sorted(p.name for p in (out / "tasks").glob("*.json"))
    assert journal == sorted(f"{r.id}.json" for r in serial.rows[:2])
    resumed = _cli(config, out, "--workers", "1", "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert "ran 2, resumed 2" in resumed.stderr
    summary = json.loads((out / "sweep.json").read_text(encoding="utf-8"))
    assert _results(summary["rows"]) == _results(serial.rows)
    assert (out / "sweep.csv").read_text(encoding="utf-8").count("\n") == 5
    assert (out / "fig_pareto_Ms.png").stat().st_size > 0


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("max_Ms=0.5", "--grid = 'max_Ms=0.5': tuning.max_Ms = 0.5: must be > 1"),
        ("max_ms=2", "unknown key 'max_ms'; did you mean 'max_Ms'?"),
        ("max_Ms=1.5:2", "a range is lo:hi:count"),
        ("max_Ms=1:2:20000", "count must be an integer in [1, 10000]"),
        ("delay_samples=0.5", "'0.5' is not an integer"),
        ("sample_time=abc", "'abc' is not a number"),
        ("controller=lqr", "controller"),
        ("J_L_width=0.5", "J_L_width = 0.5: must be >= 1"),
        ("max_Ms=2,2", "a value is repeated"),
        ("max_Ms", "must be KEY=v1,v2"),
    ],
)
def test_bad_grid_exits_2(
    spec: str, message: str, config: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    code = main(["sweep", "--config", str(config), "--grid", spec, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("srcdob sweep: error: --grid = ")
    assert message in err
    assert not out.exists()  # before any work


def test_task_cap_and_duplicate_keys(config: Path) -> None:
    study = load_study(config)
    with pytest.raises(Exception, match="a sweep has at most 10000"):
        plan_sweep(study, ["max_Ms=1.1:2:101", "min_disk_margin=0.1:0.9:100"])
    with pytest.raises(Exception, match="already swept"):
        plan_sweep(study, ["max_Ms=1.5", "max_Ms=1.6"])


def test_grid_ranges_and_width() -> None:
    assert parse_grid("max_Ms=1.3:2.0:5").values == (1.3, 1.475, 1.65, 1.825, 2.0)
    assert parse_grid("delay_samples=0:2:3").values == (0, 1, 2)
    plan = plan_sweep(load_study(None), ["J_L_width=4"])
    lo, hi = plan.tasks[0].study.uncertainty["J_L"]
    assert (lo, hi) == (0.1 / 2.0, 0.1 * 2.0)


def test_report_takes_a_finished_sweep(
    serial: Sweep, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """`srcdob report --sweep DIR` adds the sweep's sections (from DIR/sweep.json and its SVG
    figures alone) before the reproducibility section; a folder without a sweep is exit 2."""
    from srcdob.commands.reporting import with_sweep
    from srcdob.io import staged_output
    from srcdob.reports.document import to_html
    from srcdob.reports.sweep import load_sweep_sections, stage_sweep

    folder = tmp_path / "sweep"
    with staged_output(folder) as stage:
        stage_sweep(stage, serial)
    base = {
        "title": "t",
        "subtitle": [["s"]],
        "generator": "g",
        "footer": "f",
        "sections": [
            {"id": "summary", "title": "Summary", "level": 1, "blocks": []},
            {"id": "reproducibility", "title": "Reproducibility", "level": 1, "blocks": []},
        ],
    }
    data = with_sweep(base, load_sweep_sections(folder))
    ids = [s["id"] for s in data["sections"]]
    assert ids == ["summary", "sweep-sweep", "sweep-trade-offs", "reproducibility"]
    figure = data["sections"][2]["blocks"][0]
    assert figure["id"] == "sweep-fig_pareto_Ms"
    from srcdob.reports.sanitise import sanitise_svg  # a report's figures are sanitised

    assert figure["svg"] == sanitise_svg((folder / "fig_pareto_Ms.svg").read_text("utf-8"))
    (table,) = [b for b in data["sections"][1]["blocks"] if b["type"] == "table"]
    assert len(table["rows"]) == len(serial.rows)
    # the tuned objective's value beside the disturbance, and what the figure plots
    head = ["".join(map(str, h)) for h in table["head"]]
    assert "tuned objective" in head
    assert "worst-case disturbance (rad²·s)" in head
    kinds = {r.objective_kind for r in serial.rows if r.status != "failed"}
    assert len(kinds) == 1
    assert f"tuned for ({kinds.pop()}:" in figure["caption"][0]
    html5lib = pytest.importorskip("html5lib")
    html5lib.HTMLParser(strict=True, namespaceHTMLElements=False).parse(to_html(data))
    assert with_sweep(base, None) is base
    code = main(["report", "--from", str(tmp_path), "--sweep", str(tmp_path / "nothing")])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert "--sweep" in err  # checked before the run's own data
