"""The docstrings' examples run (sympy style: short runnable ``>>>`` examples)."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "srcdob.errors",
    "srcdob.params",
    "srcdob.symbolic.ratio",
    "srcdob.symbolic.model",
    "srcdob.symbolic.placement",
    "srcdob.optimise.config",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0
