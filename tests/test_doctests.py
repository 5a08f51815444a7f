"""Every module's docstring examples run (sympy style: short runnable ``>>>`` examples).

The modules are found by walking the package (``pkgutil.walk_packages``), so a new module is
covered without editing this file. Two guards keep the walk honest: it must see every ``.py``
file of the package directory (the mapped ``srcdob.symbolic``, ``srcdob.optimise`` and
``srcdob.reports`` included), and in each module every ``>>>`` line of the source must run as an
example (an example that doctest cannot find, e.g. in a comment or a plain string, fails here
rather than silently never running). A module without examples is fine.
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import os
import pkgutil
from pathlib import Path
from types import ModuleType

import pytest

import srcdob

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIR = Path(srcdob.__file__).parent
MIN_EXAMPLES = 25  # 29 in the package today: a floor, so that the examples cannot just vanish


def _import_failed(name: str) -> None:
    raise ImportError(f"{name} does not import, so its modules cannot be walked")


MODULES = [
    "srcdob",
    *sorted(
        info.name
        for info in pkgutil.walk_packages(srcdob.__path__, "srcdob.", onerror=_import_failed)
    ),
]


def _examples(module: ModuleType) -> list[doctest.DocTest]:
    return doctest.DocTestFinder().find(module)


def _prompt_lines(module: ModuleType) -> int:
    """The ``>>>`` lines of the module's source: each one starts an example."""
    return sum(line.lstrip().startswith(">>>") for line in inspect.getsource(module).splitlines())


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    report: list[str] = []
    failed = attempted = 0
    for test in _examples(module):
        result = runner.run(test, out=report.append)
        failed, attempted = failed + result.failed, attempted + result.attempted
    assert failed == 0, "".join(report)
    assert attempted == _prompt_lines(module), (
        f"{name}: {_prompt_lines(module)} '>>>' lines in the source, {attempted} examples ran"
    )


def test_walk_sees_every_module_of_the_package() -> None:
    """The walked names are exactly the package's ``.py`` files, the sub-packages of the layers
    among them."""
    on_disk = set()
    for folder, _, files in os.walk(PACKAGE_DIR):
        parts = Path(folder).relative_to(PACKAGE_DIR.parent).parts
        for file in files:
            if file.endswith(".py"):
                stem = file.removesuffix(".py")
                on_disk.add(".".join(parts if stem == "__init__" else (*parts, stem)))
    assert set(MODULES) == on_disk
    assert {"srcdob.symbolic", "srcdob.optimise", "srcdob.reports"} <= set(MODULES)


def test_the_package_has_a_substantial_number_of_examples() -> None:
    counts = {
        name: sum(len(test.examples) for test in _examples(importlib.import_module(name)))
        for name in MODULES
    }
    assert sum(counts.values()) >= MIN_EXAMPLES, counts
    # the modules whose examples were listed by hand before the walk keep theirs
    for name in (
        "srcdob.errors",
        "srcdob.params",
        "srcdob.symbolic.ratio",
        "srcdob.symbolic.model",
        "srcdob.symbolic.placement",
        "srcdob.optimise.config",
    ):
        assert counts[name] > 0, f"{name} lost its examples"
