"""Staged, all-or-nothing output and deterministic JSON."""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

from srcdob.errors import InputError
from srcdob.io import MANIFEST, check_output_folder, dumps_json, read_manifest, staged_output


def test_staged_output_writes_on_success(tmp_path: Path) -> None:
    with staged_output(tmp_path / "out") as stage:
        stage.write_text("a.txt", "x")
        stage.write_json("b.json", {"z": 1, "a": [np.float64(0.5)]})
    assert (tmp_path / "out" / "a.txt").read_text() == "x"
    assert (tmp_path / "out" / "b.json").read_text() == '{\n  "a": [\n    0.5\n  ],\n  "z": 1\n}\n'
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [MANIFEST, "a.txt", "b.json"]
    digests = {
        n: (hashlib.sha256((tmp_path / "out" / n).read_bytes()).hexdigest(),)
        for n in ("a.txt", "b.json")
    }
    assert read_manifest(tmp_path / "out") == digests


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


def _sha(payload: bytes) -> str:
    return hashlib.sha256(payload).hexdigest()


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
    files = _tree(out)
    assert sorted(files) == [MANIFEST, "new.png", f"sub/{MANIFEST}", "sub/y.csv"]
    assert (files["new.png"], files["sub/y.csv"]) == (b"2", b"2")
    assert read_manifest(out) == {"new.png": (_sha(b"2"),), "sub": None}
    assert read_manifest(out / "sub") == {"y.csv": (_sha(b"2"),)}
    # no staging folder left; the staging lock stays beside the output
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.srcdob-lock", "out"]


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
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.srcdob-lock", "out"]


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
            "holds what srcdob did not write",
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


# ---------------------------------------------------------------------------------------------
# never delete or replace what srcdob did not write (issue 16)


def _run_into(out: Path, text: str = "1") -> None:
    with staged_output(out) as stage:
        stage.write_text("a.txt", text)
        stage.folder("sub").write_text("b.csv", text)


@pytest.mark.parametrize(
    ("change", "named"),
    [
        (lambda out: (out / "my-notes.txt").write_text("mine"), "my-notes.txt"),
        (lambda out: (out / "sub" / "notes.md").write_text("mine"), "sub/notes.md"),
        (lambda out: (out / "a.txt").write_text("edited"), "a.txt (changed since"),
        (lambda out: (out / "extra").mkdir(), "extra"),
        (lambda out: (out / "link").symlink_to(out / "a.txt"), "link"),
        (lambda out: (out / MANIFEST).write_text("a.txt\nsub/\n"), "a.txt"),  # old format
    ],
    ids=["user-file", "user-file-in-subfolder", "edited-file", "user-folder", "link", "manifest"],
)
def test_a_rerun_refuses_a_folder_holding_what_srcdob_did_not_write(
    tmp_path: Path, change: object, named: str
) -> None:
    out = tmp_path / "out"
    _run_into(out)
    change(out)  # type: ignore[operator]
    before = _tree(tmp_path)
    with pytest.raises(InputError, match="did not write") as err:
        _run_into(out, "2")
    assert named in str(err.value)
    assert _tree(tmp_path) == before


def test_a_stray_manifest_does_not_make_a_folder_srcdobs(tmp_path: Path) -> None:
    home = tmp_path / "home"
    home.mkdir()
    (home / ".bashrc").write_text("alias ll='ls -l'\n")
    (home / "work.txt").write_text("mine\n")
    (home / MANIFEST).write_text("# srcdob output 2: whatever\n.bashrc\nwork.txt\n")
    before = _tree(tmp_path)
    with pytest.raises(InputError, match="did not write"):
        _run_into(home)
    assert _tree(tmp_path) == before
    # a manifest in the current format naming files whose content it does not hold
    (home / MANIFEST).write_text(
        "# srcdob output 2: the files srcdob wrote into this folder (sha256 name)\n"
        f"{'0' * 64} .bashrc\n{'0' * 64} work.txt\n"
    )
    before = _tree(tmp_path)
    with pytest.raises(InputError, match="changed since"):
        _run_into(home)
    assert _tree(tmp_path) == before


