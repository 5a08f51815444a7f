"""Benchmark: ``robustness()`` of one design, previous version against this one.

The default study (knee, J_L over [0.5, 3] J_Ln, 9 grid points, worst cases refined), SRC+SRCDOB
designs with ω_Q = 600·2π and ω_C = 50π·(1 + 0.01 k) for 12 values of k, as the tuner evaluates
them: the grid plants' ZOH matrices are cached after a warm-up call on another design, the
refined plants are new for every design.  Each version runs in fresh interpreters, interleaved
(``ROUNDS`` rounds each; a round: the median time per design of the 12 designs); medians over
rounds and the ratio (:mod:`_compare`; ``BASE_PYTHON`` names the previous version's
interpreter).  Also printed: the largest difference between the versions' reported worst cases.

Run: ``.venv/bin/python benchmarks/bench_robustness.py``.
"""

from __future__ import annotations

import json
import math
import statistics
import sys
import time
from pathlib import Path

ROUNDS = 5


def worker() -> None:
    from srcdob.controllers import SRCDOB
    from srcdob.optimise.robustness import robustness
    from srcdob.params import default_study

    study = default_study()
    designs = [
        SRCDOB(study.plant, 50 * math.pi * (1 + 0.01 * k), 1200 * math.pi) for k in range(13)
    ]
    robustness(designs[0], study)
    times, worst = [], []
    for ctrl in designs[1:]:
        start = time.perf_counter()
        report = robustness(ctrl, study)
        times.append(time.perf_counter() - start)
        worst.append({k: [w.value, w.J_L] for k, w in report.worst.items()})
    print(json.dumps({"seconds": statistics.median(times), "worst": worst}))


def main() -> None:
    sys.path.insert(0, str(Path(__file__).parent))
    from _compare import interleaved, summary

    results = interleaved(__file__, ROUNDS)
    print(f"robustness() of one design, ms ({ROUNDS} rounds each, median of 12 designs per round):")
    print(summary(results, "seconds", unit=1e3))
    if "old" in results:
        old, new = results["old"][0]["worst"], results["new"][0]["worst"]
        value = max(
            abs(a[key][0] - b[key][0]) / abs(a[key][0])
            for a, b in zip(old, new, strict=True)
            for key in a
        )
        where = max(
            abs(a[key][1] - b[key][1]) / a[key][1]
            for a, b in zip(old, new, strict=True)
            for key in a
        )
        print(
            f"worst cases, old vs new: values differ by {value:.1e}, J_L by {where:.1e} (relative)"
        )


if __name__ == "__main__":
    worker() if "--worker" in sys.argv else main()
