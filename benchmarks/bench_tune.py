"""Benchmark: wall time of the default study's ``srcdob tune`` (median of 3, as a user runs it)
and the optimality gap of the robust design in the EXACT objective against dense brute-force
grids over (omega_C, omega_Q), with their times.

The brute force is exact and exhaustive on its grid: every point (log-spaced inside
``omega_C_bounds x omega_Q_bounds``) gets the exact worst-case objective
(:func:`optimise.objective.exact_disturbance` over the same plant samples as the tuner); the
points are then checked in order of increasing objective with the full constraint check of the
tuner (:func:`optimise.tune.evaluate`: eigenvalues, refined worst-case margins, decay rate,
damping) until the first feasible one, which is the best feasible grid point.  A point whose
grid-frequency Ms or disk margin already breaks the limits is skipped without the full check
(the refined check can only find a worse value, so this never drops a feasible point).

Run: ``.venv/bin/python benchmarks/bench_tune.py``.

``--compare-cli``: ``srcdob tune`` on the default study as a user runs it (a fresh process,
imports included), previous version against this one, interleaved ``--rounds`` rounds; this
version also without the Pareto front (``pareto_points = 0`` in a study file that is otherwise
the default study), so that the front's cost is reported separately; medians and ratios.

``--compare``: one :func:`optimise.tune.tune_range` (default study, whole range, the classical
objective ``"disturbance"`` in both versions) in-process,
previous version against this one (:mod:`_compare`; ``BASE_PYTHON`` names the previous
version's interpreter): fresh interpreters, interleaved ``--rounds`` rounds, each a warm-up and
``--calls`` timed calls; medians, extremes and the ratio; the tuned gains and runs of old and
new must be identical (repr of the floats).  ``python benchmarks/bench_tune.py --compare``.
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace

import numpy as np

from srcdob.controllers import make_controller
from srcdob.optimise.config import TuningSpec, geometric_bins
from srcdob.optimise.objective import LoopModel, exact_disturbance
from srcdob.optimise.robustness import Box, samples_of
from srcdob.optimise.tune import evaluate, objective_value, tune_range
from srcdob.params import Study, default_study


def _tune_once() -> float:
    """Wall time of ``srcdob tune --out DIR`` in a fresh interpreter (imports included)."""
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "srcdob.cli", "tune", "--out", out],
            capture_output=True,
            text=True,
            check=False,
        )
        elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"srcdob tune failed ({done.returncode}): {done.stderr}")
    return elapsed


def _classical(study: Study) -> TuningSpec:
    """The study's spec with the classical objective, whose exact value the grids score."""
    return replace(TuningSpec.from_study(study), objective="disturbance")


def _brute_force(
    points: int, J_L_range: tuple[float, float] | None = None, nominal_J_L: float | None = None
) -> tuple[float, tuple[float, float], float, int]:
    """Best feasible exact objective on a points x points log grid, where it is, wall time and
    the number of full constraint checks (range and nominal as :func:`tune_range` takes)."""
    from srcdob.optimise.problem import Problem  # this version's module (the worker's is older)

    study = default_study()
    spec = _classical(study)
    impl = study.implementation
    nominal = study.plant if nominal_J_L is None else study.plant.with_values(J_L=nominal_J_L)
    start = time.perf_counter()
    plants = samples_of(Box.from_study(study, J_L_range), spec.grid_points)
    weight = spec.effective_motor_weight(study.plant.n)
    model = LoopModel.build(
        spec.controller,
        nominal,
        impl,
        plants,
        horizon=spec.horizon,
        motor_weight=weight,
        b_mn_zero=spec.b_mn_zero,
    )
    problem = Problem(model, spec, spec.max_Ms, spec.min_disk_margin)
    scored: list[tuple[float, tuple[float, float]]] = []
    for s in itertools.product(np.linspace(0, 1, points), repeat=2):
        violation, _, _ = problem.scan_point(s)
        if violation > 0:  # necessary condition (grid frequencies only)
            continue
        wC, wQ = problem.omega(s)
        ctrl = make_controller(spec.controller, nominal, wC, wQ, b_mn_zero=spec.b_mn_zero)
        worst = max(exact_disturbance(ctrl, p, impl, spec.horizon, weight)[0] for p in plants)
        scored.append((objective_value(spec, worst, wC, wQ), (wC, wQ)))
    scored.sort()
    checks = 0
    for value, (wC, wQ) in scored:
        checks += 1
        ctrl = make_controller(spec.controller, nominal, wC, wQ, b_mn_zero=spec.b_mn_zero)
        if evaluate(ctrl, study, spec, J_L_range).feasible:
            return value, (wC, wQ), time.perf_counter() - start, checks
    return math.inf, (math.nan, math.nan), time.perf_counter() - start, checks


