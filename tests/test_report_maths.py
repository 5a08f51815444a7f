"""The report's MathML as Chromium lays it out: accents (θ̇, θ̈, d̂) sit on their base.

Each accented symbol is printed by the report's own MathML printer, rendered alone and large in
headless Chromium, and its ink is split into horizontal bands: the accent must be a band of its
own (not touching the base), close above the base (not floating) and centred over it.
"""

from __future__ import annotations

import io
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from chromium_support import HEADLESS

from srcdob.reports.maths import to_mathml

CHROMIUM = shutil.which("chromium")

ACCENTED: dict[str, list[Any]] = {
    "theta-dot": ["acc", "dot", ["i", "θ"]],
    "theta-ddot": ["acc", "ddot", ["i", "θ"]],
    "d-hat": ["acc", "hat", ["i", "d"]],
    "theta-dot-sub": ["sub", ["acc", "dot", ["i", "θ"]], ["i", "M"]],
    "d-hat-sub": ["sub", ["acc", "hat", ["i", "d"]], ["i", "SRC"]],
}

BASES: dict[str, list[Any]] = {
    "theta-dot": ["i", "θ"],
    "theta-ddot": ["i", "θ"],
    "d-hat": ["i", "d"],
    "theta-dot-sub": ["i", "θ"],
    "d-hat-sub": ["i", "d"],
}


def _render(markup: str, out: Path) -> np.ndarray:
    """A screenshot of ``markup`` (MathML) at 120 px as a boolean ink mask."""
    from PIL import Image

    page = out / "page.html"
    page.write_text(
        '<!DOCTYPE html><html><head><meta charset="utf-8"><style>html, body { margin: 0; '
        "background: #fff; color: #000; } math { font-size: 120px; } div { padding: 40px; }"
        f"</style></head><body><div>{markup}</div></body></html>",
        encoding="utf-8",
    )
    shot = out / "shot.png"
    subprocess.run(
        [
            str(CHROMIUM),
            *HEADLESS,
            f"--user-data-dir={tempfile.mkdtemp(dir=out)}",
            f"--screenshot={shot}",
            "--window-size=500,400",
            page.as_uri(),
        ],
        check=True,
        capture_output=True,
        timeout=60,
    )
    image = Image.open(io.BytesIO(shot.read_bytes())).convert("L")
    return np.asarray(image) < 128


def _bands(ink: np.ndarray) -> list[tuple[int, int]]:
    """Runs of rows with ink, top to bottom, as (first, last) row indices."""
    rows = np.flatnonzero(ink.any(axis=1))
    bands: list[tuple[int, int]] = []
    for r in rows:
        if bands and r == bands[-1][1] + 1:
            bands[-1] = (bands[-1][0], int(r))
        else:
            bands.append((int(r), int(r)))
    return bands


def accent_layout(ink: np.ndarray, base: np.ndarray | None = None) -> dict[str, float]:
    """Where the accent (the topmost band of ink) sits relative to its base (the band below
    it): the gap between them and the base's height (px), and the accent's centre as a
    fraction of the base's width (0 = its left edge, 1 = its right edge). ``base``: the ink
    of the base glyph alone, drawn at the same place, for its width (a subscript beside it,
    and a glyph narrower at its top than below, such as a d, make the band's own columns no
    measure); without it, the columns inked in the band's upper third."""
    bands = _bands(ink)
    if len(bands) < 2:
        return {"bands": len(bands), "gap": 0.0, "height": 1.0, "centre": 0.5}
    (a0, a1), (b0, b1) = bands[0], bands[1]
    accent_cols = np.flatnonzero(ink[a0 : a1 + 1].any(axis=0))
    mid = b0 + (b1 - b0) // 3
    if base is not None:
        base_cols = np.flatnonzero(base.any(axis=0))
    else:  # a subscript sits lower, right
        base_cols = np.flatnonzero(ink[b0 : mid + 1].any(axis=0))
    centre = (accent_cols.min() + accent_cols.max()) / 2
    width = max(base_cols.max() - base_cols.min(), 1)
    return {
        "bands": len(bands),
        "gap": float(b0 - a1 - 1),
        "height": float(mid - b0 + 1) * 3,
        "centre": float((centre - base_cols.min()) / width),
    }


@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed")
@pytest.mark.parametrize("name", sorted(ACCENTED))
def test_accents_sit_on_their_base_in_chromium(name: str, tmp_path: Path) -> None:
    markup = to_mathml(ACCENTED[name])
    base = _render(to_mathml(BASES[name]), tmp_path)  # the base glyph alone, for its width
    layout = accent_layout(_render(markup, tmp_path), base)
    assert layout["bands"] >= 2, f"{name}: the accent touches its base ({markup})"
    assert layout["gap"] >= 1, layout
    assert layout["gap"] <= 0.35 * layout["height"], f"{name}: the accent floats: {layout}"
    assert 0.1 <= layout["centre"] <= 0.9, f"{name}: the accent is not over its base: {layout}"


def test_accent_layout_detects_a_collision_and_a_floating_mark() -> None:
    """The measure itself, on drawn masks: a dot touching its base is one band; a caret far
    above it floats; a dot beside the base is off-centre."""
    base = np.zeros((100, 60), dtype=bool)
    base[50:90, 10:50] = True  # the base glyph
    touching = base.copy()
    touching[44:51, 25:32] = True
    assert accent_layout(touching)["bands"] == 1
    floating = base.copy()
    floating[5:10, 25:32] = True
    layout = accent_layout(floating)
    assert layout["gap"] > 0.35 * layout["height"]
    beside = base.copy()
    beside[40:46, 52:58] = True
    assert accent_layout(beside)["centre"] > 0.9
    good = base.copy()
    good[40:46, 25:32] = True
    layout = accent_layout(good)
    assert layout["bands"] == 2
    assert 1 <= layout["gap"] <= 0.35 * layout["height"]
    assert 0.1 <= layout["centre"] <= 0.9
    # a d: only its stem reaches the top; the base drawn alone gives its whole width
    d = np.zeros((100, 60), dtype=bool)
    d[50:90, 10:40] = True  # the bowl
    d[20:90, 40:46] = True  # the stem, above the bowl
    hat = d.copy()
    hat[10:16, 22:30] = True  # centred over the bowl, as TeX and MathML place it
    assert accent_layout(hat)["centre"] < 0.1  # the upper third's columns: the stem alone
    assert 0.1 <= accent_layout(hat, d)["centre"] <= 0.9
    beside_d = d.copy()
    beside_d[10:16, 50:58] = True
    assert accent_layout(beside_d, d)["centre"] > 0.9
