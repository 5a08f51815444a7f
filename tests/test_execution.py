"""Local task execution (:mod:`srcdob.execution`): while the pool starts, the calling process
runs tasks itself (from the back of the queue), and every task still runs exactly once with
its outcome in the input's order."""

from __future__ import annotations

import os
import time
from typing import Any

import pytest

from srcdob import execution
from srcdob.execution import run_tasks


def pid_after_nap(payload: int) -> tuple[int, int]:
    """A task: its payload and the process that ran it, after 50 ms."""
    time.sleep(0.05)
    return payload, os.getpid()


_STARTING = execution._Starting


class _SlowStart(_STARTING):
    """A pool whose start takes 0.6 s longer (as a forkserver importing a sweep's modules)."""

    @staticmethod
    def _make(workers: int, context: Any) -> Any:
        time.sleep(0.6)
        return _STARTING._make(workers, context)


@pytest.fixture
def slow_start(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(execution, "_Starting", _SlowStart)


def _ran_here(outcomes: dict[str, execution.Outcome]) -> list[str]:
    return [key for key, o in outcomes.items() if o.value[1] == os.getpid()]


def test_the_caller_runs_tasks_from_the_back_while_the_pool_starts(slow_start: None) -> None:
    items = [(f"t{k}", k) for k in range(24)]
    outcomes = run_tasks(pid_after_nap, items, workers=2)
    assert list(outcomes) == [key for key, _ in items]
    assert [o.value[0] for o in outcomes.values()] == list(range(24))
    assert all(o.ok and o.runs == 1 and o.attempts == 0 for o in outcomes.values())
    here = _ran_here(outcomes)
    # 0.6 s of start-up at 50 ms a task: several ran here, the last ones of the list
    assert 3 <= len(here) < len(items)
    assert here == [key for key, _ in items[len(items) - len(here) :]]
    assert len({o.value[1] for o in outcomes.values()} - {os.getpid()}) >= 1  # and the pool


def test_a_quick_start_leaves_the_front_to_the_pool() -> None:
    items = [(f"t{k}", k) for k in range(40)]
    outcomes = run_tasks(pid_after_nap, items, workers=2)
    assert [o.value[0] for o in outcomes.values()] == list(range(40))
    here = _ran_here(outcomes)
    assert "t0" not in here  # the pool's first task
    assert here == [key for key, _ in items[len(items) - len(here) :]]
