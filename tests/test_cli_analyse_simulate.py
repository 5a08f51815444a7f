"""Tests of the ``srcdob analyse`` and ``srcdob simulate`` commands through ``srcdob.cli.main``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from srcdob.cli import main

TS = 1e-4


@pytest.fixture(scope="module")
def analysed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("analyse")
    import contextlib
    import io

    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = main(["analyse", "--out", str(out), "--formats", "png"])
    assert code == 0
    return out, buffer.getvalue()


def test_analyse_writes_figures_data_and_summary(analysed: tuple[Path, str]) -> None:
    out, stdout = analysed
    names = {p.name for p in out.iterdir()}
    for stem in (
        "fig04_plant",
        "fig08_psrc",
        "fig08b_psrc_times_s2",
        "fig09_motor_sensitivity",
        "fig10_load_sensitivity",
        "compliance_dM_thetaL",
        "compliance_dL_thetaL",
        "compliance_dM_thetaM",
    ):
        assert f"{stem}.png" in names
        assert f"{stem}.csv" in names
    assert not any(name.endswith((".svg", ".pdf")) for name in names)  # --formats png
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["plant"]["resonance"]["f_undamped_Hz"] == pytest.approx(67.04, abs=0.01)
    assert summary["plant"]["antiresonance"]["f_undamped_Hz"] == pytest.approx(61.89, abs=0.01)
    assert summary["true_plant"]["parameters"]["J_L"] == pytest.approx(0.2)
    assert set(summary["margins"]) == {"src+srcdob", "pid+dob"}
    assert summary["controllers"]["src+srcdob"]["omega_C"] == pytest.approx(50 * np.pi)
    assert summary["controllers"]["pid+dob"]["omega_Q"] == pytest.approx(50 * np.pi)
    assert "resonance" in stdout
    assert "anti-resonance" in stdout
    assert "margins" in stdout


def test_analyse_margins_against_J_L(analysed: tuple[Path, str]) -> None:
    out, stdout = analysed
    assert "margins_vs_J_L.png" in {p.name for p in out.iterdir()}
    lines = (out / "margins_vs_J_L.csv").read_text(encoding="utf-8").splitlines()
    assert (
        lines[0] == "controller,J_L,stable,Ms,disk_margin,gain_margin_dB,phase_margin_deg,"
        "decay_rate,damping"
    )
    rows = [line.split(",") for line in lines[1:]]
    J_L = sorted({float(r[1]) for r in rows})
    assert J_L[0] == pytest.approx(0.05)
    assert J_L[-1] == pytest.approx(0.3)
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    worst = summary["robustness_vs_J_L"]["src+srcdob"]["worst"]["worst_Ms"]
    # the worst case is refined between grid points, so it is at least the grid's worst (the
    # grid uses the fast batched response, the worst case the exact margins: 1e-5 relative)
    grid_Ms = max(float(r[3]) for r in rows if r[0] == "src+srcdob")
    assert worst["value"] >= grid_Ms * (1 - 1e-5)
    assert "robustness over the J_L range" in stdout


def test_analyse_csv_columns(analysed: tuple[Path, str]) -> None:
    out, _ = analysed
    lines = (out / "fig09_motor_sensitivity.csv").read_text(encoding="utf-8").splitlines()
    assert lines[0] == "curve,discrete,f_Hz,omega_rad_s,magnitude_dB,phase_deg,re,im"
    curves = {line.split(",")[0] for line in lines[1:]}
    assert curves == {
        "src+srcdob (continuous)",
        "src+srcdob (digital)",
        "pid+dob (continuous)",
        "pid+dob (digital)",
    }
    digital = [float(line.split(",")[3]) for line in lines[1:] if ",1," in line]
    assert max(digital) == pytest.approx(np.pi / TS, rel=1e-9)  # digital stops at Nyquist


def test_analyse_csvs_parse_with_a_csv_reader(analysed: tuple[Path, str]) -> None:
    """Every CSV has the header's number of fields on every row (labels with commas quoted)
    and numbers where numbers belong."""
    import csv

    out, _ = analysed
    files = sorted(out.glob("*.csv"))
    assert len(files) >= 9
    labels = set()
    for path in files:
        with path.open(encoding="utf-8", newline="") as handle:
            rows = list(csv.reader(handle))
        header = rows[0]
        assert all(len(row) == len(header) for row in rows[1:]), path.name
        if header[0] == "curve":
            labels |= {row[0] for row in rows[1:]}
            for row in rows[1:]:
                [float(x) for x in row[2:]]
    assert any("," in label for label in labels)  # Fig. 8's "P_SRC, true plant (...)"


def _simulate(out: Path, *extra: str) -> int:
    return main(["simulate", "--out", str(out), "--formats", "png", *extra])


def test_simulate_motor_step_is_deterministic(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    first, second = tmp_path / "a", tmp_path / "b"
    assert _simulate(first, "--scenario", "motor-step") == 0
    assert _simulate(second, "--scenario", "motor-step") == 0
    names = sorted(p.name for p in first.iterdir() if p.name != ".srcdob-output")
    assert names == [
        "fig11_motor_step.png",
        "sim_motor-step_pid-dob.csv",
        "sim_motor-step_src-srcdob.csv",
        "simulation.json",
    ]
    for name in names:
        assert (first / name).read_bytes() == (second / name).read_bytes(), name
    header = (first / "sim_motor-step_pid-dob.csv").read_text(encoding="utf-8").splitlines()[0]
    assert header == "t,r,theta_L,theta_M,omega_L,omega_M,T_M,d_M,d_L"
    assert "motor-step" in capsys.readouterr().out


def test_simulate_with_a_user_trajectory(tmp_path: Path) -> None:
    t = np.arange(1001) * TS
    ref = 0.05 * (1 - np.cos(2 * np.pi * 2 * t))
    csv = tmp_path / "traj.csv"
    csv.write_text(
        "t,theta_L_ref\n"
        + "".join(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), ref.tolist(), strict=True)),
        encoding="utf-8",
    )
    out = tmp_path / "out"
    assert (
        _simulate(
            out,
            "--scenario",
            "tracking",
            "--trajectory",
            str(csv),
            "--torque-limit",
            "3",
            "--omega-C",
            "314.159",
        )
        == 0
    )
    data = np.loadtxt(out / "sim_tracking_src-srcdob.csv", delimiter=",", skiprows=1)
    assert data.shape == (1001, 9)
    assert np.allclose(data[:, 1], ref, rtol=1e-11, atol=1e-13)
    summary = json.loads((out / "simulation.json").read_text(encoding="utf-8"))
    assert summary["implementation"]["torque_limit"] == 3.0
    assert summary["controllers"]["src+srcdob"]["omega_C"] == pytest.approx(314.159)
    assert {p.name for p in out.iterdir()} >= {"fig13_tracking.png", "fig14_tracking_error.png"}


def _bad_csv(tmp_path: Path, kind: str) -> str:
    rows = {
        "missing": "time,theta_L_ref\n0,0\n0.0001,0\n",
        "nan": "t,theta_L_ref\n0,0\n0.0001,nan\n0.0002,0\n",
        "unsorted": "t,theta_L_ref\n0,0\n0.0002,0\n0.0001,0\n",
        "rate": "t,theta_L_ref\n0,0\n0.001,0\n0.002,0\n",
    }[kind]
    path = tmp_path / f"{kind}.csv"
    path.write_text(rows, encoding="utf-8")
    return str(path)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--omega-C", "-1"], "--omega-C"),
        (["--pid-omega-Q", "0"], "--pid-omega-Q"),
        (["--omega-Q", "nan"], "--omega-Q"),
        (["--true-JL-factor", "0"], "--true-JL-factor"),
        (["--torque-limit", "-2"], "--torque-limit"),
        (["--motor-encoder-counts", "0"], "--motor-encoder-counts"),
        (["--formats", "png,bmp"], "--formats"),
        (["--scenario", "motor-step", "--trajectory", "x.csv"], "--trajectory"),
        (["--trajectory", "CSV:missing"], "missing column 't'"),
        (["--trajectory", "CSV:nan"], "not finite"),
        (["--trajectory", "CSV:unsorted"], "not increasing"),
        (["--trajectory", "CSV:rate"], "differs from the controller's sample time"),
        (["--trajectory", "does-not-exist.csv"], "--trajectory"),
        (["--config", "does-not-exist.toml"], "--config"),
    ],
    ids=[
        "omega-C",
        "pid-omega-Q",
        "omega-Q-nan",
        "JL-factor",
        "torque-limit",
        "encoder",
        "formats",
        "trajectory-scenario",
        "csv-missing",
        "csv-nan",
        "csv-unsorted",
        "csv-rate",
        "csv-absent",
        "config",
    ],
)
def test_simulate_bad_input_exit_2_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    args = [_bad_csv(tmp_path, a[4:]) if a.startswith("CSV:") else a for a in args]
    out = tmp_path / "out"
    assert _simulate(out, *args) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert message in err
    assert "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [(["--omega-C", "0"], "--omega-C"), (["--true-JL-factor", "-1"], "--true-JL-factor")],
    ids=["omega-C", "JL-factor"],
)
def test_analyse_bad_input_exit_2_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    out = tmp_path / "out"
    assert main(["analyse", "--out", str(out), *args]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_unknown_scenario_is_an_argparse_error(tmp_path: Path) -> None:
    assert _simulate(tmp_path / "o", "--scenario", "jump") == 2
    assert not (tmp_path / "o").exists()


def test_simulate_unstable_loop_exit_1_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "slow.toml"
    config.write_text(
        'name = "slow"\n[plant]\nJ_M = 4e-5\nB_M = 1e-5\nJ_L = 0.1\nB_L = 10.0\nK = 1.05\n'
        "n = 120\n[implementation]\nsample_time = 1e-3\ndelay_samples = 1\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    # the paper's omega_Q = 600·2π, given by hand: above this 1 kHz drive's Nyquist frequency
    code = _simulate(
        out, "--config", str(config), "--scenario", "motor-step", "--omega-Q", "3769.9"
    )
    assert code == 1
    err = capsys.readouterr().err
    assert "warning: src+srcdob is unstable" in err
    assert "diverged" in err
    assert not out.exists()


def test_simulate_unstable_but_finite_is_exit_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """An unstable loop whose short run stays finite is still an exit 1, with the reason; the
    files (which show the divergence) are written."""
    config = tmp_path / "slow.toml"
    config.write_text(
        'name = "slow"\n[plant]\nJ_M = 4e-5\nB_M = 1e-5\nJ_L = 0.1\nB_L = 10.0\nK = 1.05\n'
        "n = 120\n[implementation]\nsample_time = 1e-3\ndelay_samples = 1\n",
        encoding="utf-8",
    )
    trajectory = tmp_path / "short.csv"
    rows = [f"{k * 1e-3:.6g},{1e-3 * k / 50:.6g}" for k in range(51)]
    trajectory.write_text("t,theta_L_ref\n" + "\n".join(rows) + "\n", encoding="utf-8")
    out = tmp_path / "out"
    code = _simulate(
        out, "--config", str(config), "--scenario", "tracking", "--trajectory", str(trajectory)
    )
    err = capsys.readouterr().err
    assert code == 1, err
    assert "unstable on the true plant: src+srcdob" in err
    assert (out / "simulation.json").exists()
