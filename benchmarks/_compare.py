"""Shared by the old-vs-new benchmarks: interleaved repeats of the same job in two Python
environments (the previous version's venv and this one), medians, extremes and ratios.

The machine is shared and noisy, so the variants run alternately (old, new, old, new, ...)
rather than one block after the other, and the report gives the median, min and max of each
and the ratio of the medians.  The old environment is ``--old PYTHON`` (default: the
``SRCDOB_BENCH_OLD`` environment variable, else ``/work/venv-base/bin/python``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from collections.abc import Callable, Mapping
from pathlib import Path

__all__ = ["add_old_argument", "child_times", "interleave", "load", "report"]

DEFAULT_OLD = os.environ.get("SRCDOB_BENCH_OLD", "/work/venv-base/bin/python")


def add_old_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--old",
        default=DEFAULT_OLD,
        metavar="PYTHON",
        help=f"interpreter of the previous version (default: {DEFAULT_OLD})",
    )
    parser.add_argument("--repeats", type=int, default=5, help="interleaved repeats (default 5)")


def load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def child_times(
    python: str, code: str, env: dict[str, str] | None = None
) -> tuple[list[float], str]:
    """Run ``code`` in ``python`` (a fresh interpreter); its last line of output is a JSON
    object ``{"times": [seconds, ...], "result": "..."}`` (``result``: what the job computed,
    for checking that old and new agree)."""
    done = subprocess.run(
        [python, "-c", code],
        capture_output=True,
        text=True,
        check=False,
        env={**os.environ, "MPLBACKEND": "Agg", **(env or {})},
        cwd=Path(__file__).resolve().parent,
    )
    if done.returncode != 0:
        raise SystemExit(f"{python} failed ({done.returncode}):\n{done.stderr[-3000:]}")
    answer = json.loads(done.stdout.strip().splitlines()[-1])
    return [float(x) for x in answer["times"]], str(answer.get("result", ""))


def interleave(
    variants: Mapping[str, Callable[[], list[float]]], repeats: int
) -> dict[str, list[float]]:
    """``repeats`` rounds, each running every variant once in turn (the order alternates)."""
    samples: dict[str, list[float]] = {name: [] for name in variants}
    names = list(variants)
    for k in range(repeats):
        for name in names if k % 2 == 0 else names[::-1]:
            samples[name].extend(variants[name]())
            print(f"  round {k + 1}: {name} {samples[name][-1]:.3f} s", file=sys.stderr)
    return samples


def report(title: str, samples: dict[str, list[float]], baseline: str) -> None:
    """Median, min, max of each variant and its ratio to ``baseline`` (medians)."""
    base = statistics.median(samples[baseline])
    print(title)
    for name, times in samples.items():
        median = statistics.median(times)
        print(
            f"  {name:<22} median {median:8.3f} s   min {min(times):8.3f}   "
            f"max {max(times):8.3f}   n={len(times):<3} ratio {median / base:5.2f}"
        )
