"""The public face: ``srcdob`` re-exports the names a user needs, lazily."""

from __future__ import annotations

import subprocess
import sys

import pytest

import srcdob


def test_every_export_resolves_to_its_definition() -> None:
    import importlib

    assert sorted(srcdob.__all__) == sorted([*srcdob._EXPORTS, "__version__"])
    for name, module in srcdob._EXPORTS.items():
        value = getattr(srcdob, name)
        defined = getattr(importlib.import_module(module), srcdob._RENAMED.get(name, name))
        assert value is defined, name
        assert not isinstance(value, type(srcdob)), f"{name} is a module, not the export"


def test_import_is_light() -> None:
    """``import srcdob`` loads no heavy dependency (the CLI's verify stays fast)."""
    code = (
        "import sys, srcdob; heavy = [m for m in ('casadi', 'cvxpy', 'matplotlib', 'sympy', "
        "'scipy') if m in sys.modules]; print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'tune'"):
        _ = srcdob.tune  # type: ignore[attr-defined]


def test_one_version(capsys: pytest.CaptureFixture[str]) -> None:
    """The package metadata, ``srcdob.__version__`` and ``srcdob --version`` agree."""
    from importlib.metadata import version

    from srcdob.cli import main

    assert srcdob.__version__ == version("srcdob")
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"srcdob {srcdob.__version__}"
