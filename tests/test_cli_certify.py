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


@pytest.fixture(scope="module")
def real_gains(tmp_path_factory: pytest.TempPathFactory) -> str:
    """A gains.json of `srcdob tune --no-schedule` on the default study (its text)."""
    out = tmp_path_factory.mktemp("tuned")
    assert main(["tune", "--no-schedule", "--out", str(out / "t")]) == 0
    return (out / "t" / "gains.json").read_text(encoding="utf-8")


def _gains_file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "gains.json"
    path.write_text(text, encoding="utf-8")
    return path


def test_gains_rows_are_certified_on_their_own_study(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], real_gains: str
) -> None:
    gains = _gains_file(tmp_path, real_gains)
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
    tmp_path: Path, capsys: pytest.CaptureFixture[str], real_gains: str
) -> None:
    gains = _gains_file(tmp_path, real_gains)
    config = tmp_path / "stiff.toml"
    config.write_text(
        'name = "stiff"\n[plant]\nJ_M = 4e-5\nB_M = 1e-5\nJ_L = 0.1\nB_L = 10.0\nK = 3.0\nn = 120\n'
        "[uncertainty]\nJ_L = [0.05, 0.3]\n"
    )
    assert main(["certify", "--config", str(config), "--gains", str(gains), "--fast"]) == 2
    assert "was tuned for another plant" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("tamper", "finding"),
    [
        (lambda r: r["difference_equations"]["C_FB"]["b"].__setitem__(0, 1.0), "block C_FB.b"),
        (lambda r: r["difference_equations"]["Q"]["a"].__setitem__(1, -0.5), "block Q.a"),
        (lambda r: r.__setitem__("worst_Ms", 1.01), "worst_Ms = 1.01, re-evaluated"),
        (lambda r: r.__setitem__("worst_phase_margin_deg", 89.0), "worst_phase_margin_deg"),
        (lambda r: r.__setitem__("stable", False), "stable = False is not what"),
    ],
    ids=["coefficients", "q-filter", "Ms-claim", "PM-claim", "stable-flag"],
)
def test_tampered_gains_are_caught(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    real_gains: str,
    tamper: object,
    finding: str,
) -> None:
    """certify --gains certifies what the file holds: coefficients that do not belong to the
    stored ω_C, ω_Q, and claims its own evaluation does not confirm, are exit 1 naming the row."""
    data = json.loads(real_gains)
    tamper(data["rows"][0])  # type: ignore[operator]
    gains = _gains_file(tmp_path, json.dumps(data))
    out = tmp_path / "cert"
    assert main(["certify", "--gains", str(gains), "--fast", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "row 0: " + finding in err
    assert not out.exists()
