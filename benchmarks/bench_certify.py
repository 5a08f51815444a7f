"""Benchmark: certify the default study's J_L range (knee, [0.05, 0.3]) for SRC + SRCDOB.

For the paper's setting (ω_C = 50π, ω_Q = 1200π) and the conclusion's (ω_C = 100π) this runs
:func:`srcdob.optimise.certify.certify` on the continuous and on the digital loop (10 kHz, one
sample of delay) with the default options, prints the wall time (one run each; the solves are
deterministic) and what is proven: the verdict, the number of pieces and the certified
intervals. Run: ``.venv/bin/python benchmarks/bench_certify.py``.

``--compare``: previous version against this one (:mod:`_compare`; ``BASE_PYTHON`` names the
previous version's interpreter), in fresh interpreters, timed after the imports, interleaved
``--rounds`` rounds, for two workloads:

* ``run``: the certify stage of ``srcdob run``: every row of a gains.json (``--gains FILE``;
  default: written by ``srcdob tune`` of this version into a temporary folder first), both
  loops, no decay-rate bisection (``--fast``);
* ``certify``: ``srcdob certify`` with its defaults: the paper's SRC+SRCDOB over the default
  study's range, both loops, 10 bisection steps of the decay rate.

Per workload and version: median wall and CPU time (the ratio old/new), the number of LMI
solves, and the time in cvxpy's ``get_problem_data`` (canonicalisation, or substituting the
parameters of a problem compiled before) and in its Clarabel call (setup and solve). Then the
certificates of old and new compared: identical JSON, or what differs (verdicts, proven
pieces, decay rates, statuses; the largest relative difference of a condition number).
``python benchmarks/bench_certify.py --compare [--rounds 5] [--only run|certify]``.
"""

from __future__ import annotations

import argparse
import inspect
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from srcdob.controllers import SRCDOB
from srcdob.optimise.certify import certify
from srcdob.params import default_study


def main() -> None:
    study = default_study()
    designs = {
        "paper (omega_C=50pi)": SRCDOB(study.plant, 50 * math.pi, 1200 * math.pi),
        "conclusion (omega_C=100pi)": SRCDOB(study.plant, 100 * math.pi, 1200 * math.pi),
    }
    for label, ctrl in designs.items():
        for loop in ("continuous", "digital"):
            start = time.perf_counter()
            cert = certify(ctrl, study, loop=loop)
            wall = time.perf_counter() - start
            proven = sum(p.proven for p in cert.pieces)
            print(
                f"{label:28s} {cert.method:10s} {wall:7.2f} s  proven={cert.proven}  "
                f"pieces={proven}/{len(cert.pieces)}  cond(P)<={cert.condition_number:.3g}"
            )
            print(f"    {cert.verdict}")
            print(f"    intervals: {[(round(a, 5), round(b, 5)) for a, b in cert.intervals]}")


