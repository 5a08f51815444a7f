"""Benchmark: certify the default study's J_L range (knee, [0.05, 0.3]) for SRC + SRCDOB.

For the paper's setting (ω_C = 50π, ω_Q = 1200π) and the conclusion's (ω_C = 100π) this runs
:func:`srcdob.optimise.certify.certify` on the continuous and on the digital loop (10 kHz, one
sample of delay) with the default options, prints the wall time (one run each; the solves are
deterministic) and what is proven: the verdict, the number of pieces and the certified
intervals. Run: ``.venv/bin/python benchmarks/bench_certify.py``.

``--compare``: the certify stage of ``srcdob run`` in-process, previous version against this
one (:mod:`_compare`; ``BASE_PYTHON`` names the previous version's interpreter): every row of
a gains.json (``--gains FILE``; default: written by ``srcdob tune`` of this version into a
temporary folder first), continuous and digital loop, ``--fast`` (no decay-rate bisection),
as ``srcdob run`` does; one timed pass per fresh interpreter after the imports, interleaved
``--rounds`` rounds, medians, extremes and the ratio; the certificates of old and new must be
identical (their JSON).  ``python benchmarks/bench_certify.py --compare``.
"""

from __future__ import annotations

import argparse
import inspect
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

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


def worker_stage(gains: str) -> None:
    """``--worker``: every row of ``gains`` certified as ``srcdob run`` does (``--fast``), in
    this interpreter, timed after the imports."""
    import importlib
    import json

    from srcdob.optimise.tables import from_json
    from srcdob.params import Study

    for module in ("cvxpy", "clarabel"):  # imported before the clock starts
        importlib.import_module(module)
    table = from_json(Path(gains).read_text(encoding="utf-8"))
    study = Study("bench", table.plant, dict(table.uncertainty), table.implementation)
    start, start_cpu = time.perf_counter(), time.process_time()
    # the previous version took the implementation as the third argument (None: continuous),
    # this one takes loop="continuous" | "digital"
    by_loop = "loop" in inspect.signature(certify).parameters
    certificates = [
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
    elapsed, cpu = time.perf_counter() - start, time.process_time() - start_cpu
    result = json.dumps(certificates, sort_keys=True)
    print(json.dumps({"seconds": elapsed, "cpu": cpu, "result": result}))


def compare(rounds: int, gains: str | None) -> int:
    """The certify stage of srcdob run, old against new (see the module docstring)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _compare import interleaved, summary

    with tempfile.TemporaryDirectory() as tmp:
        if gains is None:
            gains = str(Path(tmp) / "gains.json")
            subprocess.run(
                [sys.executable, "-m", "srcdob.cli", "tune", "--out", tmp],
                check=True,
                capture_output=True,
            )
        load = os.getloadavg()[0]
        results = interleaved(__file__, rounds, gains)
    print(
        f"certify stage of srcdob run (every row of {gains}, both loops, --fast), s; "
        f"{rounds} rounds per version (load average before {load:.2f})"
    )
    print(summary(results, "seconds"))
    print("CPU time of the process (BLAS threads included), s:")
    print(summary(results, "cpu"))
    for label, runs in results.items():
        every = [r["seconds"] for r in runs]
        print(f"  {label}: min {min(every):.3f}, max {max(every):.3f}")
    answers = {r["result"] for runs in results.values() for r in runs}
    print("certificates: " + ("identical" if len(answers) == 1 else "DIFFER"))
    return 0 if len(answers) == 1 else 1


if __name__ == "__main__":
    if "--worker" in sys.argv:
        worker_stage(sys.argv[sys.argv.index("--worker") + 1])
        raise SystemExit(0)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare", action="store_true", help="old vs new, the run's stage")
    parser.add_argument("--gains", default=None, metavar="FILE", help="gains.json to certify")
    parser.add_argument("--rounds", type=int, default=5, help="rounds per version (default 5)")
    options = parser.parse_args()
    if options.compare:
        raise SystemExit(compare(options.rounds, options.gains))
    main()
