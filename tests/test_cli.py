"""The CLI: verify, derive, exit codes and bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from srcdob.cli import main


def test_verify_table(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify"]) == 0
    out = capsys.readouterr().out
    assert "checks hold" in out
    assert "17         wrong" in out


def test_verify_json_shape(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"checks", "errata"}
    for c in data["checks"]:
        assert {"id", "equations", "claim", "holds"} <= set(c)
        assert all(isinstance(e, str) for e in c["equations"])
        assert c["holds"] is True
    for e in data["errata"]:
        assert {"equation", "status", "note", "derived"} <= set(e)
        assert e["status"] in {"holds", "convention", "wrong"}


def test_derive_is_byte_identical(tmp_path: Path) -> None:
    assert main(["derive", "--out", str(tmp_path / "a")]) == 0
    assert main(["derive", "--out", str(tmp_path / "b")]) == 0
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == [".srcdob-output", "derivation.json", "derivation.md", "derivation.tex"]
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    data = json.loads((tmp_path / "a" / "derivation.json").read_text())
    assert {e["name"] for e in data["expressions"]} >= {"P_MM", "P_SRCn", "alpha"}
    assert round(data["study"]["f_r_Hz"], 1) == 67.0


@pytest.mark.parametrize(
    ("toml", "fragment"),
    [
        ("[plant]\nJ_M=-1\nB_M=0\nJ_L=1\nB_L=0\nK=1\nn=1\n", "plant.J_M = -1: must be > 0"),
        ('name = "x"\n[plant]\nJ_M=1\nB_M=0\nJ_L=1\nB_L=0\nK=1\nn=1\nJl=2\n', "did you mean 'J_L'"),
        ("[plant\n", "not valid TOML"),
    ],
    ids=["negative-inertia", "unknown-key", "bad-toml"],
)
def test_bad_config_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], toml: str, fragment: str
) -> None:
    config = tmp_path / "study.toml"
    config.write_text(toml)
    out = tmp_path / "out"
    assert main(["derive", "--config", str(config), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert fragment in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
    assert not out.exists()


def test_unknown_command_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["frobnicate"]) == 2
    assert "invalid choice" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "command"), [(["tune", "--quiet"], "tune"), (["verify", "-x"], "verify")]
)
def test_an_unknown_option_is_named_by_its_command(
    argv: list[str], command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)] if command == "tune" else argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0] == f"srcdob {command}: error: unrecognized arguments: {argv[1]}"
    assert not out.exists()


def test_derive_exits_1_when_a_check_fails(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from test_checks import _wrong_parameters

    from srcdob.symbolic import checks

    monkeypatch.setattr(checks, "design_parameters", _wrong_parameters)
    assert main(["derive", "--out", str(tmp_path / "d")]) == 1
    assert (tmp_path / "d" / "derivation.md").exists()  # written: it records the failure
    assert "a check failed" in capsys.readouterr().err


def test_run_study_goes_on_after_a_failed_stage(monkeypatch: pytest.MonkeyPatch) -> None:
    """A CheckFailed in one stage (e.g. an infeasible tuning) is recorded, exit code 1, and
    the stages that need its result are skipped, not the whole job."""
    from types import SimpleNamespace

    from srcdob import pipeline
    from srcdob.errors import CheckFailed
    from srcdob.params import default_study

    calls: list[str] = []
    made: dict[str, object] = {}

    def fake(name: str, fail: bool = False) -> object:
        def stage(*args: object, **kwargs: object) -> object:
            calls.append(name)
            if fail:
                raise CheckFailed("infeasible")
            made[name] = SimpleNamespace(name=name, checks=(), unstable=False)
            return made[name]

        return stage

    from srcdob.pipeline import run as stages  # where run_study looks the stages up

    for name in ("verify", "derive", "analyse", "simulate"):
        monkeypatch.setattr(stages, f"{name}_study", fake(name))
    monkeypatch.setattr(stages, "tune_study", fake("tune", fail=True))
    monkeypatch.setattr(stages, "certify_table", fake("certify"))
    monkeypatch.setattr(stages, "compare_tuned", fake("compare"))
    started: list[str] = []
    finished: list[tuple[str, object]] = []
    results = pipeline.run_study(
        default_study(),
        started=started.append,
        finished=lambda stage, result: finished.append((stage, result)),
    )
    assert calls == ["verify", "derive", "analyse", "simulate", "tune", "compare"]
    assert started == list(pipeline.STAGES)
    assert [stage for stage, _ in finished] == list(pipeline.STAGES)
    assert isinstance(dict(finished)["tune"], CheckFailed)
    assert dict(finished)["certify"] is None  # nothing to certify
    assert results.analysis is not None
    assert results.analysis is made["analyse"]
    assert results.tuning is None
    assert dict(results.failures) == {"tune": "infeasible"}
    assert results.exit_code == 1


def test_run_reports_a_failed_stage_and_skips_certify(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from srcdob import pipeline
    from srcdob.errors import CheckFailed

    def infeasible(*args: object, **kwargs: object) -> object:
        raise CheckFailed("infeasible")

    monkeypatch.setattr(pipeline.run, "tune_study", infeasible)
    skips = [a for stage in ("verify", "derive", "analyse", "simulate") for a in ("--skip", stage)]
    assert main(["run", "--out", str(tmp_path), *skips]) == 1
    captured = capsys.readouterr()
    assert "srcdob tune: infeasible" in captured.err
    assert "certify: skipped" in captured.out
    assert not any(tmp_path.iterdir())  # nothing was written by the skipped or failed stages


def test_run_checks_the_tuning_settings_first(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A bad [tuning] table stops the run before the first stage writes anything."""
    study = tmp_path / "study.toml"
    knee = (Path(__file__).parents[1] / "srcdob" / "data" / "knee.toml").read_text("utf-8")
    study.write_text(knee + "\n[tuning]\nmax_Ms = -1\n", encoding="utf-8")
    out = tmp_path / "out"
    assert main(["run", "--config", str(study), "--out", str(out)]) == 2
    assert "max_Ms" in capsys.readouterr().err
    assert not out.exists()


def test_derivation_tex_is_ascii_and_compiles(tmp_path: Path) -> None:
    """The LaTeX artifact is plain ASCII (Unicode of the notes transliterated) and, where a
    pdflatex is installed, compiles without errors."""
    import shutil
    import subprocess

    assert main(["derive", "--out", str(tmp_path)]) == 0
    tex = (tmp_path / "derivation.tex").read_text(encoding="utf-8")
    assert tex.isascii()
    assert r"\ensuremath{\hat{d}}" in tex
    if shutil.which("pdflatex") is None:
        pytest.skip("pdflatex not installed: the ASCII check above still ran")
    result = subprocess.run(
        ["pdflatex", "-interaction=nonstopmode", "-halt-on-error", "derivation.tex"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stdout[-2000:]
    assert (tmp_path / "derivation.pdf").stat().st_size > 10_000


def test_ctrl_c_is_one_line_and_exit_130(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from srcdob import pipeline

    def interrupted(*args: object, **kwargs: object) -> object:
        raise KeyboardInterrupt

    out = tmp_path / "out"
    assert main(["derive", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    monkeypatch.setattr(pipeline, "derive_study", interrupted)
    assert main(["derive", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "interrupted" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_os_error_names_the_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from srcdob import pipeline

    def refused(*args: object, **kwargs: object) -> object:
        raise PermissionError(13, "Permission denied", "/some/where")

    monkeypatch.setattr(pipeline, "derive_study", refused)
    assert main(["derive", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == "srcdob derive: error: /some/where: Permission denied\n"
    assert not (tmp_path / "out").exists()
