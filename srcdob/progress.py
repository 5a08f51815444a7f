"""Progress of long library calls, reported through callbacks: the library is silent by default.

A function that takes a while (:func:`srcdob.pipeline.tune_study`, :func:`run_study`,
:func:`sweep_study`) accepts ``progress``, a callable that receives a :class:`Step` after each
unit of work; nothing is written anywhere unless the caller does so. The command line draws
the steps (:mod:`srcdob.commands.progress`); a notebook can pass ``print`` or its own widget.

>>> seen = []
>>> step = counted(seen.append, 2, "tune")
>>> step("start 1")
>>> step("start 2")
>>> [(s.done, s.total, s.note) for s in seen]
[(1, 2, 'start 1'), (2, 2, 'start 2')]
>>> counted(None, 5) is None
True
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["Progress", "Step", "counted"]


@dataclass(frozen=True)
class Step:
    """``done`` of ``total`` units of ``task`` finished (``total`` an estimate where the work
    adapts, e.g. the tuner's solves); ``ok`` is false for a unit that failed (a sweep task),
    ``note`` a few words on the unit."""

    done: int
    total: int
    task: str = ""
    note: str = ""
    ok: bool = True


Progress = Callable[[Step], None]


def counted(progress: Progress | None, total: int, task: str = "") -> Callable[[str], None] | None:
    """A step function for an inner loop: each call ``step(note)`` is one more unit of
    ``total`` (``done`` never passes ``total``), reported to ``progress``; ``None`` when there
    is nobody to report to, so that the loop can skip the call."""
    if progress is None:
        return None
    done = 0
    total = max(int(total), 1)

    def step(note: str = "") -> None:
        nonlocal done
        done = min(done + 1, total)
        progress(Step(done, total, task, note))

    return step