def test_output_through_a_symbolic_link_goes_where_it_points(tmp_path: Path) -> None:
    real = tmp_path / "real"
    _run_into(real)
    link = tmp_path / "link"
    link.symlink_to(real)
    _run_into(link, "2")
    assert link.is_symlink()
    assert (real / "a.txt").read_text() == "2"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".real.srcdob-lock", "link", "real"]


@pytest.mark.parametrize("kind", ["folder", "fifo", "device"])
def test_a_file_output_never_replaces_a_folder_a_fifo_or_a_device(
    tmp_path: Path, kind: str
) -> None:
    import os

    from srcdob.io import atomic_write_bytes

    if kind == "folder":
        target = tmp_path / "f"
        target.mkdir()
    elif kind == "fifo":
        target = tmp_path / "f"
        os.mkfifo(target)
    else:
        target = Path("/dev/null")
    with pytest.raises(InputError, match="writes a file only over a file"):
        atomic_write_bytes(target, b"x")
    if kind == "device":
        assert target.is_char_device()
    else:
        assert not target.is_file()


def test_the_swap_is_an_exchange_and_a_kill_after_it_leaves_the_new_set(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """At every instant --out is the old set or the new one: the new one is exchanged in
    atomically; killed before the old set is removed, the next run removes it."""
    import shutil

    from srcdob import io

    out = tmp_path / "out"
    _run_into(out)
    seen: list[bool] = []
    real_exchange = io._exchange

    def exchange(a: Path, b: Path) -> bool:
        done = real_exchange(a, b)
        seen.append(done)
        assert (b / "a.txt").read_text() == ("2" if done else "1")  # never missing
        return done

    def killed(path: object, **_: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(io, "_exchange", exchange)
    monkeypatch.setattr(shutil, "rmtree", killed)
    with pytest.raises(KeyboardInterrupt):
        _run_into(out, "2")
    monkeypatch.undo()
    if not seen or not seen[0]:
        pytest.skip("no atomic exchange on this system")
    assert (out / "a.txt").read_text() == "2"
    stale = [p for p in tmp_path.iterdir() if p.name not in ("out", ".out.srcdob-lock")]
    assert len(stale) == 1  # the old set, left by the kill
    _run_into(out, "3")  # the next run removes it
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.srcdob-lock", "out"]
    assert (out / "a.txt").read_text() == "3"


def test_staging_folders_are_removed_only_while_no_commit_stages(tmp_path: Path) -> None:
    import os

    from srcdob import io

    out = tmp_path / "out"
    held = io._lock_staging(out)  # a commit staging: nothing is removed meanwhile
    stale = tmp_path / ".out.srcdob-stale"
    mine = tmp_path / ".out.notes"  # not srcdob's
    for folder in (stale, mine):
        folder.mkdir()
        (folder / "x").write_text("x")
    try:
        other = io._lock_staging(out)
        os.close(other)
        assert stale.exists()
    finally:
        os.close(held)
    fd = io._lock_staging(out)  # nobody staging: the stale folder goes
    os.close(fd)
    assert not stale.exists()
    assert mine.exists()


_CONCURRENT = """
import sys
from pathlib import Path
from srcdob.io import staged_output
out, tag = Path(sys.argv[1]), sys.argv[2]
for k in range(int(sys.argv[3])):
    with staged_output(out) as stage:
        for i in range(20):
            stage.folder(f"d{i % 3}").write_text(f"f{i}.txt", f"{tag} {k}")
"""


def test_concurrent_runs_into_one_folder_the_later_wins_whole(tmp_path: Path) -> None:
    import subprocess
    import sys

    out = tmp_path / "out"
    runs = [
        subprocess.Popen([sys.executable, "-c", _CONCURRENT, str(out), tag, "15"])
        for tag in ("A", "B")
    ]
    assert [run.wait(timeout=120) for run in runs] == [0, 0]
    contents = {p.read_text() for p in out.rglob("f*.txt")}
    assert len(contents) == 1  # one run's set, whole
    assert len(list(out.rglob("f*.txt"))) == 20
    from srcdob.io import foreign_entries

    assert foreign_entries(out) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.srcdob-lock", "out"]


def test_csv_text_gives_twelve_significant_digits_of_every_value() -> None:
    import csv

    from srcdob.reports.outputs import csv_text

    rng = np.random.default_rng(7)
    a = rng.standard_normal(500) * 10.0 ** rng.integers(-300, 300, 500)
    b = rng.integers(-(10**6), 10**6, 500).astype(float)
    a[:6] = [math.nan, math.inf, -math.inf, -0.0, 5e-324, 1.7976931348623157e308]
    text = csv_text({"a [m]": a, "b": b})
    rows = list(csv.reader(text.splitlines()))
    assert rows[0] == ["a [m]", "b"]
    assert len(rows) == 501
    assert text.endswith("\n")
    assert [r[0] for r in rows[1:6]] == ["nan", "inf", "-inf", "-0", "4.94065645841e-324"]
    for (x, y), (sx, sy) in zip(zip(a, b, strict=True), rows[1:], strict=True):
        # an independent route to 12 significant digits (numpy's Dragon4, not %-formatting)
        for value, cell in ((x, sx), (y, sy)):
            if math.isfinite(value):
                expected = np.format_float_scientific(value, precision=11, unique=False)
                assert float(cell) == float(expected)
                assert len(cell.lstrip("-").replace(".", "").split("e")[0].lstrip("0")) <= 12
    # and byte for byte what one f-string per value wrote before
    pairs = zip(a.tolist(), b.tolist(), strict=True)
    lines = ["a [m],b"] + [f"{x:.12g},{y:.12g}" for x, y in pairs]
    assert text == "\n".join(lines) + "\n"
    assert int(rows[7][1]) == b[6]  # integers print without a decimal point
    assert csv_text({"t": np.zeros(0)}) == "t\n"


@pytest.mark.parametrize("exchange", [True, False], ids=["exchange", "two-renames"])
@pytest.mark.parametrize("arrives", ["srcdob", "foreign", "file"])
def test_what_arrives_between_the_look_and_the_rename(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, arrives: str, exchange: bool
) -> None:
    """Two first commits into one missing folder: both see no folder, and something arrives
    before this one's rename (which then fails: the folder is not empty). Another commit's
    set is replaced whole, as the later commit does (the race the concurrent-runs test met);
    anything else is left as it was, with exit 2 naming the field; nothing is left beside
    the folder either way; with the atomic exchange and without (two renames)."""
    from srcdob import io

    root = tmp_path / "out"
    if arrives == "srcdob":
        with staged_output(root) as stage:
            stage.write_text("theirs.txt", "theirs")
    elif arrives == "foreign":
        root.mkdir()
        (root / "thesis.tex").write_text("mine, not srcdob's", "utf-8")
    else:
        root.write_text("a file", "utf-8")
    with staged_output(tmp_path / "staged") as stage:
        stage.write_text("mine.txt", "mine")
    new = tmp_path / "staged"
    before = sorted(p.name for p in tmp_path.iterdir())
    real_exists = Path.exists
    looks: list[Path] = []

    def exists(self: Path, *args: object, **kwargs: object) -> bool:
        if self == root and not looks:  # the first look: before it arrived
            looks.append(self)
            return False
        return real_exists(self)

    monkeypatch.setattr(Path, "exists", exists)
    if not exchange:
        monkeypatch.setattr(io, "_exchange", lambda a, b: False)
    if arrives == "srcdob":
        io._swap(new, root)
        monkeypatch.undo()
        assert sorted(p.name for p in root.rglob("*.txt")) == ["mine.txt"]
        assert not new.exists()
        assert sorted(p.name for p in tmp_path.iterdir()) == [n for n in before if n != "staged"]
    else:
        with pytest.raises(InputError) as info:
            io._swap(new, root)
        monkeypatch.undo()
        assert info.value.field == "out"
        if arrives == "foreign":
            assert (root / "thesis.tex").read_text("utf-8") == "mine, not srcdob's"
        else:
            assert root.read_text("utf-8") == "a file"
        assert (new / "mine.txt").read_text("utf-8") == "mine"  # the commit removes its stage
        assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert looks == [root]
