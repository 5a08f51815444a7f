"""Benchmark: a 2 s run at 10 kHz (20,001 samples) of the knee's digital loop, against a C loop
of the same difference equations and against the previous version.

The run: :func:`srcdob.simulate.simulate` on the knee (true J_L = 2 J_Ln, the paper's
SRC+SRCDOB and PID+DOB, one sample of delay), load-step scenario.

* **Linear closed loop** (target: within 5× the C loop).  Three programs, each in fresh
  processes, interleaved over ``ROUNDS`` rounds, CPU time (``process_time``; robust to other
  jobs on a shared machine), in each process the median of ``REPEATS`` runs after one warm-up:
  this version, the previous one (``BASE_PYTHON``, default ``/work/venv-base/bin/python``; see
  :mod:`_compare`) and a C loop written here, compiled with ``cc -O2`` in a temporary folder.
  The C loop steps the ZOH plant (:func:`srcdob.plant.zoh` of :func:`srcdob.plant.plant_ss`),
  the controller's difference equations (:func:`srcdob.digital.controller_ss`) and the delay
  line sample by sample, storing the five signals a result keeps; its matrices come from
  srcdob, its loop does not (it is not srcdob's ``codegen``).  Medians over rounds and the
  ratios are printed, with the largest relative difference (per signal, against its peak)
  between this version's signals and the previous version's and the C loop's.
* **Step by step** (torque limit and encoder quantisation, the nonlinear path; target ≤ 0.3 s):
  this version only, in this process.

Run: ``python benchmarks/bench_simulate.py`` (exit 1 when a target is missed).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

ROUNDS = 5
REPEATS = 21
C_RATIO_TARGET = 5.0
STEP_TARGET_S = 0.3
CONTROLLERS = ("src+srcdob", "pid+dob")
SIGNALS = ("theta_M", "theta_L", "omega_M", "omega_L", "T_M")

# The C loop: plant x_p (θ_M, ω_M, θ_L, ω_L), controller x_c, delay line of `delay` torques.
# input.bin: int32 N, n_p, n_c, delay, repeats; then float64 A_p (n_p×n_p), B_p (n_p×3: T_M,
# d_M, d_L), A_c (n_c×n_c), B_c (n_c×3: r, θ_M, θ_L), C_c (n_c), D_c (3), r, d_M, d_L (N each),
# all row-major.  output.bin: θ_M, θ_L, ω_M, ω_L, T_M (N each).  Prints the median CPU time.
C_SOURCE = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double cpu(void) {
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double *take(FILE *f, size_t n) {
    double *p = malloc(n * sizeof *p);
    if (fread(p, sizeof *p, n, f) != n) { fprintf(stderr, "short input\n"); exit(2); }
    return p;
}

int main(int argc, char **argv) {
    if (argc != 3) { fprintf(stderr, "usage: loop input.bin output.bin\n"); return 2; }
    FILE *f = fopen(argv[1], "rb");
    int h[5];
    if (!f || fread(h, sizeof(int), 5, f) != 5) { fprintf(stderr, "bad input\n"); return 2; }
    int N = h[0], np = h[1], nc = h[2], delay = h[3], repeats = h[4];
    if (np > 16 || nc > 64 || delay > 16 || repeats < 1) { fprintf(stderr, "too big\n"); return 2; }
    double *Ap = take(f, np * np), *Bp = take(f, np * 3), *Ac = take(f, nc * nc);
    double *Bc = take(f, nc * 3), *Cc = take(f, nc), *Dc = take(f, 3);
    double *r = take(f, N), *dM = take(f, N), *dL = take(f, N);
    fclose(f);
    double *y = malloc(5 * (size_t)N * sizeof *y);
    double xp[16], xc[64], xp1[16], xc1[64], fifo[16], uc[3], up[3];
    double *times = malloc(repeats * sizeof *times);
    for (int rep = 0; rep < repeats; rep++) {
        double t0 = cpu();
        memset(xp, 0, sizeof xp); memset(xc, 0, sizeof xc); memset(fifo, 0, sizeof fifo);
        for (int k = 0; k < N; k++) {
            uc[0] = r[k]; uc[1] = xp[0]; uc[2] = xp[2];
            double T = 0.0;
            for (int j = 0; j < nc; j++) T += Cc[j] * xc[j];
            for (int j = 0; j < 3; j++) T += Dc[j] * uc[j];
            for (int i = 0; i < nc; i++) {
                double s = 0.0;
                for (int j = 0; j < nc; j++) s += Ac[i * nc + j] * xc[j];
                for (int j = 0; j < 3; j++) s += Bc[i * 3 + j] * uc[j];
                xc1[i] = s;
            }
            double applied = T;
            if (delay) { int slot = k % delay; applied = fifo[slot]; fifo[slot] = T; }
            y[k] = xp[0]; y[N + k] = xp[2]; y[2 * N + k] = xp[1]; y[3 * N + k] = xp[3];
            y[4 * N + k] = applied;
            up[0] = applied; up[1] = dM[k]; up[2] = dL[k];
            for (int i = 0; i < np; i++) {
                double s = 0.0;
                for (int j = 0; j < np; j++) s += Ap[i * np + j] * xp[j];
                for (int j = 0; j < 3; j++) s += Bp[i * 3 + j] * up[j];
                xp1[i] = s;
            }
            memcpy(xp, xp1, np * sizeof *xp);
            memcpy(xc, xc1, nc * sizeof *xc);
        }
        times[rep] = cpu() - t0;
    }
    FILE *o = fopen(argv[2], "wb");
    fwrite(y, sizeof *y, 5 * (size_t)N, o);
    fclose(o);
    qsort(times, repeats, sizeof *times, cmp);
    printf("{\"seconds\": %.9g}\n", times[repeats / 2]);
    return 0;
}
"""