def _cold() -> None:
    """Forget the loop models built so far (versions since issue 21 keep them per set of
    arguments): a timed ``tune_range`` then builds its model, as the first one for a range
    does, like for like with versions before."""
    import srcdob.optimise.tune as module

    kept = getattr(module, "_MODELS", None)
    if kept is not None:
        kept.clear()


def main_bench() -> None:
    load = os.getloadavg()
    times = [_tune_once() for _ in range(3)]
    tune_time = statistics.median(times)
    print(
        f"srcdob tune (default study): median {tune_time:.2f} s wall of "
        f"{[round(t, 2) for t in times]} (load average before: {load[0]:.2f})"
    )
    study = default_study()
    spec = _classical(study)  # the grids score the classical objective exactly
    print("optimality of the classical objective (objective = 'disturbance'):")
    tune_range(study, spec)  # warm: imports, compiled placement gains, cached ZOH plants
    _cold()
    start = time.perf_counter()
    result = tune_range(study, spec)
    range_time = time.perf_counter() - start
    ev = result.evaluation
    tuned = ev.objective
    print(
        f"robust design: omega_C = {ev.controller.omega_C:.6g}, omega_Q = "
        f"{ev.controller.omega_Q:.6g} rad/s, exact objective {tuned:.6g} (worst at J_L = "
        f"{ev.disturbance_J_L:.4g}); binding: {result.binding}; one tune_range "
        f"{range_time:.2f} s"
    )
    reached = None
    for points in (5, 7, 11, 21, 41):
        best, where, elapsed, checks = _brute_force(points)
        gap = tuned / best - 1
        print(
            f"brute force {points}x{points}: best feasible exact objective {best:.6g} at "
            f"omega_C = {where[0]:.5g}, omega_Q = {where[1]:.5g} ({checks} full checks); "
            f"tuned/best - 1 = {100 * gap:+.3f} %; {elapsed:.1f} s = "
            f"{elapsed / range_time:.1f} x one tune_range, "
            f"{elapsed / tune_time:.1f} x srcdob tune"
        )
        if reached is None and best <= tuned * 1.01:
            reached = (points, elapsed)
    if reached is not None:
        print(
            f"smallest grid within 1 % of the tuned objective: {reached[0]}x{reached[0]}, "
            f"{reached[1]:.1f} s ({reached[1] / range_time:.1f} x one tune_range)"
        )
    # the schedule's bins, each against a 21 x 21 exact brute force (local optima?)
    for lo, hi in geometric_bins(*study.range_of("J_L"), spec.bins):
        start = time.perf_counter()
        bin_result = tune_range(study, spec, (lo, hi), math.sqrt(lo * hi))
        bin_time = time.perf_counter() - start
        best, where, elapsed, _ = _brute_force(21, (lo, hi), math.sqrt(lo * hi))
        c = bin_result.evaluation.controller
        print(
            f"bin J_L in [{lo:.4g}, {hi:.4g}]: tuned omega_C = {c.omega_C:.5g}, omega_Q = "
            f"{c.omega_Q:.5g}, objective {bin_result.evaluation.objective:.6g} "
            f"({bin_time:.2f} s); 21x21 best {best:.6g} at ({where[0]:.5g}, {where[1]:.5g}) "
            f"({elapsed:.1f} s); "
            f"tuned/best - 1 = {100 * (bin_result.evaluation.objective / best - 1):+.3f} %"
        )


def worker_tune_range(calls: int) -> None:
    """``--worker``: one tune_range in this interpreter (after a warm-up), ``calls`` times."""
    import json

    study = default_study()
    # the classical objective in both versions (the previous one's default): like for like
    spec = replace(TuningSpec.from_study(study), objective="disturbance")
    tune_range(study, spec)  # warm: imports, compiled placement gains, cached ZOH plants
    times, cpu = [], []
    for _ in range(calls):
        _cold()
        start, start_cpu = time.perf_counter(), time.process_time()
        result = tune_range(study, spec)
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    c = result.evaluation.controller
    gains = repr((c.omega_C, c.omega_Q, result.runs))
    answer = {"seconds": statistics.median(times), "cpu": statistics.median(cpu)}
    print(json.dumps({**answer, "times": times, "result": gains}))


