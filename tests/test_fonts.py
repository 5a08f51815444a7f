"""Figures drawn with the fonts matplotlib ships, whatever the font list its cache holds."""

from __future__ import annotations

import copy
import logging
import os
import shutil
from pathlib import Path

import matplotlib as mpl
import pytest
from matplotlib import font_manager
from matplotlib.figure import Figure

from srcdob.reports.figures import figure_bytes
from srcdob.reports.fonts import shipped_font_files, shipped_fonts_first

SHIPPED = Path(mpl.get_data_path(), "fonts", "ttf")


def _is_shipped(path: str) -> bool:
    return Path(os.path.realpath(path)).parent == SHIPPED.resolve()


def _manager(entries: list[font_manager.FontEntry]) -> font_manager.FontManager:
    """A font manager like matplotlib's, with the font list ``entries`` (its own list)."""
    manager = copy.copy(font_manager.fontManager)
    manager.ttflist = list(entries)
    return manager


def test_the_shipped_fonts_are_found_first(tmp_path: Path) -> None:
    # a stale cache: no shipped font, and a DejaVu Sans elsewhere (as the system's)
    other = tmp_path / "system" / "DejaVuSans.ttf"
    other.parent.mkdir()
    shutil.copyfile(SHIPPED / "DejaVuSans.ttf", other)
    manager = _manager([])
    manager.addfont(str(other))
    assert manager.findfont("DejaVu Sans", fallback_to_default=False) == str(other)
    with pytest.raises(ValueError, match="STIXGeneral"):
        manager.findfont("STIXGeneral", fallback_to_default=False)

    assert shipped_fonts_first(manager)
    found = manager.findfont("DejaVu Sans", fallback_to_default=False)
    assert os.path.samefile(found, SHIPPED / "DejaVuSans.ttf")
    assert os.path.samefile(
        manager.findfont("STIXGeneral", fallback_to_default=False), SHIPPED / "STIXGeneral.ttf"
    )
    assert manager.ttflist[-1].fname == str(other)  # the rest kept, after the shipped ones
    names = {Path(entry.fname).name for entry in manager.ttflist if _is_shipped(entry.fname)}
    assert names == {p.name for p in SHIPPED.glob("*.ttf")}
    assert [p.name for p in shipped_font_files()] == sorted(p.name for p in SHIPPED.glob("*.ttf"))


def test_a_list_with_the_shipped_fonts_first_is_left_alone() -> None:
    manager = _manager([])
    assert shipped_fonts_first(manager)
    before = list(manager.ttflist)
    assert not shipped_fonts_first(manager)
    assert manager.ttflist == before


def test_shipped_fonts_behind_the_system_ones_move_in_front(tmp_path: Path) -> None:
    other = tmp_path / "DejaVuSans.ttf"
    shutil.copyfile(SHIPPED / "DejaVuSans.ttf", other)
    manager = _manager([])
    manager.addfont(str(other))
    manager.addfont(str(SHIPPED / "DejaVuSans.ttf"))  # known, but behind the other copy
    assert manager.findfont("DejaVu Sans", fallback_to_default=False) == str(other)
    assert shipped_fonts_first(manager)
    assert _is_shipped(manager.findfont("DejaVu Sans", fallback_to_default=False))
    shipped = [
        e for e in manager.ttflist if e.fname.endswith("DejaVuSans.ttf") and _is_shipped(e.fname)
    ]
    assert len(shipped) == 1  # moved, not added twice


def test_figures_are_drawn_with_the_shipped_fonts(caplog: pytest.LogCaptureFixture) -> None:
    fig = Figure(figsize=(2.0, 1.5))
    ax = fig.add_subplot()
    ax.set_title(r"$\theta_M \cdot \omega_C$ → J_L")
    with caplog.at_level(logging.WARNING, logger="matplotlib.font_manager"):
        figure_bytes(fig, "svg")
    assert not [r for r in caplog.records if "findfont" in r.getMessage()]
    assert _is_shipped(font_manager.findfont("DejaVu Sans"))
    assert _is_shipped(font_manager.findfont("STIXGeneral", fallback_to_default=False))