def _setup() -> tuple[Any, Any, Any, Any, dict[str, Any]]:
    from srcdob.controllers import paper_controllers
    from srcdob.params import default_study
    from srcdob.simulate import builtin_scenario

    study = default_study()
    nominal = study.plant
    true = nominal.with_values(J_L=2 * nominal.J_L)
    impl = study.implementation
    scenario = builtin_scenario("load-step", impl.sample_time)  # 2 s, 20,001 samples
    ctrls = paper_controllers(nominal)
    return true, impl, scenario, study, {name: ctrls[name] for name in CONTROLLERS}


def _median_time(run: Callable[[], object], repeats: int = REPEATS) -> float:
    run()  # warm-up: imports, compiled gain functions, caches
    times = []
    for _ in range(repeats):
        start = time.process_time()
        run()
        times.append(time.process_time() - start)
    return statistics.median(times)


def worker() -> None:
    """This interpreter's srcdob: the linear path's median CPU time per controller and its
    signals (printed as one JSON line)."""
    from srcdob.simulate import simulate

    true, impl, scenario, _, ctrls = _setup()
    out: dict[str, Any] = {}
    for name, ctrl in ctrls.items():
        out[name] = _median_time(partial(simulate, ctrl, true, impl, scenario))
        result = simulate(ctrl, true, impl, scenario)
        out[f"{name} signals"] = [getattr(result, s).tolist() for s in SIGNALS]
    print(json.dumps(out))


def _c_input(folder: Path, name: str) -> Path:
    """The C loop's input file for controller ``name``."""
    from srcdob.digital import controller_ss
    from srcdob.plant import plant_ss, zoh

    true, impl, scenario, _, ctrls = _setup()
    plant_d = zoh(plant_ss(true), impl.sample_time)
    ctrl_d = controller_ss(ctrls[name], impl)
    assert plant_d.states == ("theta_M", "omega_M", "theta_L", "omega_L")
    assert plant_d.inputs == ("T_M", "d_M", "d_L")
    assert ctrl_d.inputs == ("r", "theta_M", "theta_L")
    assert ctrl_d.outputs == ("T_M",)
    n_p, n_c, N = plant_d.A.shape[0], ctrl_d.A.shape[0], scenario.t.size
    header = np.array([N, n_p, n_c, impl.delay_samples, REPEATS], dtype=np.int32)
    parts = [plant_d.A, plant_d.B, ctrl_d.A, ctrl_d.B, ctrl_d.C[0], ctrl_d.D[0]]
    parts += [scenario.r, scenario.d_M, scenario.d_L]
    path = folder / f"{name}.bin"
    with path.open("wb") as f:
        f.write(header.tobytes())
        for part in parts:
            f.write(np.ascontiguousarray(part, dtype=np.float64).tobytes())
    return path


def _c_run(binary: Path, data: Path, N: int) -> tuple[float, np.ndarray]:
    out = data.with_suffix(".out")
    done = subprocess.run(
        [str(binary), str(data), str(out)], capture_output=True, text=True, check=True
    )
    seconds = float(json.loads(done.stdout)["seconds"])
    return seconds, np.fromfile(out, dtype=np.float64).reshape(5, N)


