"""Benchmark: a 16-task design sweep with 1 and 2 local worker processes (speed-up; target
>= 1.7x on 2 cores), and the per-task overhead of the Dask path against local processes on
trivial tasks (target <= 50 ms), then a paper estimate of a 10,000-task sweep on 100 cores.

The sweep: the knee study with ``[tuning] multistart = 2, grid_points = 5`` over
``max_Ms = 1.2:2.0:4 x controller = src+srcdob,pid+dob x delay_samples = 1,2``.  Serial runs
in this process after one warm-up task (imports, casadi); the 2-worker time includes starting
the pool (forkserver, each worker importing casadi and srcdob).  The results of both must be
identical (every field but the wall times).

Run: ``python benchmarks/bench_sweep.py`` (``--trivial N``: the number of trivial tasks).

``--compare [--rounds 2]``: the 16-task sweep with 1 and 2 workers, the previous version
(``BASE_PYTHON``, :mod:`_compare`) against this one, interleaved in fresh processes, on an
idle machine and with one core kept busy by a spinning process (the issue-21 check: at least
1.7x on the idle machine, and 2 workers never slower than 1 with a core busy).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from dataclasses import replace

from srcdob.execution import echo, run_tasks
from srcdob.io import dumps_json
from srcdob.params import load_study
from srcdob.pipeline import SweepRow, sweep_study

_VARIABLE = ("seconds", "attempts")  # what differs between runs

GRID = ["max_Ms=1.2:2.0:4", "controller=src+srcdob,pid+dob", "delay_samples=1,2"]


def _results(rows: Sequence[SweepRow]) -> list[dict[str, object]]:
    return [
        {k: v for k, v in json.loads(dumps_json(r.record())).items() if k not in _VARIABLE}
        for r in rows
    ]


def _timed_sweeps() -> dict[str, float]:
    """The 16-task sweep with 1 then 2 workers in this process, after a warm-up task."""
    study = replace(load_study(None), tuning={"multistart": 2, "grid_points": 5})
    sweep_study(study, ["max_Ms=1.5"], workers=1)  # warm-up: imports, casadi
    out: dict[str, float] = {}
    rows = {}
    for workers in (1, 2):
        start = time.perf_counter()
        rows[workers] = sweep_study(study, GRID, workers=workers).rows
        out[f"workers_{workers}"] = time.perf_counter() - start
    assert _results(rows[1]) == _results(rows[2]), "results differ"
    return out


def _compare(rounds: int) -> None:
    import statistics
    import subprocess
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _compare import interleaved, interpreters

    print(f"versions: {interpreters()}")
    for busy in (False, True):
        spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy else None
        try:
            results = interleaved(__file__, rounds)
        finally:
            if spinner is not None:
                spinner.kill()
                spinner.wait()
        print("one core busy (a spinning process):" if busy else "idle machine:")
        for label, runs in results.items():
            one = statistics.median(r["workers_1"] for r in runs)
            two = statistics.median(r["workers_2"] for r in runs)
            print(
                f"  {label}: 1 worker {one:6.2f} s, 2 workers {two:6.2f} s, "
                f"speed-up {one / two:.2f}x (median of {len(runs)})"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--compare", action="store_true", help="old against new, idle and busy")
    parser.add_argument("--rounds", type=int, default=2, help="interleaved rounds (--compare)")
    parser.add_argument("--trivial", type=int, default=400, help="trivial tasks per path")
    parser.add_argument(
        "--max-Ms-points",
        type=int,
        default=4,
        help="points of the max_Ms axis (4: 16 tasks; 12: 48 tasks, to see the start-up amortised)",
    )
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(_timed_sweeps()))
        return
    if args.compare:
        _compare(args.rounds)
        return
    GRID[0] = f"max_Ms=1.2:2.0:{args.max_Ms_points}"
    study = load_study(None)
    study = replace(study, tuning={"multistart": 2, "grid_points": 5})
    sweep_study(study, ["max_Ms=1.5"], workers=1)  # warm-up: imports, casadi
    timings = {}
    results = {}
    for workers in (1, 2):
        start = time.perf_counter()
        sweep = sweep_study(study, GRID, workers=workers)
        timings[workers] = time.perf_counter() - start
        results[workers] = sweep
    assert _results(results[1].rows) == _results(results[2].rows), "results differ"
    task_seconds = [float(r.seconds or 0.0) for r in results[1].rows]
    mean_task = sum(task_seconds) / len(task_seconds)
    feasible = sum(r.status == "feasible" for r in results[1].rows)
    count = len(results[1].rows)
    print(f"{count}-task sweep ({feasible} feasible): mean task {mean_task:.3f} s (serial)")
    print(f"  1 worker  (in process): {timings[1]:7.2f} s")
    print(f"  2 workers (processes):  {timings[2]:7.2f} s")
    print(f"  speed-up: {timings[1] / timings[2]:.2f}x (target >= 1.7x)")

    n = args.trivial
    items = [(f"t{k}", k) for k in range(n)]
    start = time.perf_counter()
    run_tasks(echo, items, workers=2)
    local = time.perf_counter() - start
    import distributed

    with distributed.LocalCluster(  # type: ignore[no-untyped-call]
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        run_tasks(echo, items[:10], scheduler=cluster.scheduler_address)  # connect, warm up
        start = time.perf_counter()
        run_tasks(echo, items, scheduler=cluster.scheduler_address)
        dask = time.perf_counter() - start
    print(f"{n} trivial tasks, 2 workers:")
    print(
        f"  local processes: {local:6.2f} s = {1e3 * local / n:6.2f} ms per task (pool start incl.)"
    )
    print(f"  dask LocalCluster: {dask:6.2f} s = {1e3 * dask / n:6.2f} ms per task (connect incl.)")
    overhead = (dask - local) / n
    print(
        f"  dask - local: {1e3 * overhead:+.2f} ms per task (target <= 50 ms); "
        f"ratio {dask / local:.2f}x"
    )
    per_task = mean_task + max(dask / n, 0.0) * 2  # 2 workers shared the scheduler's time
    tasks, cores = 10_000, 100
    estimate = tasks * mean_task / cores
    print(
        f"paper estimate, {tasks} tasks on {cores} cores at {mean_task:.3f} s per task: "
        f"{estimate:.0f} s of tuning ({estimate / 60:.1f} min) + scheduler "
        f"~{tasks * dask / n:.0f} s if it dispatches serially at the measured rate "
        f"(per task incl. overhead {per_task:.3f} s)"
    )


if __name__ == "__main__":
    main()
