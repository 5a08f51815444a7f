"""One path per file: every module of srcdob is reached under exactly one path.

The layers' code lives inside the package (``srcdob/symbolic``, ``srcdob/optimise``,
``srcdob/reports``); the top-level folders of those names hold only a README pointing there. A
symbolic link, a second copy or an importable top-level folder would give a module two paths (a
traceback saying one, git and ruff the other) and would break a checkout made without symlink
support; these tests fail when that comes back.
"""

from __future__ import annotations

import importlib.util
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYER_FOLDERS = ("symbolic", "optimise", "reports")


def _tracked() -> list[tuple[str, str]]:
    """(mode, path) of every file git tracks, or skip outside a git checkout."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-s"], cwd=ROOT, capture_output=True, text=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    rows = []
    for line in out.splitlines():
        meta, path = line.split("\t", 1)
        rows.append((meta.split()[0], path))
    return rows


def test_git_tracks_no_symbolic_link() -> None:
    links = [path for mode, path in _tracked() if mode == "120000"]
    assert links == [], f"symbolic links in the repository: {links}"


def test_no_symbolic_link_inside_the_package() -> None:
    links = [str(p.relative_to(ROOT)) for p in (ROOT / "srcdob").rglob("*") if p.is_symlink()]
    assert links == []


def test_python_code_lives_in_the_package_tests_and_benchmarks_only() -> None:
    stray = [
        path
        for _, path in _tracked()
        if path.endswith(".py") and path.split("/", 1)[0] not in ("srcdob", "tests", "benchmarks")
    ]
    assert stray == []


@pytest.mark.parametrize("folder", LAYER_FOLDERS)
def test_top_level_layer_folders_document_and_hold_no_code(folder: str) -> None:
    path = ROOT / folder
    assert (path / "README.md").is_file(), f"{folder}/README.md points to srcdob/{folder}/"
    assert f"srcdob/{folder}/" in (path / "README.md").read_text(encoding="utf-8")
    assert not path.is_symlink()
    assert sorted(p.name for p in path.iterdir()) == ["README.md"]


def test_every_module_resolves_to_its_one_file() -> None:
    """Import name → file is one-to-one, and the file's path is its real path."""
    seen: dict[Path, str] = {}
    for path in sorted((ROOT / "srcdob").rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        name = ".".join(rel.parts).removesuffix(".__init__")
        spec = importlib.util.find_spec(name)
        assert spec is not None, name
        assert spec.origin is not None, name
        origin = Path(spec.origin)
        assert origin == origin.resolve(), f"{name} is reached through a link: {origin}"
        assert origin == path.resolve(), f"{name} loads {origin}, not {path}"
        assert origin not in seen, f"{origin} is both {seen[origin]} and {name}"
        seen[origin] = name
    assert len(seen) >= 60


@pytest.mark.parametrize("folder", LAYER_FOLDERS)
def test_a_top_level_layer_is_not_a_second_import_path(folder: str) -> None:
    """``import symbolic`` from the checkout finds no module of srcdob's."""
    spec = importlib.util.find_spec(folder)
    if spec is None:
        return
    locations = list(spec.submodule_search_locations or [])
    modules = [p for loc in locations for p in Path(loc).glob("*.py")]
    assert modules == [], f"{folder} is importable with modules {modules}"