def _largest_difference(a: Any, b: Any) -> float:
    """Largest difference of two sets of signals, each relative to the peak of ``b``'s."""
    worst = 0.0
    for x, y in zip(np.asarray(a, dtype=float), np.asarray(b, dtype=float), strict=True):
        worst = max(worst, float(np.abs(x - y).max() / np.abs(y).max()))
    return worst


def _step_by_step() -> float:
    """The nonlinear path's worst median time (s) over both controllers, printed per run."""
    from srcdob.simulate import simulate

    true, impl, scenario, _, ctrls = _setup()
    nonlinear = replace(
        impl, torque_limit=5.0, motor_encoder_counts=2**17, load_encoder_counts=2**19
    )
    worst = 0.0
    for name, ctrl in ctrls.items():
        median = _median_time(partial(simulate, ctrl, true, nonlinear, scenario), repeats=5)
        worst = max(worst, median)
        print(f"  {name:12} {median:.3f} s")
    return worst


def main() -> int:
    sys.path.insert(0, str(Path(__file__).parent))
    from _compare import interpreters, run_worker

    pythons = interpreters()
    labels = [*pythons, "C"]
    times: dict[str, dict[str, list[float]]] = {k: {n: [] for n in CONTROLLERS} for k in labels}
    signals: dict[str, dict[str, Any]] = {k: {} for k in labels}
    N = _setup()[2].t.size
    with tempfile.TemporaryDirectory(prefix="bench_simulate_") as tmp:
        folder = Path(tmp)
        (folder / "loop.c").write_text(C_SOURCE, encoding="utf-8")
        binary = folder / "loop"
        compiler = os.environ.get("CC", "cc")
        subprocess.run([compiler, "-O2", "-o", str(binary), str(folder / "loop.c")], check=True)
        inputs = {name: _c_input(folder, name) for name in CONTROLLERS}
        for r in range(ROUNDS):
            for label in labels if r % 2 == 0 else labels[::-1]:
                if label == "C":
                    for name in CONTROLLERS:
                        seconds, y = _c_run(binary, inputs[name], N)
                        times["C"][name].append(seconds)
                        signals["C"][name] = y
                    continue
                out = run_worker(pythons[label], __file__)
                for name in CONTROLLERS:
                    times[label][name].append(out[name])
                    signals[label][name] = out[f"{name} signals"]
    medians = {k: {n: statistics.median(v[n]) for n in CONTROLLERS} for k, v in times.items()}
    print(
        f"linear closed loop, load-step, {N} samples: median CPU time in ms "
        f"({ROUNDS} fresh processes each, {REPEATS} runs per process)"
    )
    worst_ratio = 0.0
    for name in CONTROLLERS:
        print(f"  {name}:")
        for label in labels:
            rounds = ", ".join(f"{1e3 * t:.2f}" for t in times[label][name])
            print(f"    {label:4} {1e3 * medians[label][name]:8.3f}  (rounds: {rounds})")
        ratio = medians["new"][name] / medians["C"][name]
        worst_ratio = max(worst_ratio, ratio)
        line = f"    new / C {ratio:.2f}x (target <= {C_RATIO_TARGET:g}x)"
        if "old" in medians:
            line += (
                f"; old / C {medians['old'][name] / medians['C'][name]:.1f}x"
                f"; old / new {medians['old'][name] / medians['new'][name]:.1f}x"
            )
        print(line)
        diffs = [f"C loop {_largest_difference(signals['new'][name], signals['C'][name]):.1e}"]
        if "old" in signals:
            diffs.insert(
                0, f"old {_largest_difference(signals['new'][name], signals['old'][name]):.1e}"
            )
        print("    largest relative difference of new's signals from " + ", ".join(diffs))
    print("step by step (torque limit, encoder quantisation): median CPU time, this version")
    step_worst = _step_by_step()
    ok = worst_ratio <= C_RATIO_TARGET and step_worst <= STEP_TARGET_S
    print(
        f"linear: worst new / C {worst_ratio:.2f}x (target <= {C_RATIO_TARGET:g}x); "
        f"step by step: worst {step_worst:.3f} s (target <= {STEP_TARGET_S} s): "
        + ("OK" if ok else "MISSED")
    )
    return 0 if ok else 1


if __name__ == "__main__":
    if "--worker" in sys.argv:
        worker()
    else:
        raise SystemExit(main())
