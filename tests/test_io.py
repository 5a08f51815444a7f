"""Staged, all-or-nothing output and deterministic JSON."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from srcdob.io import dumps_json, staged_output


def test_staged_output_writes_on_success(tmp_path: Path) -> None:
    with staged_output(tmp_path / "out") as stage:
        stage.write_text("a.txt", "x")
        stage.write_json("b.json", {"z": 1, "a": [np.float64(0.5)]})
    assert (tmp_path / "out" / "a.txt").read_text() == "x"
    assert (tmp_path / "out" / "b.json").read_text() == '{\n  "a": [\n    0.5\n  ],\n  "z": 1\n}\n'
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["a.txt", "b.json"]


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
