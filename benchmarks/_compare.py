"""Old-vs-new harness for the benchmarks: the same worker code timed in the previous version's
interpreter and in this one, interleaved, in fresh processes.

``BASE_PYTHON`` (environment) names the previous version's interpreter, default
``/work/venv-base/bin/python``; without it only this version runs.  Each worker prints one JSON
object on its last line of output.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

DEFAULT_BASE = "/work/venv-base/bin/python"


def interpreters() -> dict[str, str]:
    """``{"old": base python, "new": this python}`` (``old`` only if it exists)."""
    base = os.environ.get("BASE_PYTHON", DEFAULT_BASE)
    out = {"new": sys.executable}
    # venv interpreters are symlinks to the same binary: compare the venvs, not the binaries
    if Path(base).exists() and Path(base).parent.parent != Path(sys.executable).parent.parent:
        out = {"old": base, **out}
    return out


def run_worker(python: str, script: str, *args: str) -> dict[str, Any]:
    """Run ``script --worker args`` with ``python`` from a neutral directory (so that the
    installed srcdob of that interpreter is imported, not this checkout's)."""
    done = subprocess.run(
        [python, str(Path(script).resolve()), "--worker", *args],
        capture_output=True,
        text=True,
        check=False,
        cwd="/",
    )
    if done.returncode != 0:
        raise SystemExit(f"worker failed under {python}:\n{done.stderr}")
    result: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return result


def interleaved(script: str, rounds: int, *args: str) -> dict[str, list[dict[str, Any]]]:
    """``rounds`` runs per version, alternating old/new (and which goes first)."""
    pythons = interpreters()
    results: dict[str, list[dict[str, Any]]] = {label: [] for label in pythons}
    labels = list(pythons)
    for r in range(rounds):
        for label in labels if r % 2 == 0 else labels[::-1]:
            results[label].append(run_worker(pythons[label], script, *args))
    return results


def summary(results: dict[str, list[dict[str, Any]]], key: str, unit: float = 1.0) -> str:
    """One line per version: median over rounds of ``key`` (seconds, scaled by ``unit``),
    and the ratio old/new."""
    medians = {label: statistics.median(r[key] for r in runs) for label, runs in results.items()}
    lines = [
        f"  {label}: median {medians[label] * unit:.3f} (rounds: "
        + ", ".join(f"{r[key] * unit:.3f}" for r in runs)
        + ")"
        for label, runs in results.items()
    ]
    if "old" in medians:
        lines.append(f"  speed-up old/new: {medians['old'] / medians['new']:.2f}x")
    return "\n".join(lines)
