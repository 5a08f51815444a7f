"""Staged, all-or-nothing output and deterministic JSON."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from srcdob.errors import InputError
from srcdob.io import MANIFEST, check_output_folder, dumps_json, staged_output


def test_staged_output_writes_on_success(tmp_path: Path) -> None:
    with staged_output(tmp_path / "out") as stage:
        stage.write_text("a.txt", "x")
        stage.write_json("b.json", {"z": 1, "a": [np.float64(0.5)]})
    assert (tmp_path / "out" / "a.txt").read_text() == "x"
    assert (tmp_path / "out" / "b.json").read_text() == '{\n  "a": [\n    0.5\n  ],\n  "z": 1\n}\n'
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [MANIFEST, "a.txt", "b.json"]
    assert (tmp_path / "out" / MANIFEST).read_text() == "a.txt\nb.json\n"


def test_staged_output_writes_nothing_on_error(tmp_path: Path) -> None:
    def fail() -> None:
        with staged_output(tmp_path / "out") as stage:
            stage.write_text("a.txt", "x")
            raise ValueError("boom")

    with pytest.raises(ValueError, match="boom"):
        fail()
    assert not (tmp_path / "out").exists()


def test_json_non_finite() -> None:
    assert dumps_json([math.inf, -math.inf, math.nan]) == '[\n  "inf",\n  "-inf",\n  "nan"\n]\n'


def _tree(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def test_rerun_replaces_the_whole_set(tmp_path: Path) -> None:
    """Files of an older run that the new one does not write are gone (no stale mix)."""
    out = tmp_path / "out"
    with staged_output(out) as stage:
        stage.write_text("old.svg", "1")
        stage.folder("sub").write_text("x.csv", "1")
    with staged_output(out) as stage:
        stage.write_text("new.png", "2")
        stage.folder("sub").write_text("y.csv", "2")
    assert _tree(out) == {
        MANIFEST: b"new.png\nsub/\n",
        "new.png": b"2",
        f"sub/{MANIFEST}": b"y.csv\n",
        "sub/y.csv": b"2",
    }
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no temporary folder left


def test_interrupt_during_commit_leaves_the_previous_results(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "out"
    with staged_output(out) as stage:
        stage.write_text("a.txt", "old")
    before = _tree(out)
    calls = []

    def interrupted(self: Path, data: bytes) -> int:
        calls.append(self)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return original(self, data)

    original = Path.write_bytes
    monkeypatch.setattr(Path, "write_bytes", interrupted)

    def rerun() -> None:
        with staged_output(out) as stage:
            stage.write_text("a.txt", "new")
            stage.write_text("b.txt", "new")

    with pytest.raises(KeyboardInterrupt):
        rerun()
    monkeypatch.undo()
    assert _tree(out) == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_files_follow_the_umask(tmp_path: Path) -> None:
    import os

    old = os.umask(0o027)
    try:
        with staged_output(tmp_path / "out") as stage:
            stage.folder("d").write_text("a.txt", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "out" / "d" / "a.txt").stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "out" / "d").stat().st_mode & 0o777 == 0o750
    assert (tmp_path / "out").stat().st_mode & 0o777 == 0o750


@pytest.mark.parametrize(
    ("make", "target", "problem"),
    [
        (lambda d: (d / "f").write_text("x"), "f", "is not a folder"),
        (lambda d: (d / "f").write_text("x"), "f/sub", "which is not a folder"),
        (
            lambda d: (d / "mine").mkdir() or (d / "mine" / "notes.txt").write_text("x"),
            "mine",
            "holds files srcdob did not write",
        ),
    ],
)
def test_output_folders_that_are_refused(
    tmp_path: Path, make: object, target: str, problem: str
) -> None:
    make(tmp_path)  # type: ignore[operator]
    before = _tree(tmp_path)
    with pytest.raises(InputError, match=problem) as err:
        check_output_folder(tmp_path / target)
    assert err.value.field == "out"  # the parameter; the command line names its --out
    assert _tree(tmp_path) == before


def test_empty_and_own_folders_are_accepted(tmp_path: Path) -> None:
    assert check_output_folder(tmp_path) == tmp_path  # empty
    with staged_output(tmp_path / "out") as stage:
        stage.write_text("a", "1")
    assert check_output_folder(tmp_path / "out") == tmp_path / "out"


@pytest.mark.parametrize(
    ("payload", "expected"),
    [
        (b"name = 'x'\n", "name = 'x'\n"),
        (b"\xef\xbb\xbfname = 'x'\n", "name = 'x'\n"),  # a byte-order mark is fine
    ],
)
def test_read_text_file_utf8(tmp_path: Path, payload: bytes, expected: str) -> None:
    from srcdob.io import read_text_file

    (tmp_path / "f").write_bytes(payload)
    assert read_text_file(tmp_path / "f", "--config", 100) == expected


@pytest.mark.parametrize(
    ("payload", "problem"),
    [
        (b"name = '\xe9'\n", "not UTF-8 text"),  # Latin-1
        (b"\xff\xfen\x00a\x00", "not UTF-8 text"),  # UTF-16
        (b"x" * 101, "larger than 100 bytes"),
    ],
)
def test_read_text_file_refuses(tmp_path: Path, payload: bytes, problem: str) -> None:
    from srcdob.io import read_text_file

    (tmp_path / "f").write_bytes(payload)
    with pytest.raises(InputError, match=problem) as err:
        read_text_file(tmp_path / "f", "--config", 100)
    assert err.value.field == "--config"


def test_hostile_study_files_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Deep nesting, a non-UTF-8 file, /dev/zero and a folder: one line each, exit 2."""
    from srcdob.cli import main

    deep = tmp_path / "deep.toml"
    deep.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n", encoding="utf-8")
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b"name = '\xe9'\n")
    for path, problem in (
        (deep, "nested too deeply"),
        (latin, "not UTF-8"),
        (Path("/dev/zero"), "larger than"),
        (tmp_path, "Is a directory"),
    ):
        assert main(["verify", "--config", str(path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1, err
        assert problem in err
        assert "--config" in err
