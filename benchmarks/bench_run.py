"""Benchmark: ``srcdob run`` on the default study, old version against new, side by side.

Each run is a fresh interpreter (imports included) writing into its own temporary folder;
the variants alternate (interleaved repeats) and the report gives median, min, max and the
ratio of the medians.  Variants:

* ``old``: ``srcdob`` of the previous version (:mod:`_compare`: ``BASE_PYTHON`` names its
  interpreter, default ``/work/venv-base/bin/python``);
* ``new``: ``srcdob`` of this environment.

Wall time is what the user waits for; the CPU time of the run's processes is reported
too, as it is less sensitive to other jobs on a shared machine (but
counts parallel work in full).  Output trees are compared file by file (but for the report's
files, which hold the date and the ``--out`` folder): the runs of the new
variants with each other (and with ``--reference DIR``, e.g. the outputs of the version this
one must reproduce) — a difference fails the benchmark — and, for information, old with new.

Run: ``python benchmarks/bench_run.py [--repeats 5] [--reference DIR]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _compare import interpreters

# files that record when and with which --out the run was made (the report stage's)
_VARIABLE = ("report.html", "report.pdf", "report/report.json")


def _tree(root: Path) -> dict[str, bytes]:
    files = {p.relative_to(root).as_posix(): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    return {name: data for name, data in files.items() if name not in _VARIABLE}


def _differ(a: dict[str, bytes], b: dict[str, bytes]) -> list[str]:
    return sorted(name for name in a.keys() | b.keys() if a.get(name) != b.get(name))


def _load() -> str:
    one, five, _ = os.getloadavg()
    return f"load average {one:.2f} (1 min), {five:.2f} (5 min) on {os.cpu_count()} cores"


def _report(title: str, samples: dict[str, list[float]]) -> None:
    print(title)
    base = statistics.median(samples["old"]) if samples.get("old") else None
    for name, times in samples.items():
        median = statistics.median(times)
        ratio = f"   new/old {median / base:5.2f}" if base else ""
        print(
            f"  {name:<20} median {median:7.2f} s   min {min(times):7.2f}   "
            f"max {max(times):7.2f}   n={len(times)}{ratio}"
        )


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="interleaved rounds (default 5)")
    parser.add_argument("--reference", default=None, metavar="DIR", help="expected outputs")
    args = parser.parse_args()
    pythons = interpreters()
    commands = {
        label: [str(Path(python).with_name("srcdob")), "run"] for label, python in pythons.items()
    }
    trees: dict[str, dict[str, bytes]] = {}
    failures: list[str] = []
    reference = _tree(Path(args.reference)) if args.reference else None
    wall: dict[str, list[float]] = {label: [] for label in commands}
    cpu: dict[str, list[float]] = {label: [] for label in commands}

    def timed(label: str) -> None:
        with tempfile.TemporaryDirectory(prefix="bench_run_") as tmp:
            out = Path(tmp) / "results"
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            start = time.perf_counter()
            done = subprocess.run(
                [*commands[label], "--out", str(out)],
                capture_output=True,
                check=False,
                cwd=tmp,
                env={**os.environ, "MPLBACKEND": "Agg"},
            )
            wall[label].append(time.perf_counter() - start)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu[label].append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
            if done.returncode != 0:
                raise SystemExit(f"{label}: exit {done.returncode}\n{done.stderr.decode()[-3000:]}")
            tree = _tree(out)
        family = "old" if label == "old" else "new"
        first = trees.setdefault(family, tree)
        if bad := _differ(first, tree):
            failures.append(
                f"{label}: {len(bad)} files differ from the first {family} run: {bad[:4]}"
            )
        if family == "new" and reference is not None and (bad := _differ(reference, tree)):
            failures.append(f"{label}: {len(bad)} files differ from {args.reference}: {bad[:4]}")
        print(f"  {label}: {wall[label][-1]:.2f} s", file=sys.stderr)

    print(f"srcdob run (default study), {args.repeats} interleaved rounds; before: {_load()}")
    labels = list(commands)
    for k in range(args.repeats):
        for label in labels if k % 2 == 0 else labels[::-1]:
            timed(label)
    _report("wall time of `srcdob run --out DIR` (fresh interpreter each):", wall)
    _report("CPU time (user + system, the run's processes together):", cpu)
    print(f"after: {_load()}")
    if "old" in trees:
        bad = _differ(trees["old"], trees["new"])
        print(f"old vs new outputs: {len(bad)} files differ" + (f": {bad}" if bad else ""))
    print(
        "new outputs: "
        + (
            "; ".join(failures)
            if failures
            else "every run byte-identical"
            + (f", and identical to {args.reference}" if reference is not None else "")
        )
    )
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
