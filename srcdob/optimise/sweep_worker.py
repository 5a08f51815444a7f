"""Imported once by the forkserver of :func:`srcdob.execution.run_tasks` (``preload``): the
modules of a sweep task, warmed by one tiny tuning of the built-in study (the first tuning of
a process builds casadi functions and caches, ~1 s), so that every local worker, and every
restart of the pool after a worker died, is forked warm.  Only the speed changes: a task's
result never depends on what ran before it in its process (tests/test_sweep.py)."""

from __future__ import annotations

from dataclasses import replace

from srcdob._threads import one_blas_thread
from srcdob.optimise import sweep, tune
from srcdob.params import load_study

__all__ = ["sweep", "tune"]


def _warm() -> None:
    from srcdob.optimise.config import TuningSpec

    study = replace(load_study(None), tuning={"multistart": 1, "grid_points": 2})
    try:
        with one_blas_thread():
            tune.tune_range(study, TuningSpec.from_study(study))
    except Exception:  # a warm-up only: the real tasks report their own errors
        return


_warm()
