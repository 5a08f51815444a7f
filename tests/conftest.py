"""Test configuration.

- The fast suite and the whole one: tests marked ``slow`` (a whole ``srcdob run`` each, process
  pools that are killed, Dask clusters, anything over ~5 s) are deselected unless ``--all`` is
  given, a ``-m`` expression chooses for itself (``-m slow``: only them) or the test is named by
  its node id (``tests/test_sweep.py::test_killed_worker_is_retried``). ``python -m pytest -q``
  is the fast suite, ``python -m pytest -q --all`` the whole one.
- Expensive results shared by the tests of a session: :func:`default_results`, the default
  study run once (``run_study(default_study())``, what ``srcdob run`` computes).
- A deterministic hypothesis profile for CI (``CI`` set in the environment), so that a clean run
  explores the same examples every time.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import TYPE_CHECKING

import pytest
from hypothesis import settings

# helper modules that several test files import: their asserts report as a test's do
pytest.register_assert_rewrite("codegen_support", "margins_pc_support")
if TYPE_CHECKING:
    from srcdob.pipeline import StudyResults

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


_DESELECTED = pytest.StashKey[int]()


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--all",
        action="store_true",
        default=False,
        help="run the whole suite, the tests marked slow too (by default they are deselected)",
    )


def _slow_deselected(config: pytest.Config) -> bool:
    """Slow tests are left out unless --all is given or -m chooses."""
    return not config.getoption("--all") and not config.getoption("markexpr")


def pytest_report_header(config: pytest.Config) -> str | None:
    if _slow_deselected(config):
        return "fast suite: tests marked slow are deselected (--all runs the whole suite)"
    return None


def _named(config: pytest.Config) -> list[str]:
    """The node ids given on the command line (``path::name``), relative to the rootdir."""
    ids = []
    for arg in config.args:
        path, sep, rest = arg.partition("::")
        if sep:
            where = Path(config.invocation_params.dir, path).resolve()
            with contextlib.suppress(ValueError):
                ids.append(f"{where.relative_to(config.rootpath).as_posix()}::{rest}")
    return ids


def _is_named(item: pytest.Item, ids: list[str]) -> bool:
    return any(item.nodeid == i or item.nodeid.startswith((f"{i}[", f"{i}::")) for i in ids)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if not _slow_deselected(config):
        return
    ids = _named(config)
    slow = [i for i in items if i.get_closest_marker("slow") is not None and not _is_named(i, ids)]
    if slow:
        config.hook.pytest_deselected(items=slow)
        left_out = set(slow)
        items[:] = [item for item in items if item not in left_out]
        config.stash[_DESELECTED] = len(slow)


def _start_early(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Start the fast suite's whole `srcdob run`s (the matrix studies selected, at most two)
    in their own processes now, so that they run on the second core while this process runs
    the other tests; ``tests/test_study_matrix.py`` waits for them. The whole suite (``--all``,
    ``-m``) runs its matrix two at a time as before: nine runs at once would starve the tests
    that time a signal."""
    import tempfile

    from matrix_studies import EARLY_RUNS, Run

    names = sorted(
        {
            str(item.callspec.params["name"])
            for item in items
            if isinstance(item, pytest.Function) and item.originalname == "test_matrix_study_runs"
        }
    )
    if not names or len(names) > 2:
        return
    root = Path(tempfile.mkdtemp(prefix="srcdob-matrix-"))
    config.stash[EARLY_RUNS] = [Run.start(name, root) for name in names]
    config.stash[_EARLY_ROOT] = root


_EARLY_ROOT = pytest.StashKey[Path]()


def pytest_collection_finish(session: pytest.Session) -> None:
    if _slow_deselected(session.config) and not session.config.option.collectonly:
        _start_early(session.config, session.items)


def pytest_sessionfinish(session: pytest.Session) -> None:
    """Stop an early run nobody waited for (the session stopped before the matrix tests) and
    remove their folder."""
    import shutil

    from matrix_studies import EARLY_RUNS

    for run in session.config.stash.get(EARLY_RUNS, []):
        if run.process.poll() is None:
            run.process.kill()
            run.process.wait()
    root = session.config.stash.get(_EARLY_ROOT, None)
    if root is not None:
        shutil.rmtree(root, ignore_errors=True)


def pytest_terminal_summary(
    terminalreporter: pytest.TerminalReporter, config: pytest.Config
) -> None:
    count = config.stash.get(_DESELECTED, 0)
    if count:
        terminalreporter.write_line(
            f"fast suite: {count} tests marked slow were deselected (--all runs the whole suite)"
        )


@pytest.fixture(scope="session")
def default_results() -> StudyResults:
    """Every stage of the pipeline on the default study (the knee of Table I), once per test
    session: what ``srcdob run`` computes. Result objects are immutable, so tests share them."""
    from srcdob.params import default_study
    from srcdob.pipeline import run_study

    return run_study(default_study())
