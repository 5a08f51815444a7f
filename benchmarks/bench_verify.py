"""Benchmark: ``srcdob verify`` from a cold interpreter, previous version against this one
(target: median ≤ 5 s on 2 cores).

Run: ``python benchmarks/bench_verify.py [--rounds 5]``; the previous version's interpreter is
``BASE_PYTHON`` (default ``/work/venv-base/bin/python``, see ``_compare.py``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _compare import interleaved, summary


def worker() -> None:
    """One cold ``srcdob verify`` in a child process of this interpreter: its wall time."""
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "srcdob.cli", "verify"], capture_output=True, check=False
    )
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"verify failed with exit code {done.returncode}")
    print(json.dumps({"seconds": seconds}))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker()
        return
    results = interleaved(__file__, args.rounds)
    print(f"srcdob verify, cold interpreter, {args.rounds} rounds each, seconds:")
    print(summary(results, "seconds"))


if __name__ == "__main__":
    main()
