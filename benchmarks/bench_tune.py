"""Benchmark: wall time of the default study's ``srcdob tune`` (median of 3) and the dense
brute-force grid over (omega_C, omega_Q) that reaches the same objective within 1 %."""

from __future__ import annotations

import itertools
import math
import statistics
import tempfile
import time

import numpy as np

from srcdob.cli import main
from srcdob.optimise.config import TuningSpec
from srcdob.optimise.objective import LoopModel
from srcdob.optimise.robustness import Box, samples_of
from srcdob.optimise.tune import _Problem, tune_range
from srcdob.params import default_study


def _tune_once() -> float:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        code = main(["tune", "--out", out])
        elapsed = time.perf_counter() - start
    if code != 0:
        raise SystemExit(f"srcdob tune failed with exit code {code}")
    return elapsed


def _brute_force(points: int) -> tuple[float, float]:
    """Best feasible surrogate objective on a points × points grid, and its wall time."""
    study = default_study()
    spec = TuningSpec.from_study(study)
    start = time.perf_counter()
    plants = samples_of(Box.from_study(study), spec.grid_points)
    model = LoopModel.build(spec.controller, study.plant, study.implementation, plants,
                            spec.horizon, spec.effective_motor_weight(study.plant.n))
    problem = _Problem(model, spec, spec.max_Ms, spec.min_disk_margin)
    best = math.inf
    grid = np.linspace(0, 1, points)
    for s in itertools.product(grid, grid):
        violation, _, t = problem.scan_point(s)
        if violation <= 0:
            best = min(best, math.exp(t))
    return best, time.perf_counter() - start


def main_bench() -> None:
    times = [_tune_once() for _ in range(3)]
    tune_time = statistics.median(times)
    print(f"srcdob tune (default study): median {tune_time:.2f} s of {[round(t, 2) for t in times]}")
    study = default_study()
    spec = TuningSpec.from_study(study)
    start = time.perf_counter()
    result = tune_range(study, spec)
    range_time = time.perf_counter() - start
    ctrl = result.evaluation.controller
    plants = samples_of(Box.from_study(study), spec.grid_points)
    model = LoopModel.build(spec.controller, study.plant, study.implementation, plants,
                            spec.horizon, spec.effective_motor_weight(study.plant.n))
    problem = _Problem(model, spec, spec.max_Ms, spec.min_disk_margin)
    s = (np.log([ctrl.omega_C, ctrl.omega_Q]) - problem.lo) / (problem.hi - problem.lo)
    tuned = math.exp(problem.scan_point(s)[2])
    print(f"robust design: omega_C = {ctrl.omega_C:.5g}, omega_Q = {ctrl.omega_Q:.5g} rad/s, "
          f"objective {tuned:.6g} (NLP, one range: {range_time:.2f} s)")
    for points in (11, 21, 41, 81):
        best, elapsed = _brute_force(points)
        gap = tuned / best - 1
        print(f"brute force {points}x{points}: best {best:.6g}, tuned - best = {100 * gap:+.3f} %, "
              f"{elapsed:.2f} s (ratio to one NLP range {elapsed / range_time:.1f})")
        if gap >= -0.01:
            print(f"  grid of {points}x{points} reaches the tuned objective within 1 %")
            break


if __name__ == "__main__":
    main_bench()