def _timed_cvxpy() -> dict[str, float]:
    """Wrap cvxpy's ``Problem.get_problem_data`` and Clarabel's ``solve_via_data`` with
    counters (calls, seconds); both versions call them once per solve."""
    from cvxpy.problems.problem import Problem
    from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import CLARABEL

    counts = {"get_problem_data": 0.0, "solver": 0.0, "solves": 0.0}

    def timed(owner: Any, name: str, key: str, count: bool) -> None:
        original = getattr(owner, name)

        def wrapper(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                counts[key] += time.perf_counter() - start
                counts["solves"] += count

        setattr(owner, name, wrapper)

    timed(Problem, "get_problem_data", "get_problem_data", False)
    timed(CLARABEL, "solve_via_data", "solver", True)
    return counts


def _certify_run(gains: str) -> list[dict[str, Any]]:
    """Every row of ``gains`` certified as ``srcdob run`` does (``--fast``)."""
    from srcdob.optimise.tables import from_json
    from srcdob.params import Study

    table = from_json(Path(gains).read_text(encoding="utf-8"))
    study = Study("bench", table.plant, dict(table.uncertainty), table.implementation)
    # the previous version took the implementation as the third argument (None: continuous),
    # this one takes loop="continuous" | "digital"
    by_loop = "loop" in inspect.signature(certify).parameters
    return [
        (
            certify(
                table.controller_of(row),
                study,
                loop=loop,
                J_L_range=(row.J_L_range[0], row.J_L_range[1]),
                bisections=0,
            )
            if by_loop
            else certify(  # type: ignore[call-arg]
                table.controller_of(row),
                study,
                None if loop == "continuous" else study.implementation,  # type: ignore[arg-type]
                J_L_range=(row.J_L_range[0], row.J_L_range[1]),
                bisections=0,
            )
        ).as_dict()
        for row in table.rows
        for loop in ("continuous", "digital")
    ]


def _certify_defaults() -> list[dict[str, Any]]:
    """What ``srcdob certify`` computes with its defaults."""
    from srcdob.pipeline.certify import certify_design

    certificates: list[dict[str, Any]] = certify_design(default_study()).as_dict()["certificates"]
    return certificates


def worker_stage(stage: str, gains: str) -> None:
    """``--worker STAGE GAINS``: the workload ``stage`` in this interpreter, timed after the
    imports; one JSON line: wall and CPU seconds, the cvxpy counters, the certificates."""
    import importlib
    import json

    for module in ("cvxpy", "clarabel", "srcdob.optimise.certify", "srcdob.pipeline.certify"):
        importlib.import_module(module)  # imported before the clock starts
    counts = _timed_cvxpy()
    start, start_cpu = time.perf_counter(), time.process_time()
    certificates = _certify_run(gains) if stage == "run" else _certify_defaults()
    elapsed, cpu = time.perf_counter() - start, time.process_time() - start_cpu
    result = json.dumps(certificates, sort_keys=True)
    print(json.dumps({"seconds": elapsed, "cpu": cpu, **counts, "result": result}))


def _differences(old: list[dict[str, Any]], new: list[dict[str, Any]]) -> list[str]:
    """What differs between two lists of certificates (empty: nothing but, possibly, the
    condition numbers, reported on their own line)."""
    if len(old) != len(new):
        return [f"{len(old)} certificates against {len(new)}"]
    found: list[str] = []
    worst = 0.0
    for k, (a, b) in enumerate(zip(old, new, strict=True)):
        for key in ("verdict", "proven", "decay_rate", "status", "intervals", "grid_stable"):
            if a[key] != b[key]:
                found.append(f"certificate {k} ({a['method']}): {key} {a[key]!r} -> {b[key]!r}")
        if len(a["pieces"]) != len(b["pieces"]):
            found.append(f"certificate {k}: {len(a['pieces'])} pieces -> {len(b['pieces'])}")
            continue
        for j, (p, q) in enumerate(zip(a["pieces"], b["pieces"], strict=True)):
            for key in ("J_L_lo", "J_L_hi", "proven", "decay_rate", "status"):
                if p[key] != q[key]:
                    found.append(f"certificate {k} piece {j}: {key} {p[key]!r} -> {q[key]!r}")
            c, d = p["condition_number"], q["condition_number"]
            if (c is None) != (d is None):
                found.append(f"certificate {k} piece {j}: condition number {c} -> {d}")
            elif c is not None and d is not None and c != d:
                worst = max(worst, abs(c - d) / abs(c))
    if worst > 0:
        found.append(f"condition numbers (only): largest relative difference {worst:.2e}")
    return found


def compare(rounds: int, gains: str | None, stages: list[str]) -> int:
    """Old against new (see the module docstring)."""
    import json

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _compare import interleaved, summary

    identical = True
    with tempfile.TemporaryDirectory() as tmp:
        if gains is None and "run" in stages:
            gains = str(Path(tmp) / "gains.json")
            subprocess.run(
                [sys.executable, "-m", "srcdob.cli", "tune", "--out", tmp],
                check=True,
                capture_output=True,
            )
        for stage in stages:
            load = os.getloadavg()[0]
            results = interleaved(__file__, rounds, stage, gains or "-")
            what = (
                f"the certify stage of srcdob run (every row of {gains}, both loops, --fast)"
                if stage == "run"
                else "srcdob certify (the paper's SRC+SRCDOB, both loops, 10 bisection steps)"
            )
            print(f"== {stage}: {what}; {rounds} rounds per version (load before {load:.2f})")
            print("wall time, s:")
            print(summary(results, "seconds"))
            print("CPU time of the process (BLAS threads included), s:")
            print(summary(results, "cpu"))
            for label, runs in results.items():
                first = runs[0]
                print(
                    f"  {label}: {first['solves']:.0f} solves; median get_problem_data "
                    f"{statistics.median(r['get_problem_data'] for r in runs):.3f} s, "
                    f"Clarabel {statistics.median(r['solver'] for r in runs):.3f} s"
                )
            answers = {label: {r["result"] for r in runs} for label, runs in results.items()}
            for label, seen in answers.items():
                if len(seen) != 1:
                    print(f"  {label}: certificates DIFFER between rounds")
                    identical = False
            if "old" in answers:
                old, new = (json.loads(next(iter(answers[k]))) for k in ("old", "new"))
                found = _differences(old, new)
                print(
                    "certificates old vs new: "
                    + ("identical" if old == new else "differ: " + "; ".join(found))
                )
                identical = identical and all(f.startswith("condition numbers") for f in found)
    return 0 if identical else 1


if __name__ == "__main__":
    if "--worker" in sys.argv:
        where = sys.argv.index("--worker")
        worker_stage(sys.argv[where + 1], sys.argv[where + 2])
        raise SystemExit(0)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare", action="store_true", help="old vs new, the run's stage")
    parser.add_argument("--gains", default=None, metavar="FILE", help="gains.json to certify")
    parser.add_argument("--rounds", type=int, default=5, help="rounds per version (default 5)")
    parser.add_argument("--only", choices=("run", "certify"), help="one workload of --compare")
    options = parser.parse_args()
    if options.compare:
        chosen = [options.only] if options.only else ["run", "certify"]
        raise SystemExit(compare(options.rounds, options.gains, chosen))
    main()
