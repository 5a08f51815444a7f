"""What the command line shows of the library's progress callbacks (:mod:`srcdob.progress`).

One mechanism for every command, drawn with tqdm: on a terminal a bar (the stages of a run,
with the steps of the running stage, such as the tuner's solves, on a second bar; the tasks
of a sweep or the joints of a robot with the failures and the time left); elsewhere (a pipe, a
log file, CI) one line per stage or per tenth of the tasks; nothing with ``--quiet``. Progress
goes to stderr; what a command prints to stdout is written through :meth:`Display.echo`, so
that it never lands inside a bar.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any, Self, TextIO

from tqdm import tqdm

from srcdob.errors import CheckFailed
from srcdob.progress import Step

__all__ = ["Display", "StageDisplay", "TaskDisplay"]

_WIDTH = 100  # the bars' width on a terminal, in characters (tqdm's ncols)


class Display:
    """Where progress goes: ``stream`` (stderr), in one of three modes — ``"bar"`` (a
    terminal), ``"lines"`` (anything else) or ``"quiet"``."""

    def __init__(self, *, quiet: bool = False, stream: TextIO | None = None) -> None:
        self.stream = sys.stderr if stream is None else stream
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.mode = "quiet" if quiet else "bar" if tty else "lines"
        self._bars: list[tqdm[Any]] = []

    def _bar(self, **options: Any) -> tqdm[Any]:
        bar: tqdm[Any] = tqdm(file=self.stream, ncols=_WIDTH, dynamic_ncols=False, **options)
        self._bars.append(bar)
        return bar

    def line(self, text: str) -> None:
        """One line of progress (``"lines"`` mode only)."""
        if self.mode == "lines":
            self.stream.write(text + "\n")
            self.stream.flush()

    def echo(self, text: str, file: TextIO | None = None) -> None:
        """Print ``text`` (to stdout by default) without breaking a bar."""
        target = sys.stdout if file is None else file
        if self._bars:
            with tqdm.external_write_mode(file=self.stream):
                print(text, file=target, flush=True)
        else:
            print(text, file=target)

    def close(self) -> None:
        for bar in reversed(self._bars):
            bar.close()
        self._bars = []

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


class StageDisplay(Display):
    """The stages of a run (``stages`` of them, ``label`` as ``srcdob run``): a bar of the
    stages on a terminal, with the running stage's steps (:meth:`step`) on a bar below it;
    elsewhere ``label: [k/N] stage done in 1.2 s`` (or ``failed``) as each stage ends."""

    def __init__(
        self, stages: int, label: str, *, quiet: bool = False, stream: TextIO | None = None
    ) -> None:
        super().__init__(quiet=quiet, stream=stream)
        self.total, self.label, self.count = stages, label, 0
        self.start = time.perf_counter()
        self.stages: tqdm[Any] | None = None
        self.steps: tqdm[Any] | None = None
        if self.mode == "bar":
            self.stages = self._bar(total=stages, desc=label, unit="stage", position=0)

    def started(self, stage: str) -> None:
        self.count += 1
        self.start = time.perf_counter()
        if self.stages is not None:
            self.stages.set_description_str(f"{self.label}: {stage}")

    def finished(self, stage: str, result: Any = None) -> None:
        outcome = "failed" if isinstance(result, CheckFailed) else "done"
        seconds = time.perf_counter() - self.start
        if self.steps is not None:
            self.steps.close()
            self._bars.remove(self.steps)
            self.steps = None
        if self.stages is not None:
            self.stages.update(1)
        self.line(f"{self.label}: [{self.count}/{self.total}] {stage} {outcome} in {seconds:.1f} s")

    def step(self, step: Step) -> None:
        """A step inside the running stage (a bar on a terminal; nothing elsewhere)."""
        if self.mode != "bar":
            return
        if self.steps is None or self.steps.total != step.total:
            if self.steps is not None:
                self.steps.close()
                self._bars.remove(self.steps)
            self.steps = self._bar(total=step.total, desc=step.task, leave=False, position=1)
        self.steps.n = step.done
        self.steps.set_postfix_str(step.note[:30], refresh=False)
        self.steps.refresh()


class TaskDisplay(Display):
    """Progress across ``total`` tasks (``done`` of them already finished, e.g. resumed): on
    a terminal a bar with the count, the failures and the time left (tqdm's estimate);
    elsewhere one line per tenth of the tasks to run, with the same facts."""

    def __init__(
        self,
        total: int,
        label: str,
        *,
        done: int = 0,
        quiet: bool = False,
        stream: TextIO | None = None,
    ) -> None:
        super().__init__(quiet=quiet, stream=stream)
        self.total, self.label = max(total, 1), label
        self.done, self.skipped, self.failed = done, done, 0
        self.start = time.perf_counter()
        self.every = max(1, math.ceil((self.total - done) / 10))
        self.bar = (
            self._bar(total=self.total, initial=done, desc=label, unit="task")
            if self.mode == "bar"
            else None
        )

    def eta(self) -> float | None:
        ran = self.done - self.skipped
        if ran <= 0:
            return None
        return (time.perf_counter() - self.start) / ran * (self.total - self.done)

    def step(self, step: Step) -> None:
        self.done = min(self.done + 1, self.total)
        self.failed += not step.ok
        if self.bar is not None:
            if self.failed:
                self.bar.set_postfix_str(f"{self.failed} failed", refresh=False)
            self.bar.update(1)
            return
        if (self.done - self.skipped) % self.every == 0 or self.done == self.total:
            eta = self.eta()
            left = f" {eta:.0f} s left" if eta is not None and self.done < self.total else ""
            failed = f", {self.failed} failed" if self.failed else ""
            self.line(f"{self.label} {self.done}/{self.total}{failed}{left}")