def worker_cli(variant: str) -> None:
    """``--worker cli VARIANT``: one ``srcdob tune`` in a fresh process of this interpreter;
    ``default``: the built-in study, ``no-front``: the same study with ``pareto_points = 0``."""
    import json

    with tempfile.TemporaryDirectory() as folder:
        command = [sys.executable, "-m", "srcdob.cli", "tune", "--out", f"{folder}/out"]
        if variant == "no-front":
            config = f"{folder}/knee.toml"
            from importlib import resources

            knee = resources.files("srcdob").joinpath("data/knee.toml").read_text("utf-8")
            with open(config, "w", encoding="utf-8") as f:  # the built-in study, without a front
                f.write(knee + "\n[tuning]\npareto_points = 0\n")
            command += ["--config", config]
        start = time.perf_counter()
        done = subprocess.run(command, capture_output=True, text=True, check=False)
        elapsed = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"srcdob tune failed ({done.returncode}): {done.stderr}")
    print(json.dumps({"seconds": elapsed}))


def compare_cli(rounds: int) -> int:
    """``srcdob tune`` old against new, and new without the front (module docstring)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from _compare import interpreters, run_worker

    load = os.getloadavg()[0]
    pythons = interpreters()
    runs: list[tuple[str, str, str]] = [(label, py, "default") for label, py in pythons.items()]
    runs.append(("new, no front", pythons["new"], "no-front"))
    times: dict[str, list[float]] = {label: [] for label, _, _ in runs}
    for r in range(rounds):
        for label, python, variant in runs if r % 2 == 0 else runs[::-1]:
            result = run_worker(python, __file__, "cli", variant)
            times[label].append(float(result["seconds"]))
    print(
        f"srcdob tune on the default study, wall s (fresh process, imports included); {rounds} "
        f"rounds, interleaved (load average before {load:.2f})"
    )
    medians = {label: statistics.median(v) for label, v in times.items()}
    for label, values in times.items():
        print(
            f"  {label:14s} median {medians[label]:7.2f}  min {min(values):7.2f}  "
            f"max {max(values):7.2f}"
        )
    if "old" in medians:
        print(
            f"  ratio new/old {medians['new'] / medians['old']:.2f}, "
            f"new without the front/old {medians['new, no front'] / medians['old']:.2f}"
        )
    front = medians["new"] - medians["new, no front"]
    print(f"  the Pareto front: {front:.2f} s of the new median ({front / medians['new']:.0%})")
    return 0


def compare(rounds: int, calls: int) -> int:
    """One tune_range in-process, old against new (see the module docstring)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from _compare import interleaved, summary

    load = os.getloadavg()[0]
    results = interleaved(__file__, rounds, str(calls))
    print(
        f"one tune_range (default study, whole J_L range), s; {rounds} rounds per version, "
        f"a round: median of {calls} calls after a warm-up (load average before {load:.2f})"
    )
    print(summary(results, "seconds"))
    print("CPU time of the process (BLAS threads included), s:")
    print(summary(results, "cpu"))
    for label, runs in results.items():
        every = [t for r in runs for t in r["times"]]
        print(f"  {label}: min {min(every):.3f}, max {max(every):.3f} over all calls")
    answers = {r["result"] for runs in results.values() for r in runs}
    print("tuned gains and runs: " + ("identical" if len(answers) == 1 else "DIFFER"))
    return 0 if len(answers) == 1 else 1


if __name__ == "__main__":
    if "--worker" in sys.argv:
        argument = sys.argv[sys.argv.index("--worker") + 1]
        if argument == "cli":
            worker_cli(sys.argv[sys.argv.index("--worker") + 2])
        else:
            worker_tune_range(int(argument))
        raise SystemExit(0)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare", action="store_true", help="old vs new, one tune_range")
    parser.add_argument(
        "--compare-cli", action="store_true", help="old vs new, srcdob tune on the default study"
    )
    parser.add_argument("--rounds", type=int, default=5, help="rounds per version (default 5)")
    parser.add_argument("--calls", type=int, default=3, help="timed calls per round")
    options = parser.parse_args()
    if options.compare_cli:
        raise SystemExit(compare_cli(options.rounds))
    if options.compare:
        raise SystemExit(compare(options.rounds, options.calls))
    main_bench()
