"""Matplotlib's own fonts first, so that a figure is drawn the same on every machine.

Matplotlib finds a font by family name in its font list (``fontManager.ttflist``), the fonts it
ships (``mpl-data/fonts/ttf``: DejaVu, STIX, Computer Modern) first and the system's after, and
takes the first of the best matches.  The list is read from a cache in the user's
``MPLCONFIGDIR``; a cache that misses the shipped fonts (written by another installation of the
same matplotlib version, for example) makes every figure take DejaVu Sans from the system, whose
glyphs differ from the shipped one's, and the glyphs mathtext takes from STIX fall back to DejaVu
with a ``findfont`` warning each.  :func:`shipped_fonts_first` puts the shipped fonts back in
front, adding those the list lacks; on a list that has them first already it changes nothing.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import matplotlib as mpl
from matplotlib import font_manager

__all__ = ["shipped_font_files", "shipped_fonts_first", "use_shipped_fonts"]

_LOCK = threading.Lock()
_DONE = threading.Event()


def shipped_font_files() -> list[Path]:
    """The TrueType fonts matplotlib ships, sorted by name."""
    return sorted(Path(mpl.get_data_path(), "fonts", "ttf").glob("*.ttf"))


def _real(path: str | Path) -> str:
    return os.path.realpath(path)


def shipped_fonts_first(manager: font_manager.FontManager) -> bool:
    """Put the fonts matplotlib ships in front of ``manager``'s font list (adding any it
    lacks), keeping the order of the rest; whether the list changed."""
    files = shipped_font_files()
    shipped = {_real(p) for p in files}
    known = {_real(entry.fname) for entry in manager.ttflist}
    missing = [path for path in files if _real(path) not in known]
    for path in missing:
        manager.addfont(str(path))
    mine = [_real(entry.fname) in shipped for entry in manager.ttflist]
    ours = [entry for entry, own in zip(manager.ttflist, mine, strict=True) if own]
    rest = [entry for entry, own in zip(manager.ttflist, mine, strict=True) if not own]
    if manager.ttflist == [*ours, *rest]:
        return bool(missing)
    manager.ttflist[:] = [*ours, *rest]
    cached = getattr(manager, "_findfont_cached", None)  # the lookups made from the old order
    if cached is not None:
        cached.cache_clear()
    return True


def use_shipped_fonts() -> None:
    """:func:`shipped_fonts_first` on matplotlib's font manager, once per process."""
    if _DONE.is_set():
        return
    with _LOCK:
        if not _DONE.is_set():
            shipped_fonts_first(font_manager.fontManager)
            _DONE.set()
