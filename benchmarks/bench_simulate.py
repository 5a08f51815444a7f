"""Benchmark: a 2 s run at 10 kHz (20,000 steps) of the full digital loop (target ≤ 0.3 s).

Times :func:`srcdob.simulate.simulate` on the knee (true J_L = 2 J_Ln, the paper's SRC+SRCDOB
and PID+DOB) for the load-step scenario, both paths: the step-by-step difference equations
with a torque limit and encoder quantisation (the nonlinear path), and the linear closed-loop
path.  Prints the median CPU time (process_time: robust to other jobs on a shared machine) of 5
runs after one warm-up.  Run: ``python benchmarks/bench_simulate.py``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from dataclasses import replace
from functools import partial

from srcdob.controllers import paper_controllers
from srcdob.params import default_study
from srcdob.simulate import builtin_scenario, simulate

TARGET_S = 0.3
REPEATS = 5


def _median_time(run: Callable[[], object]) -> float:
    run()  # warm-up: imports, compiled gain functions, caches
    times = []
    for _ in range(REPEATS):
        start = time.process_time()
        run()
        times.append(time.process_time() - start)
    return statistics.median(times)


def main() -> int:
    study = default_study()
    nominal = study.plant
    true = nominal.with_values(J_L=2 * nominal.J_L)
    impl = study.implementation
    nonlinear = replace(
        impl, torque_limit=5.0, motor_encoder_counts=2**17, load_encoder_counts=2**19
    )
    scenario = builtin_scenario("load-step", impl.sample_time)  # 2 s, 20,001 samples
    ctrls = paper_controllers(nominal)
    worst = 0.0
    for name in ("src+srcdob", "pid+dob"):
        ctrl = ctrls[name]
        for path, variant in (
            ("step-by-step (saturation, quantisation)", nonlinear),
            ("linear closed loop", impl),
        ):
            median = _median_time(partial(simulate, ctrl, true, variant, scenario))
            worst = max(worst, median)
            print(f"{name:12} {path:42} {scenario.t.size:6d} samples  median {median:.3f} s")
    verdict = "OK" if worst <= TARGET_S else "TOO SLOW"
    print(f"worst median {worst:.3f} s (target <= {TARGET_S} s): {verdict}")
    return 0 if worst <= TARGET_S else 1


if __name__ == "__main__":
    raise SystemExit(main())
