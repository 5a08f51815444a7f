"""Benchmark: ``srcdob fit`` on 2,000 frequency points and on a 10 s log at 10 kHz (issue 10).

Three problems, all the knee of Table I: a frequency response of 2,000 log-spaced points over
1–1000 Hz with 2 % magnitude and 2° phase noise, a 10 s chirp log at 10 kHz (16-bit
encoder, one sample of delay; its H1 estimate) and a 10 s multisine log (1–1000 Hz, 0.2 N·m
rms, one sample of delay, 16-bit encoder; simulated by ``tests/fit_cases.py``). For each: the
whole fit (:func:`srcdob.optimise.fit.fit_frequency_response`: delay search, refinement,
outlier pass, delay profile, standard errors, self-check; for a log also its H1 estimate), median of
``ROUNDS`` calls after a warm-up; then the final refinement alone, casadi/IPOPT
(:meth:`srcdob.optimise.fit_problem.FitProblem.solve`) beside ``scipy.optimize.least_squares``
(trust-region reflective, casadi's Jacobian) on the same weighted residuals from the same
start point, with the cost each reaches. The target is under 3 s for each whole fit (the
whole fit holds the delay search, the delay profile and the self-check with its held-out refit;
the refinement alone is IPOPT with a Gauss–Newton Hessian).

Run: ``.venv/bin/python benchmarks/bench_fit.py``.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

ROUNDS = 3


def _median_time(call: Callable[[], Any]) -> tuple[float, Any]:
    call()  # warm-up
    times, out = [], None
    for _ in range(ROUNDS):
        start = time.perf_counter()
        out = call()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def _problems() -> dict[str, Callable[[], Any]]:
    from srcdob import identify
    from srcdob.optimise.fit import fit_frequency_response
    from srcdob.params import knee_params

    p = knee_params()
    f = np.geomspace(1.0, 1000.0, 2000)
    rng = np.random.default_rng(1)
    H = identify.response(p, 2 * np.pi * f)
    H = (
        H
        * (1 + 0.02 * rng.standard_normal(f.size))
        * np.exp(1j * np.deg2rad(2) * rng.standard_normal(f.size))
    )
    frf = identify.FrequencyData(f, H)
    counts = 65536
    amplitude = p.J_M * (2 * math.pi * 670) ** 2 * 100 * 2 * math.pi / counts
    log = identify.synth_log(
        p, sample_time=1e-4, duration=10.0, band_Hz=(6.2, 670.0), amplitude=amplitude,
        delay_samples=1, encoder_counts=counts, seed=1,
    )  # fmt: skip

    def fit_frf() -> Any:
        return fit_frequency_response(frf, p.n)

    def fit_log() -> Any:
        data = identify.select_band(identify.h1_estimate(log), min_coherence=0.5)
        return fit_frequency_response(data, p.n)

    # a multisine log of the knee (1–1000 Hz, 0.2 N·m rms, random phases), simulated apart
    # from srcdob by the tests' generator when it is at hand
    multisine = _multisine_log()

    def fit_multisine() -> Any:
        data = identify.select_band(identify.h1_estimate(multisine), min_coherence=0.5)
        return fit_frequency_response(data, p.n)

    return {
        "2000-point frequency response": fit_frf,
        "10 s chirp log at 10 kHz": fit_log,
        "10 s multisine log at 10 kHz": fit_multisine,
    }


def _multisine_log() -> Any:
    import sys
    from pathlib import Path

    from srcdob.identify import TimeLog

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    import fit_cases  # the tests' independent generator

    u = fit_cases.multisine(1e-4, 10.0, (1.0, 1000.0), 0.2, seed=3)
    log = fit_cases.simulate(fit_cases.KNEE, u, T=1e-4, delay=1)
    return TimeLog(log.t, log.T_M, log.theta_M)


def _refinements(result: Any) -> dict[str, tuple[float, float]]:
    """(time, final cost ½‖r‖²) of casadi/IPOPT (Gauss–Newton Hessian) and of scipy
    least_squares from the same start, on the final weights."""
    import scipy.optimize

    from srcdob.identify import FrequencyData
    from srcdob.optimise.fit_problem import DELAY, FRICTION, FitProblem

    data = FrequencyData(
        result.freq_Hz, result.H, sample_time=result.sample_time,
        friction_gain=result.friction_gain, cubic_gain=result.cubic_gain,
    )  # fmt: skip
    problem = FitProblem(
        data, n=result.estimate.n, sample_time=result.sample_time,
        delay_scale=result.delay_scale, friction_scale=result.friction_scale,
    )  # fmt: skip
    x0 = np.array(result.start)
    bound = result.delay_profile.bound_s
    lo, hi = problem.bounds(x0, delay=(-bound, bound), fixed_friction=None)
    free = [i for i in range(x0.size) if lo[i] < hi[i]]
    if result.friction is None:
        free = [i for i in free if i != FRICTION]
    weights = result.weights

    def full(z: np.ndarray) -> np.ndarray:
        x = x0.copy()
        x[free] = z
        return x

    out = {}
    t_ca, sol = _median_time(lambda: problem.solve(x0, weights, (lo, hi)))
    out["casadi/IPOPT"] = (t_ca, sol.cost)
    t_sp, ls = _median_time(
        lambda: scipy.optimize.least_squares(
            lambda z: problem.residuals(full(z), weights), x0[free],
            jac=lambda z: problem.jacobian_at(full(z), weights)[:, free],
            bounds=(lo[free], hi[free]), xtol=1e-12, ftol=1e-12,
        )
    )  # fmt: skip
    out["scipy least_squares"] = (t_sp, float(ls.cost))
    assert DELAY in free
    return out


def main() -> None:
    from srcdob._threads import one_blas_thread

    with one_blas_thread():
        for name, call in _problems().items():
            t, result = _median_time(call)
            verdict = "passed" if result.check.passed else "FAILED"
            print(
                f"{name}: whole fit {t:.3f} s (target < 3 s), {result.residuals.points} points, "
                f"self-check {verdict}"
            )
            ref = _refinements(result)
            (t_ca, c_ca), (t_sp, c_sp) = ref["casadi/IPOPT"], ref["scipy least_squares"]
            print(
                f"  refinement from the same start: casadi/IPOPT {t_ca:.3f} s (cost {c_ca:.6g}), "
                f"scipy least_squares {t_sp:.3f} s (cost {c_sp:.6g}); "
                f"scipy/casadi {t_sp / t_ca:.2f}"
            )


if __name__ == "__main__":
    main()
