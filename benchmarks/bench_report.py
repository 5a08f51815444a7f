"""Benchmark: the report stage of ``srcdob run`` on the default study, beside the rest of the run.

Targets: the report's build (data, HTML and PDF) under a fifth of the rest of ``srcdob run``;
``report.html`` and ``report.pdf`` each under 5 MB.

Each repeat runs, interleaved, the previous version's ``srcdob run`` (``--base``, default
/work/venv-base: no report) and this version's, each in a fresh interpreter; this version's run
times its report step separately (``stage_study_report``), so that ``rest = total − report``.
Medians over the repeats; the base run shows what the rest of the run costs without the report.

Run: ``python benchmarks/bench_report.py [--repeats 3] [--base /work/venv-base]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# runs `srcdob run` in this interpreter with the report step timed
_CHILD = """
import json, sys, time
import srcdob.commands.run as run_command
from srcdob.cli import main

timed = {}
original = run_command.stage_study_report

def stage_study_report(*args, **kwargs):
    start = time.perf_counter()
    written = original(*args, **kwargs)
    timed["report"] = time.perf_counter() - start
    return written

run_command.stage_study_report = stage_study_report
start = time.perf_counter()
code = main(["run", "--out", sys.argv[1], "--quiet"])
timed["total"] = time.perf_counter() - start
timed["code"] = code
print(json.dumps(timed))
"""


def _new_run(out: Path) -> dict[str, float]:
    result = subprocess.run(
        [sys.executable, "-c", _CHILD, str(out)], capture_output=True, text=True, check=False
    )
    if result.returncode != 0:
        raise SystemExit(f"srcdob run failed:\n{result.stderr[-2000:]}")
    timed: dict[str, float] = json.loads(result.stdout.strip().splitlines()[-1])
    return timed


def _base_run(base: Path, out: Path) -> float:
    start = time.perf_counter()
    result = subprocess.run(
        [str(base / "bin" / "srcdob"), "run", "--out", str(out)],
        capture_output=True,
        check=False,
        env={**os.environ, "MPLBACKEND": "Agg"},
    )
    if result.returncode != 0:
        raise SystemExit(f"base srcdob run failed with exit code {result.returncode}")
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--base", type=Path, default=Path("/work/venv-base"))
    args = parser.parse_args()
    os.environ.setdefault("MPLBACKEND", "Agg")
    has_base = (args.base / "bin" / "srcdob").exists()
    reports, rests, totals, bases = [], [], [], []
    sizes: dict[str, int] = {}
    with tempfile.TemporaryDirectory(prefix="bench-report-") as tmp:
        for k in range(args.repeats):
            if has_base:
                bases.append(_base_run(args.base, Path(tmp) / f"base{k}"))
            out = Path(tmp) / f"new{k}"
            timed = _new_run(out)
            reports.append(timed["report"])
            totals.append(timed["total"])
            rests.append(timed["total"] - timed["report"])
            sizes = {name: (out / name).stat().st_size for name in ("report.html", "report.pdf")}
            print(
                f"repeat {k + 1}: report {timed['report']:.2f} s, rest {rests[-1]:.2f} s"
                + (f", base run {bases[-1]:.2f} s" if has_base else ""),
                flush=True,
            )
    report, rest = statistics.median(reports), statistics.median(rests)
    print(f"srcdob run on the default study, {args.repeats} repeats (medians):")
    print(f"  report stage (data + HTML + PDF): {report:.2f} s")
    print(f"  rest of srcdob run:               {rest:.2f} s")
    print(f"  ratio report / rest:              {report / rest:.3f} (target < 0.2)")
    print(f"  srcdob run total (this version):  {statistics.median(totals):.2f} s")
    if has_base:
        print(f"  srcdob run total (base, no report): {statistics.median(bases):.2f} s")
    for name, size in sizes.items():
        print(f"  {name}: {size / 1e6:.2f} MB (target < 5 MB)")


if __name__ == "__main__":
    main()
