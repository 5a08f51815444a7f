"""Benchmark: certify the default study's J_L range (knee, [0.05, 0.3]) for SRC + SRCDOB.

For the paper's setting (ω_C = 50π, ω_Q = 1200π) and the conclusion's (ω_C = 100π) this runs
:func:`srcdob.optimise.certify.certify` on the continuous and on the digital loop (10 kHz, one
sample of delay) with the default options, prints the wall time (one run each; the solves are
deterministic) and what is proven: the verdict, the number of pieces and the certified
intervals. Run: ``.venv/bin/python benchmarks/bench_certify.py``.
"""

from __future__ import annotations

import math
import time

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


if __name__ == "__main__":
    main()
