"""Limits the numerics need, checked before any work: exit 2, one line naming the field,
nothing written (issue 9, item 2)."""

from __future__ import annotations

from pathlib import Path

import pytest

from srcdob.cli import main
from srcdob.optimise import tune
from srcdob.optimise.config import MAX_MULTISTART


def _study(tmp_path: Path, implementation: str = "", tuning: str = "") -> Path:
    """The knee study, with ``implementation`` lines in place of its sampling (or added) and
    a ``[tuning]`` table."""
    values = {"sample_time": "1e-4", "delay_samples": "1"}
    for line in implementation.splitlines():
        key, value = (part.strip() for part in line.split("=", 1))
        values[key] = value
    text = (
        'name = "limits"\n[plant]\nJ_M = 4e-5\nB_M = 1e-5\nJ_L = 0.1\nB_L = 10.0\nK = 1.05\n'
        "n = 120\n[uncertainty]\nJ_L = [0.05, 0.3]\n[implementation]\n"
        + "".join(f"{k} = {v}\n" for k, v in values.items())
        + (f"[tuning]\n{tuning}\n" if tuning else "")
    )
    path = tmp_path / "study.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("implementation", "tuning", "field", "problem"),
    [
        ("delay_samples = 2000", "", "implementation.delay_samples", "at most 100"),
        ("sample_time = 1e308", "", "implementation.sample_time", "must be in [1e-09, 0.1] s"),
        ("sample_time = 1e-300", "", "implementation.sample_time", "must be in [1e-09, 0.1] s"),
        ("", "horizon = 1e6", "tuning.horizon", "at most 1e+07 sample times"),
        ("", "grid_points = 100000", "tuning.grid_points", "at most 201"),
        ("", "multistart = 1000000", "tuning.multistart", "at most 49"),
        ("", "bins = 1000", "tuning.bins", "at most 64"),
    ],
)
def test_limits_exit_2_before_any_work(  # noqa: PLR0917 (pytest passes parameters by name)
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    implementation: str,
    tuning: str,
    field: str,
    problem: str,
) -> None:
    out = tmp_path / "out"
    code = main(
        ["run", "--config", str(_study(tmp_path, implementation, tuning)), "--out", str(out)]
    )
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1, err
    assert field in err
    assert problem in err
    assert not out.exists()


def test_multistart_cap_is_the_scan() -> None:
    """The cap written in the error is the number of scan points the tuner has."""
    assert tune._SCAN**2 == MAX_MULTISTART


@pytest.mark.parametrize("command", ["verify", "derive", "analyse", "simulate", "certify"])
def test_commands_that_do_not_tune_reject_a_malformed_tuning_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    study = _study(tmp_path, tuning="max_Ms = -1")
    out = ["--out", str(tmp_path / "out")] if command != "verify" else []
    assert main([command, "--config", str(study), *out]) == 2
    err = capsys.readouterr().err
    assert "tuning.max_Ms = -1" in err
    assert not (tmp_path / "out").exists()
