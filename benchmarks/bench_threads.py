"""Benchmark: srcdob._threads — the per-call cost of the one-BLAS-thread limit, and what it buys.

1. Overhead: a decorated no-op against the plain one (outermost call: threadpoolctl reads and
   sets the limit of every BLAS library and restores it; nested call: a counter), and the
   first call's controller construction (a scan of the loaded libraries).
2. Effect: a ZOH of the knee plant (``srcdob.plant.zoh``: a 7x7 ``expm``) and one
   :func:`srcdob.optimise.robustness.robustness` (paper's SRC+SRCDOB, 9 samples, refined; the
   cache of ZOH plants cleared first, as for a box analysed the first time), each
   with the BLAS default threads (``__wrapped__``: the undecorated function) and with one
   thread, alternating; with ``--busy`` a spinning process keeps a second core busy, as other
   jobs on a shared machine do (where the default threads cost most).

Prints medians of ``--repeats`` (default 7) and their ratios.  Run:
``python benchmarks/bench_threads.py [--busy]``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from collections.abc import Callable

from threadpoolctl import threadpool_info

from srcdob import _threads
from srcdob._threads import one_blas_thread, single_blas_thread
from srcdob.controllers import paper_controllers
from srcdob.optimise.robustness import robustness
from srcdob.params import default_study
from srcdob.plant import plant_ss, sampled_plant, zoh


def _per_call(func: Callable[[], object], calls: int) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        func()
    return (time.perf_counter() - start) / calls


def overhead(calls: int = 20000) -> None:
    def plain() -> None:
        return None

    limited = single_blas_thread(plain)

    def nested() -> None:
        with one_blas_thread():
            limited()

    _threads._cache.clear()
    start = time.perf_counter()
    limited()
    first = time.perf_counter() - start
    base = _per_call(plain, calls)
    outer = _per_call(limited, calls) - base
    with one_blas_thread():
        inner = _per_call(limited, calls) - base
    both = _per_call(nested, calls) - base
    libs = [
        f"{i['internal_api']} {i['version']} ({i['num_threads']} threads)"
        for i in threadpool_info()
    ]
    print(f"BLAS libraries: {', '.join(libs)}")
    print(
        f"overhead per call: outermost {1e6 * outer:.1f} µs, nested {1e6 * inner:.2f} µs, "
        f"outer+nested {1e6 * both:.1f} µs; first call (controller built) {1e3 * first:.2f} ms"
    )


def effect(repeats: int) -> None:
    study = default_study()
    plant = plant_ss(study.plant)
    Ts = study.implementation.sample_time
    ctrl = paper_controllers(study.plant)["src+srcdob"]
    undecorated: Callable[..., object] = robustness.__wrapped__  # type: ignore[attr-defined]

    def first_robustness() -> object:
        sampled_plant.cache_clear()  # a box analysed for the first time: its ZOH plants anew
        return undecorated(ctrl, study, points=9)

    jobs: dict[str, tuple[Callable[[], object], int]] = {
        "zoh (7x7 expm)": (lambda: zoh(plant, Ts), 200),
        "robustness()": (first_robustness, 1),
    }
    for name, (job, inner) in jobs.items():
        samples: dict[str, list[float]] = {"default threads": [], "one thread": []}
        job()
        for k in range(repeats):
            for label in list(samples) if k % 2 == 0 else list(samples)[::-1]:
                start = time.perf_counter()
                if label == "one thread":
                    with one_blas_thread():
                        for _ in range(inner):
                            job()
                else:
                    for _ in range(inner):
                        job()
                samples[label].append((time.perf_counter() - start) / inner)
        default = statistics.median(samples["default threads"])
        one = statistics.median(samples["one thread"])
        print(
            f"{name:<16} default threads {1e3 * default:8.3f} ms   one thread "
            f"{1e3 * one:8.3f} ms   ratio {one / default:5.2f}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--busy", action="store_true", help="keep another core busy meanwhile")
    args = parser.parse_args()
    overhead()
    spinner = None
    if args.busy:
        spinner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
        time.sleep(0.5)
    try:
        effect(args.repeats)
    finally:
        if spinner is not None:
            spinner.kill()
            spinner.wait()


if __name__ == "__main__":
    main()
