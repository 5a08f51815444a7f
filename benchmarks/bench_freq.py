"""Benchmark: loop frequency responses of many plant variants (issue 3, Performance).

1,000 plant variants (J_L spread over [0.5, 3] J_Ln) x 1,000 frequencies for the digital
SRC+SRCDOB knee loop (10 kHz, one sample of delay): srcdob.loops.loop_response, median of 5 runs,
against a python-control loop over the same variants (sample_system + interconnection +
frequency_response per variant), timed on 100 variants and scaled by 10.

Run: .venv/bin/python benchmarks/bench_freq.py
"""

from __future__ import annotations

import math
import statistics
import time

import control
import numpy as np

from srcdob.controllers import SRCDOB
from srcdob.digital import controller_ss
from srcdob.loops import loop_response
from srcdob.params import Implementation, TwoInertiaParams, knee_params
from srcdob.plant import plant_ss


def _python_control_loop(
    ctrl: SRCDOB, plants: list[TwoInertiaParams], omega: np.ndarray, impl: Implementation
) -> np.ndarray:
    K = controller_ss(ctrl, impl).select(["theta_M", "theta_L"], ["T_M"]).to_control()
    # a state-space delay: tf * ss would convert the loop to ill-conditioned polynomials
    delay = control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], impl.sample_time)
    out = np.empty((len(plants), omega.size), dtype=complex)
    for k, p in enumerate(plants):
        P = control.sample_system(
            plant_ss(p).select(["T_M"], ["theta_M", "theta_L"]).to_control(),
            impl.sample_time,
            method="zoh",
        )
        L = -(delay * K * P)
        out[k] = control.frequency_response(L, omega).complex.ravel()
    return out


def main() -> None:
    nominal = knee_params()
    impl = Implementation(sample_time=1e-4, delay_samples=1)
    ctrl = SRCDOB(nominal, 50 * math.pi, 1200 * math.pi)
    plants = [nominal.with_values(J_L=j) for j in np.linspace(0.5, 3.0, 1000) * nominal.J_L]
    omega = np.geomspace(1.0, math.pi / impl.sample_time, 1000)

    times = []
    for _ in range(5):
        start = time.perf_counter()
        L = loop_response(ctrl, plants, omega, impl)
        times.append(time.perf_counter() - start)
    ours = statistics.median(times)

    start = time.perf_counter()
    ref = _python_control_loop(ctrl, plants[::10], omega, impl)
    theirs = (time.perf_counter() - start) * 10
    err = np.max(np.abs(ref - L[::10]) / np.abs(ref))

    print(
        f"loop_response 1000 variants x 1000 frequencies: median of 5 = {ours:.3f} s "
        f"(runs: {', '.join(f'{t:.3f}' for t in times)})"
    )
    print(f"python-control loop, 100 variants timed, scaled x10: {theirs:.2f} s")
    print(f"speed-up: {theirs / ours:.1f}x")
    print(f"max relative difference to python-control: {err:.1e}")


if __name__ == "__main__":
    main()
