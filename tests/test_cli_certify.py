"""``srcdob certify``: certificates of the paper's design and of a gains.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from srcdob.cli import main


def test_paper_design_continuous(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cert"
    assert main(["certify", "--loop", "continuous", "--fast", "--out", str(out)]) == 0
    assert "proven=yes" in capsys.readouterr().out
    data = json.loads((out / "certificates.json").read_text())
    (cert,) = data["certificates"]
    assert cert["method"] == "continuous"
    assert cert["proven"] is True
    assert cert["J_L_range"] == [0.05, 0.3]
    assert cert["intervals"] == [[0.05, 0.3]]
    assert "| paper src+srcdob" in (out / "certificates.md").read_text()


def test_unstable_design_exits_1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # J_L up to 10× nominal: the paper's SRC+SRCDOB is unstable somewhere in that range
    config = tmp_path / "wide.toml"
    config.write_text(
        'name = "wide"\n[plant]\nJ_M = 4e-5\nB_M = 1e-5\nJ_L = 0.1\nB_L = 10.0\nK = 1.05\nn = 120\n'
        "[uncertainty]\nJ_L = [0.05, 3.0]\n"
    )
    code = main(["certify", "--config", str(config), "--loop", "continuous", "--fast"])
    out = capsys.readouterr().out
    assert code == 1
    assert "proven=no" in out


@pytest.mark.parametrize(
    ("content", "fragment"),
    [(None, "No such file"), ("{}", "not a gains.json")],
    ids=["missing", "not-gains"],
)
def test_bad_gains_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None, fragment: str
) -> None:
    path = tmp_path / "gains.json"
    if content is not None:
        path.write_text(content)
    out = tmp_path / "cert"
    assert main(["certify", "--gains", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert fragment in err
    assert not out.exists()


def _gains_file(tmp_path: Path) -> Path:
    from test_tables import _table

    from srcdob.optimise.tables import to_json

    path = tmp_path / "gains.json"
    path.write_text(to_json(_table("src+srcdob", bins=1)))
    return path


def test_gains_rows_are_certified_on_their_own_study(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gains = _gains_file(tmp_path)
    out = tmp_path / "cert"
    code = main(["certify", "--gains", str(gains), "--loop", "continuous", "--fast",
                 "--out", str(out)])  # fmt: skip
    assert code == 0
    data = json.loads((out / "certificates.json").read_text())
    table = json.loads(gains.read_text())
    assert [c["J_L_range"] for c in data["certificates"]] == [r["J_L_range"] for r in table["rows"]]
    assert all(c["design"].startswith("row ") for c in data["certificates"])
    capsys.readouterr()


def test_gains_from_another_study_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gains = _gains_file(tmp_path)
    config = tmp_path / "stiff.toml"
    config.write_text(
        'name = "stiff"\n[plant]\nJ_M = 4e-5\nB_M = 1e-5\nJ_L = 0.1\nB_L = 10.0\nK = 3.0\nn = 120\n'
        "[uncertainty]\nJ_L = [0.05, 0.3]\n"
    )
    assert main(["certify", "--config", str(config), "--gains", str(gains), "--fast"]) == 2
    assert "was tuned for another plant" in capsys.readouterr().err
