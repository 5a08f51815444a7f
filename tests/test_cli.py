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
    assert names == ["derivation.json", "derivation.md", "derivation.tex"]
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


def test_derive_exits_1_when_a_check_fails(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from test_checks import _wrong_parameters

    from srcdob.symbolic import checks

    monkeypatch.setattr(checks, "design_parameters", _wrong_parameters)
    assert main(["derive", "--out", str(tmp_path / "d")]) == 1
    assert (tmp_path / "d" / "derivation.md").exists()  # written: it records the failure
    assert "a check failed" in capsys.readouterr().err


def test_run_goes_on_after_a_failed_stage(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A CheckFailed in one stage (e.g. an infeasible tuning) gives exit 1 and the stages that
    need its output are skipped, not the whole job."""
    from types import SimpleNamespace

    from srcdob.commands import run as run_command
    from srcdob.errors import CheckFailed

    calls: list[str] = []

    class Stage:
        def __init__(self, name: str, fail: bool) -> None:
            self.name, self.fail = name, fail

        def add_arguments(self, parser: object) -> None:
            parser.add_argument("--out")  # type: ignore[attr-defined]
            parser.add_argument("--gains")  # type: ignore[attr-defined]
            parser.add_argument("--fast", action="store_true")  # type: ignore[attr-defined]
            parser.add_argument("--config")  # type: ignore[attr-defined]

        def run(self, args: object) -> int:
            calls.append(self.name)
            if self.fail:
                raise CheckFailed("infeasible")
            return 0

    modules = {name: Stage(name, fail=name == "tune") for name in run_command.STAGES}
    fake = SimpleNamespace(import_module=lambda path: modules[path.rsplit(".", 1)[1]])
    monkeypatch.setattr(run_command, "importlib", fake)
    assert main(["run", "--out", str(tmp_path)]) == 1
    assert calls == ["verify", "derive", "analyse", "simulate", "tune"]
    captured = capsys.readouterr()
    assert "srcdob tune: infeasible" in captured.err
    assert "certify: skipped" in captured.out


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
