"""``srcdob synth``: data for ``srcdob fit`` from a study's plant — a frequency response or
the log of a chirp excitation test (deterministic for a given ``--seed``)."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from srcdob.commands import add_config, study_from_args
from srcdob.errors import InputError
from srcdob.params import TwoInertiaParams
from srcdob.validate import integer, interval, nonnegative, positive, within

__all__ = ["MAX_LOG_SAMPLES", "MAX_POINTS", "add_arguments", "run"]

MAX_POINTS = 1_000_000  # frf points (a CSV of about 60 MB)
MAX_LOG_SAMPLES = 2_000_000  # log samples (about 160 MB; srcdob fit reads at most 256 MiB)
MAX_DELAY_SAMPLES = 100  # as a study's implementation.delay_samples
MAX_COUNTS = 2**40


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("kind", choices=("frf", "log"), help="frequency response or time log")
    add_config(parser)
    parser.add_argument("--out", metavar="FILE", required=True, help="the CSV file to write")
    parser.add_argument(
        "--noise", type=float, nargs="+", default=None, metavar="X",
        help="frf: MAG_PCT PHASE_DEG (relative magnitude and phase noise, standard deviations); "
        "log: RAD (white noise on the angles); default none",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="seed of the noise (default 0)")
    parser.add_argument(
        "--freq", type=float, nargs=2, metavar=("LO", "HI"), default=None,
        help="frf: frequency range in Hz (default 1 1000); log: the chirp's range (default: a "
        "tenth of the anti-resonance to ten times the resonance, at most a fifth of the "
        "sample rate)",
    )  # fmt: skip
    parser.add_argument(
        "--points", type=int, default=500, help="frf: log-spaced points (default 500)"
    )
    parser.add_argument(
        "--delay", type=float, default=0.0, metavar="S", help="frf: transport delay in s"
    )
    parser.add_argument(
        "--sample-time", type=float, default=None, metavar="S",
        help="frf: sample with a zero-order hold (default: continuous); log: the log's "
        "sampling (default: the study's)",
    )  # fmt: skip
    parser.add_argument(
        "--gravity", type=float, default=0.0, metavar="K_G",
        help="a gravity-like stiffness at the load in N·m/rad (distorts the low band)",
    )  # fmt: skip
    parser.add_argument(
        "--duration", type=float, default=10.0, metavar="S", help="log: length (default 10 s)"
    )
    parser.add_argument(
        "--delay-samples", type=int, default=None, metavar="D",
        help="log: samples between command and torque (default: the study's)",
    )  # fmt: skip
    parser.add_argument(
        "--encoder-counts", type=int, default=None, metavar="N",
        help="log: angle quantisation, counts per revolution (default: the study's motor "
        "encoder, or 65536)",
    )  # fmt: skip
    parser.add_argument(
        "--amplitude", type=float, default=None, metavar="NM",
        help="log: chirp amplitude in N·m (default: 100 encoder counts of motor motion at the "
        "top frequency)",
    )  # fmt: skip


def _noise(args: argparse.Namespace, count: int) -> list[float]:
    if args.noise is None:
        return [0.0] * count
    if len(args.noise) != count:
        need = "MAG_PCT PHASE_DEG" if count == 2 else "RAD"
        raise InputError("--noise", args.noise, f"{args.kind} takes {need}")
    limits = (100.0, 180.0) if count == 2 else (1e3,)
    return [
        within("--noise", x, 0.0, top, reason=f"must be in [0, {top:g}]")
        for x, top in zip(args.noise, limits, strict=True)
    ]


def _finite_plant(p: TwoInertiaParams, omega: list[float], sample_time: float | None) -> None:
    """The plant's response at ``omega`` (rad/s) must be finite and non-zero, checked before
    any work; the field named is the plant value furthest from 1 in magnitude."""
    import numpy as np

    from srcdob import identify
    from srcdob.plant import zoh

    with np.errstate(all="ignore"):
        H = identify.continuous_response(p, omega)
        ok = bool(np.all(np.isfinite(H)) and np.all(H != 0))
        if ok and sample_time is not None:
            sys = zoh(identify.plant_system(p), sample_time)
            ok = all(bool(np.all(np.isfinite(M))) for M in (sys.A, sys.B))
    if not ok:

        def size(k: str) -> float:
            return abs(math.log10(max(abs(float(getattr(p, k))), 1e-300)))

        key = max(("J_M", "B_M", "J_L", "B_L", "K", "n"), key=size)
        raise InputError(
            f"plant.{key}", float(getattr(p, key)),
            "the plant's response over- or underflows at these values (not finite at "
            f"{min(omega) / (2 * math.pi):g}–{max(omega) / (2 * math.pi):g} Hz)",
        )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from srcdob import identify
    from srcdob.io import atomic_write_bytes
    from srcdob.plant import antiresonance, resonance

    study = study_from_args(args)
    p = study.plant
    nonnegative("--gravity", args.gravity)
    integer("--seed", args.seed, minimum=0)
    rng = np.random.default_rng(args.seed)
    comment = (
        f"srcdob synth {args.kind} of {study.name}: J_M={p.J_M:g} B_M={p.B_M:g} J_L={p.J_L:g} "
        f"B_L={p.B_L:g} K={p.K:g} n={p.n:g}, seed {args.seed}"
    )
    if args.kind == "frf":
        mag_pct, phase_deg = _noise(args, 2)
        lo, hi = interval("--freq", *(args.freq or (1.0, 1000.0)), sign="positive")
        count = integer(
            "--points", args.points, minimum=identify.MIN_POINTS, maximum=MAX_POINTS,
            reason=f"must be an integer in [{identify.MIN_POINTS}, {MAX_POINTS}]",
        )  # fmt: skip
        delay = within("--delay", args.delay, 0.0, 1.0, reason="must be in [0, 1] s")
        T = None if args.sample_time is None else positive("--sample-time", args.sample_time)
        if T is not None and hi >= 0.5 / T:
            raise InputError("--freq", [lo, hi], f"must stay below Nyquist, {0.5 / T:g} Hz")
        _finite_plant(p, [2 * math.pi * lo, 2 * math.pi * hi], T)
        f = np.geomspace(lo, hi, count)
        H = identify.response(p, 2 * np.pi * f, delay=delay, sample_time=T, gravity=args.gravity)
        H = H * (1 + mag_pct / 100 * rng.standard_normal(count))
        H = H * np.exp(1j * np.deg2rad(phase_deg) * rng.standard_normal(count))
        if not np.all(np.isfinite(H)) or np.any(H == 0):
            raise InputError("plant", p.as_dict(), "the response is not finite")
        text = identify.frf_csv(f, H, comment=comment)
    else:
        (angle_noise,) = _noise(args, 1)
        impl = study.implementation
        T = positive("--sample-time", args.sample_time or impl.sample_time)
        delay = impl.delay_samples if args.delay_samples is None else args.delay_samples
        delay = integer(
            "--delay-samples", delay, minimum=0, maximum=MAX_DELAY_SAMPLES,
            reason=f"must be an integer in [0, {MAX_DELAY_SAMPLES}]",
        )  # fmt: skip
        counts = args.encoder_counts
        if counts is None:
            counts = impl.motor_encoder_counts or 65536
        counts = integer(
            "--encoder-counts", counts, minimum=1, maximum=MAX_COUNTS,
            reason="must be an integer in [1, 2**40] (counts per revolution)",
        )  # fmt: skip
        duration = positive("--duration", args.duration)
        samples = duration / T
        if samples < identify.MIN_LOG_SAMPLES or samples > MAX_LOG_SAMPLES:
            raise InputError(
                "--duration", duration,
                f"gives {samples:.4g} samples at {T:g} s; from {identify.MIN_LOG_SAMPLES} to "
                f"{MAX_LOG_SAMPLES} allowed",
            )  # fmt: skip
        if args.freq is None:
            f_a, f_r = antiresonance(p) / (2 * math.pi), resonance(p) / (2 * math.pi)
            lo, hi = f_a / 10, min(10 * f_r, 0.2 / T)
        else:
            lo, hi = interval("--freq", *args.freq, sign="positive")
        if hi >= 0.5 / T:
            raise InputError("--freq", [lo, hi], f"must stay below Nyquist, {0.5 / T:g} Hz")
        _finite_plant(p, [2 * math.pi * lo, 2 * math.pi * hi], T)
        q = 2 * math.pi / counts
        amplitude = (
            positive("--amplitude", args.amplitude)
            if args.amplitude is not None
            else p.J_M * (2 * math.pi * hi) ** 2 * 100 * q
        )
        log = identify.synth_log(
            p, sample_time=T, duration=duration, band_Hz=(lo, hi), amplitude=amplitude,
            delay_samples=delay, encoder_counts=counts, angle_noise=angle_noise,
            gravity=args.gravity, seed=args.seed,
        )  # fmt: skip
        comment += (
            f"\nchirp {lo:g}–{hi:g} Hz, {amplitude:.4g} N·m, {delay} sample(s) delay, "
            f"{counts} counts/rev"
        )
        text = identify.log_csv(log, comment=comment)
        if not all(np.all(np.isfinite(c)) for c in (log.T_M, log.theta_M)):
            raise InputError("--amplitude", amplitude, "the simulated log is not finite")
    atomic_write_bytes(Path(args.out), text.encode("utf-8"))
    print(f"wrote {args.out}", file=sys.stderr)
    return 0
