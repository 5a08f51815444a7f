"""What the two catalogues of hostile inputs (tests/test_catalogue.py,
tests/test_catalogue_hostile.py) share: the folder's contents before and after a case, and the
earlier run's output folder each case starts beside."""

from __future__ import annotations

from pathlib import Path

from srcdob.io import staged_output


def snapshot(root: Path) -> dict[str, bytes]:
    """Every file's bytes (and every folder) under ``root``, by relative path."""
    return {
        str(p.relative_to(root)): p.read_bytes() if p.is_file() else b"<dir>"
        for p in sorted(root.rglob("*"))
        if not p.is_symlink() and (p.is_file() or p.is_dir())
    }


def previous_results(d: Path) -> None:
    """An output folder of an earlier run (a file and the manifest srcdob leaves)."""
    with staged_output(d / "out") as stage:
        stage.write_text("summary.json", '{"earlier": true}\n')
