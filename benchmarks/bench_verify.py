"""Benchmark: ``srcdob verify`` from a cold interpreter (target: median ≤ 5 s on 2 cores).

Run: ``python benchmarks/bench_verify.py [--runs 7]``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=7)
    args = parser.parse_args()
    times = []
    for _ in range(args.runs):
        start = time.perf_counter()
        result = subprocess.run(
            [sys.executable, "-m", "srcdob.cli", "verify"], capture_output=True, check=False
        )
        times.append(time.perf_counter() - start)
        if result.returncode != 0:
            raise SystemExit(f"verify failed with exit code {result.returncode}")
    print(
        f"srcdob verify, cold interpreter, {args.runs} runs: "
        f"median {statistics.median(times):.2f} s "
        f"(min {min(times):.2f} s, max {max(times):.2f} s)"
    )


if __name__ == "__main__":
    main()
