"""Benchmark: loop frequency responses of many plant variants, previous version against this one.

1,000 plant variants (J_L spread over [0.5, 3] J_Ln) x 1,000 frequencies for the digital
SRC+SRCDOB knee loop (10 kHz, one sample of delay): ``srcdob.loops.loop_response``.  Each
version runs in fresh interpreters, interleaved (``ROUNDS`` rounds each; a round: one warm-up
call, then the median of 3 calls); medians over rounds and the ratio are printed
(:mod:`_compare`; ``BASE_PYTHON`` names the previous version's interpreter).

Accuracy of both versions: their plant responses ``T_M → θ_M, θ_L``
(``srcdob.loops.plant_response``) on 4 variants x 25 frequencies up to Nyquist (z = −1
included) against 50-digit mpmath built from the parameters, and the largest difference between
the two versions' ``L``.

Run: ``.venv/bin/python benchmarks/bench_freq.py``.
"""

from __future__ import annotations

import json
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROUNDS = 5
TS = 1e-4


def _setup() -> tuple[Any, list[Any], np.ndarray, Any]:
    from srcdob.controllers import SRCDOB
    from srcdob.params import Implementation, knee_params

    nominal = knee_params()
    impl = Implementation(sample_time=TS, delay_samples=1)
    ctrl = SRCDOB(nominal, 50 * math.pi, 1200 * math.pi)
    plants = [nominal.with_values(J_L=j) for j in np.linspace(0.5, 3.0, 1000) * nominal.J_L]
    omega = np.geomspace(1.0, math.pi / impl.sample_time, 1000)
    return ctrl, plants, omega, impl


def _accuracy_grid() -> np.ndarray:
    return np.concatenate([np.geomspace(1e-2, math.pi / TS, 24, endpoint=False), [math.pi / TS]])


def _accuracy_plants(plants: list[Any]) -> list[Any]:
    return [plants[0], plants[333], plants[666], plants[-1]]


def worker() -> None:
    from srcdob.loops import loop_response, plant_response

    ctrl, plants, omega, impl = _setup()
    loop_response(ctrl, plants, omega, impl)
    times = []
    for _ in range(3):
        start = time.perf_counter()
        L = loop_response(ctrl, plants, omega, impl)
        times.append(time.perf_counter() - start)
    H = plant_response(_accuracy_plants(plants), _accuracy_grid(), impl)
    L_sub = L[::100, ::10]
    out = {
        "seconds": statistics.median(times),
        "plant": [H.real.tolist(), H.imag.tolist()],
        "L": [L_sub.real.tolist(), L_sub.imag.tolist()],
    }
    print(json.dumps(out))


def _exact(p: Any, omega: np.ndarray) -> np.ndarray:
    """``T_M → θ_M, θ_L`` of the ZOH plant in 50-digit mpmath from the parameters."""
    import mpmath as mp

    with mp.workdps(50):
        J_M, B_M, J_L, B_L, K, n = (mp.mpf(v) for v in (p.J_M, p.B_M, p.J_L, p.B_L, p.K, p.n))
        M = mp.zeros(5, 5)
        M[0, 1], M[2, 3] = 1, 1
        M[1, 0], M[1, 1], M[1, 2], M[1, 4] = -K / J_M, -B_M / J_M, n * K / J_M, 1 / J_M
        M[3, 0], M[3, 2], M[3, 3] = n * K / J_L, -n * n * K / J_L, -B_L / J_L
        E = mp.expm(M * mp.mpf(TS))
        A, b = E[:4, :4], E[:4, 4]
        out = np.empty((2, omega.size), dtype=complex)
        for k, w in enumerate(omega):
            X = mp.lu_solve(mp.exp(mp.mpc(0, 1) * mp.mpf(float(w)) * mp.mpf(TS)) * mp.eye(4) - A, b)
            out[:, k] = complex(X[0]), complex(X[2])
    return out


def main() -> None:
    sys.path.insert(0, str(Path(__file__).parent))
    from _compare import interleaved, summary

    results = interleaved(__file__, ROUNDS)
    print(f"loop_response, 1000 variants x 1000 frequencies, seconds ({ROUNDS} rounds each):")
    print(summary(results, "seconds"))
    _, plants, _, _ = _setup()
    omega = _accuracy_grid()
    exact = np.array([_exact(p, omega) for p in _accuracy_plants(plants)])
    print("plant response T_M -> theta_M, theta_L against 50-digit mpmath (max relative error):")
    for label, runs in results.items():
        H = np.array(runs[0]["plant"][0]) + 1j * np.array(runs[0]["plant"][1])
        err = np.abs(H - exact) / np.abs(exact)
        print(
            f"  {label}: theta_M {err[:, 0].max():.1e} (at z = -1: {err[:, 0, -1].max():.1e}), "
            f"theta_L {err[:, 1].max():.1e} (at z = -1: {err[:, 1, -1].max():.1e})"
        )
    if "old" in results:
        old, new = (np.array(results[k][0]["L"][0]) + 1j * np.array(results[k][0]["L"][1])
                    for k in ("old", "new"))  # fmt: skip
        diff = np.max(np.abs(old - new) / np.abs(new))
        print(f"largest relative difference of L, old vs new: {diff:.1e}")


if __name__ == "__main__":
    worker() if "--worker" in sys.argv else main()
