"""Benchmark: the generated controller's step() in ns, double and float, against the sample period.

Generates the C library of a gain table (``--gains FILE``; default: ``srcdob tune`` of the
built-in knee study, about 7 s), compiles a timing program with the system compiler
(``cc -std=c99 -O2``, and once more with ``-D<P>_USE_FLOAT``) and times a million steps of each
controller on a precomputed cycle of 4096 samples (a 2 Hz sine of 0.2 rad with ripple on both
angles), torque limit active, median CPU time (``clock()``) of 7 runs. Also times a step that
carries a bumpless switch, ``select_bin()`` and the interpolating ``schedule()``. The target is
a small fraction of the study's sample period (100 µs at 10 kHz): ``--target-percent``,
default 1 %. Run: ``python benchmarks/bench_codegen.py [--gains FILE]``.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from srcdob.optimise.tables import GainTable

TIMER = r"""
#include <stdio.h>
#include <time.h>
#include "@BASE@.h"

#define CYCLE 4096
#define STEPS 1000000L
#define RUNS 7

static @BASE@_inputs samples[CYCLE];

static double seconds(clock_t a, clock_t b) { return (double)(b - a) / CLOCKS_PER_SEC; }

static double median(double *v, int n)
{
    int i, j;
    for (i = 1; i < n; ++i) {
        double x = v[i];
        for (j = i - 1; j >= 0 && v[j] > x; --j) v[j + 1] = v[j];
        v[j + 1] = x;
    }
    return v[n / 2];
}

int main(void)
{
    static @BASE@_state s;
    volatile @REAL@ sink = 0;
    double t[RUNS];
    long k;
    int run, i;
    for (i = 0; i < CYCLE; ++i) {
        double phase = 6.283185307179586 * i / CYCLE, r = 0.2 * sin(phase);
        samples[i].r = (@REAL@)r;
        samples[i].theta_L = (@REAL@)(r + 1e-4 * sin(37 * phase));
        samples[i].theta_M = (@REAL@)(@P@_GEAR_RATIO * (r + 1e-4 * sin(37 * phase))
            + 1e-3 * cos(201 * phase));
    }
    @BASE@_init(&s, &@BASE@_rows[0].gains);
    s.torque_limit = (@REAL@)5.0;
    for (run = 0; run < RUNS; ++run) {
        clock_t a = clock();
        for (k = 0; k < STEPS; ++k) sink += @BASE@_step(&s, &samples[k & (CYCLE - 1)]);
        t[run] = seconds(a, clock()) / STEPS;
    }
    printf("step %.6g\n", median(t, RUNS) * 1e9);
    for (run = 0; run < RUNS; ++run) {
        clock_t a = clock();
        for (k = 0; k < STEPS / 10; ++k) {
            @BASE@_switch(&s, &@BASE@_rows[(k & 1) * (@M@_ROWS - 1)].gains);
            sink += @BASE@_step(&s, &samples[k & (CYCLE - 1)]);
        }
        t[run] = seconds(a, clock()) / (STEPS / 10);
    }
    printf("switch_step %.6g\n", median(t, RUNS) * 1e9);
    for (run = 0; run < RUNS; ++run) {
        clock_t a = clock();
        for (k = 0; k < STEPS; ++k) {
            sink += (@REAL@)@BASE@_select_bin((@REAL@)(0.05 + 0.25 * (k & 1023) / 1024.0),
                (int)(k & 3), (@REAL@)0.02);
        }
        t[run] = seconds(a, clock()) / STEPS;
    }
    printf("select_bin %.6g\n", median(t, RUNS) * 1e9);
#if @M@_SCHEDULED
    for (run = 0; run < RUNS; ++run) {
        @BASE@_gains g;
        clock_t a = clock();
        for (k = 0; k < STEPS / 10; ++k) {
            @BASE@_schedule((@REAL@)(0.05 + 0.25 * (k & 1023) / 1024.0), &g);
            sink += g.kp;
        }
        t[run] = seconds(a, clock()) / (STEPS / 10);
    }
    printf("schedule %.6g\n", median(t, RUNS) * 1e9);
#endif
    (void)sink;
    return 0;
}
"""


def _table(path: str | None) -> GainTable:
    from srcdob.optimise.tables import from_json

    if path is not None:
        return from_json(Path(path).read_text(encoding="utf-8"))
    from srcdob.params import default_study
    from srcdob.pipeline import tune_study

    print("tuning the built-in knee study (srcdob tune) ...", file=sys.stderr)
    return tune_study(default_study(), progress=lambda _: None).table


def _time(
    folder: Path, files: dict[str, str], base: str, prefix: str, single: bool
) -> dict[str, float]:
    build = folder / ("float" if single else "double")
    build.mkdir()
    for name, text in files.items():
        (build / name).write_text(text, encoding="utf-8")
    real = f"{prefix}_real"
    source = TIMER.replace("@BASE@", base).replace("@REAL@", real)
    source = source.replace("@P@", prefix.upper()).replace("@M@", base.upper())
    (build / "timer.c").write_text(source)
    sources = [str(p) for p in build.glob("*.c") if p.name != "example_isr.c"]
    flags = ["-std=c99", "-O2", *([f"-D{prefix.upper()}_USE_FLOAT"] if single else [])]
    subprocess.run(["cc", *flags, *sources, "-o", str(build / "timer"), "-lm"], check=True)
    out = subprocess.run([str(build / "timer")], capture_output=True, text=True, check=True)
    return {k: float(v) for k, v in (line.split() for line in out.stdout.split("\n") if line)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--gains", default=None, help="gains.json (default: tune the knee)")
    parser.add_argument("--target-percent", type=float, default=1.0)
    args = parser.parse_args()
    if shutil.which("cc") is None:
        print("no C compiler (cc): nothing to time", file=sys.stderr)
        return 2
    from srcdob.reports.codegen import generate

    table = _table(args.gains)
    library = generate(table, check=False)
    period_ns = table.implementation.sample_time * 1e9
    worst = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for design in library.designs:
            base = f"{library.prefix}_{design.tag}"
            for single in (False, True):
                folder = Path(tmp) / base
                folder.mkdir(exist_ok=True)
                times = _time(folder, dict(library.files), base, library.prefix, single=single)
                kind = "float " if single else "double"
                step = times["step"]
                worst = max(worst, step)
                extra = ", ".join(f"{k} {v:.0f} ns" for k, v in times.items() if k != "step")
                print(
                    f"{design.controller:10} {kind}  step {step:6.1f} ns = "
                    f"{100 * step / period_ns:.3f} % of T_s = {period_ns / 1e3:g} us  ({extra})"
                )
    percent = 100 * worst / period_ns
    verdict = "OK" if percent <= args.target_percent else "TOO SLOW"
    print(f"slowest step {worst:.1f} ns = {percent:.3f} % of T_s "
          f"(target <= {args.target_percent:g} %): {verdict}")  # fmt: skip
    return 0 if percent <= args.target_percent else 1


if __name__ == "__main__":
    raise SystemExit(main())
