"""Benchmark: certify the default study's J_L range (knee, [0.05, 0.3]) for SRC + SRCDOB.

For the paper's setting (ω_C = 50π, ω_Q = 1200π) and the conclusion's (ω_C = 100π) this runs
:func:`srcdob.optimise.certify.certify` on the continuous and on the digital loop (10 kHz, one
sample of delay) with the default options, prints the wall time (one run each; the solves are
deterministic) and what is proven: the verdict, the number of pieces and the certified
intervals. Run: ``.venv/bin/python benchmarks/bench_certify.py``.

``--compare``: the certify stage of ``srcdob run`` in-process, old version (``--old PYTHON``)
against new side by side: every row of a gains.json (``--gains FILE``; default: written by
``srcdob tune`` into a temporary folder first), continuous and digital loop, ``--fast`` (no
decay-rate bisection), as ``srcdob run`` does; one timed pass per fresh interpreter after the
imports, interleaved ``--repeats`` rounds, medians, extremes and the ratio; the certificates
of old and new must be identical (their JSON).
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from functools import partial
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
        for impl in (None, study.implementation):
            start = time.perf_counter()
            cert = certify(ctrl, study, impl)
            wall = time.perf_counter() - start
            proven = sum(p.proven for p in cert.pieces)
            print(
                f"{label:28s} {cert.method:10s} {wall:7.2f} s  proven={cert.proven}  "
                f"pieces={proven}/{len(cert.pieces)}  cond(P)<={cert.condition_number:.3g}"
            )
            print(f"    {cert.verdict}")
            print(f"    intervals: {[(round(a, 5), round(b, 5)) for a, b in cert.intervals]}")


_STAGE = """
import json, time
from pathlib import Path
import cvxpy, clarabel
from srcdob.optimise.certify import certify
from srcdob.optimise.tables import from_json
from srcdob.params import Study
table = from_json(Path(GAINS).read_text(encoding="utf-8"))
study = Study("bench", table.plant, dict(table.uncertainty), table.implementation)
start = time.perf_counter()
certificates = [
    certify(table.controller_of(row), study, impl, J_L_range=tuple(row.J_L_range), bisections=0)
    .as_dict()
    for row in table.rows
    for impl in (None, study.implementation)
]
elapsed = time.perf_counter() - start
print(json.dumps({"times": [elapsed], "result": json.dumps(certificates, sort_keys=True)}))
"""


def compare(old: str, repeats: int, gains: str | None) -> int:
    """The certify stage of srcdob run, old against new (see the module docstring)."""
    from _compare import child_times, interleave, load, report

    with tempfile.TemporaryDirectory() as tmp:
        if gains is None:
            gains = str(Path(tmp) / "gains.json")
            subprocess.run(
                [sys.executable, "-m", "srcdob.cli", "tune", "--out", tmp],
                check=True,
                capture_output=True,
            )
        code = _STAGE.replace("GAINS", repr(gains))
        results: dict[str, set[str]] = {"old": set(), "new": set()}

        def timed(label: str, python: str) -> list[float]:
            times, result = child_times(python, code)
            results[label].add(result)
            return times

        print(f"certify stage of srcdob run ({gains}, --fast), {repeats} rounds")
        print(f"before: {load()}")
        samples = interleave(
            {"old": partial(timed, "old", old), "new": partial(timed, "new", sys.executable)},
            repeats,
        )
    report("wall time of the certificates of every row, in-process after imports:", samples, "old")
    print(f"after: {load()}")
    same = len(results["old"] | results["new"]) == 1
    print("certificates: " + ("identical" if same else "DIFFER"))
    return 0 if same else 1


if __name__ == "__main__":
    from _compare import add_old_argument

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare", action="store_true", help="old vs new, the run's stage")
    parser.add_argument("--gains", default=None, metavar="FILE", help="gains.json to certify")
    add_old_argument(parser)
    options = parser.parse_args()
    if options.compare:
        raise SystemExit(compare(options.old, options.repeats, options.gains))
    main()
