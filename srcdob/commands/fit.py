"""``srcdob fit``: the two-inertia parameters of a joint from its measured frequency response or
an excitation log (see :mod:`srcdob.identify` for the formats, :mod:`srcdob.spectral` for a
log's estimate, :mod:`srcdob.optimise.fit` for the method). Exit 0 with ``study.toml``,
``fit.json`` and the figure when the fit passes its self-check; exit 1 with what failed and what
to try, ``fit.json`` and the figure but no ``study.toml``, when it does not (or when too few
coherent points are left, or the fitted plant makes no valid study); exit 2 for bad input."""

from __future__ import annotations

import argparse
import math
import sys
import unicodedata
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

from srcdob.commands import add_formats_argument, formats_from_args
from srcdob.errors import CheckFailed, InputError
from srcdob.io import staged_output
from srcdob.validate import interval, nonnegative, positive, within

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

    from srcdob.identify import FrequencyData

__all__ = ["FLAGS", "add_arguments", "check_name", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "data",
        metavar="DATA",
        help="CSV: a frequency response (freq_Hz, mag_dB, phase_deg | real, imag[, coherence]) "
        "or a time log (t, T_M, theta_M[, theta_L][, excitation])",
    )
    parser.add_argument("--gear-ratio", type=float, required=True, metavar="N", help="gear ratio n")
    parser.add_argument(
        "--band", type=float, nargs=2, metavar=("LO", "HI"), default=None,
        help="fit only the points from LO to HI Hz (default: all)",
    )  # fmt: skip
    parser.add_argument(
        "--exclude", type=float, nargs=2, metavar=("LO", "HI"), action="append", default=[],
        help="leave out the points from LO to HI Hz (e.g. a band distorted by gravity or "
        "friction); may be repeated",
    )  # fmt: skip
    parser.add_argument(
        "--down-weight", type=float, nargs=3, metavar=("LO", "HI", "FACTOR"), action="append",
        default=[], help="multiply the weights of the points from LO to HI Hz by FACTOR, in "
        "(0, 1]; may be repeated",
    )  # fmt: skip
    parser.add_argument(
        "--delay", type=float, default=None, metavar="S",
        help="the transport delay in s (default: estimated)",
    )  # fmt: skip
    parser.add_argument(
        "--sample-time", type=float, default=None, metavar="S",
        help="sampling of a frequency response measured by a drive, for the zero-order hold "
        "in the model (default: none; a log's own sampling, its t column, is always used)",
    )  # fmt: skip
    parser.add_argument(
        "--min-coherence", type=float, default=0.5, metavar="C",
        help="leave out points whose coherence, with their neighbours' response in place of "
        "their own (which holds their noise), is below C (default 0.5)",
    )  # fmt: skip
    parser.add_argument(
        "--coherence-apart", action="store_true",
        help="a frequency response's coherence column was not computed from the same "
        "averages as its response (smoothed, theoretical, another run's): weight and select "
        "by it as it is (default: it is the H1 coherence of the same averages, which holds "
        "each point's own |H|, and srcdob takes that out)",
    )  # fmt: skip
    parser.add_argument(
        "--segment", type=int, default=None, metavar="N",
        help="samples per Welch segment of a log's H1 estimate (default: about an eighth)",
    )  # fmt: skip
    parser.add_argument("--name", default="fit", help="name of the study written (default: fit)")
    parser.add_argument(
        "--out", metavar="DIR", default="fit", help="directory to write into (default: fit)"
    )
    add_formats_argument(parser)


# the library's parameter names -> this command's flags (srcdob.cli renames errors through it)
FLAGS = {
    "n": "--gear-ratio",
    "delay": "--delay",
    "sample_time": "--sample-time",
    "segment": "--segment",
    "band": "--band",
    "exclude": "--exclude",
    "min_coherence": "--min-coherence",
    "point_weight": "--down-weight",
}
_NAME_LIMIT = 200


def check_name(name: str) -> str:
    """``--name``: a non-empty name of at most 200 characters, none of them a control,
    format or unassigned character (the study file escapes the rest)."""
    bad = [
        ch
        for ch in name
        if unicodedata.category(ch)[0] == "C" or unicodedata.category(ch) in ("Zl", "Zp")
    ]
    if not name.strip() or bad or len(name) > _NAME_LIMIT:
        raise InputError(
            "--name", name, f"must be a non-empty name of at most {_NAME_LIMIT} characters "
            "without control characters",
        )  # fmt: skip
    return name


def _factor(freq_Hz: NDArray[np.float64], down_weight: list[list[float]]) -> NDArray[np.float64]:
    """The weight factor per point of the ``--down-weight`` bands."""
    import numpy as np

    factor = np.ones(freq_Hz.size)
    for lo, hi, scale in down_weight:
        factor[(freq_Hz >= lo) & (freq_Hz <= hi)] *= scale
    return factor


def _chosen(
    data: FrequencyData, band: tuple[float, float] | None,
    exclude: tuple[tuple[float, float], ...], min_coherence: float,
) -> FrequencyData:  # fmt: skip
    """The points to fit; too few coherent ones is data that explain nothing (exit 1), too
    few in the bands asked for is bad input (exit 2)."""
    from srcdob.identify import select_band

    try:
        return select_band(data, band, exclude, min_coherence)
    except InputError as err:
        if err.field != "min_coherence":
            raise
        raise CheckFailed(
            f"too few coherent points to fit ({err.problem}; coherence at least "
            f"{min_coherence:g}): the log's torque does not explain its angle; excite more "
            "(a larger amplitude, a longer log) or lower --min-coherence"
        ) from None


def run(args: argparse.Namespace) -> int:
    from srcdob.identify import h1_estimate, load_file
    from srcdob.optimise.fit import FitSettings, finer_segment, fit_frequency_response
    from srcdob.reports.fit_outputs import fit_text, study_toml, write_fit

    n = within("--gear-ratio", args.gear_ratio, 1e-3, 1e6,
               reason="must be a finite number in [0.001, 1e+06]")  # fmt: skip
    if args.delay is not None:
        nonnegative("--delay", args.delay, reason="must be a finite number >= 0 (s)")
    if args.sample_time is not None:
        positive("--sample-time", args.sample_time, reason="must be a finite number > 0 (s)")
    within("--min-coherence", args.min_coherence, 0.0, 1.0)
    name = check_name(args.name)
    formats = formats_from_args(args)
    for lo, hi, scale in args.down_weight:
        interval("--down-weight", lo, hi, sign="nonnegative")
        within("--down-weight", scale, 0.0, 1.0, low_open=True,
               reason="FACTOR must be in (0, 1]")  # fmt: skip
    data, log = load_file(args.data, args.segment)
    if log is not None and args.sample_time is not None:
        print("warning: --sample-time ignored: a log's own sampling is used", file=sys.stderr)
    if args.coherence_apart:
        if log is not None or data.coherence is None:
            raise InputError(
                "--coherence-apart", True,
                "applies to a frequency response's coherence column, and "
                + ("a log's coherence is computed from the log" if log is not None
                   else f"{args.data} has none"),
            )  # fmt: skip
        data = replace(data, coherence_apart=True)
    band = None if args.band is None else (args.band[0], args.band[1])
    exclude = tuple((lo, hi) for lo, hi in args.exclude)
    chosen = _chosen(data, band, exclude, args.min_coherence)
    factor = _factor(chosen.freq_Hz, args.down_weight)
    settings = FitSettings(
        data_kind=data.kind,
        band_Hz=band,
        exclude_Hz=exclude,
        down_weight=tuple((lo, hi, scale) for lo, hi, scale in args.down_weight),
        min_coherence=args.min_coherence,
        coherence_apart=args.coherence_apart,
        delay_given_s=args.delay,
        sample_time_given_s=args.sample_time,
        points_read=int(data.freq_Hz.size),
        welch_averages=data.averages,
        segment=args.segment,
    )
    sample_time = None if log is not None else args.sample_time  # a log's: its t column
    result = fit_frequency_response(
        chosen, n, delay=args.delay, sample_time=sample_time, settings=settings,
        point_weight=factor,
    )  # fmt: skip
    if log is not None and args.segment is None and data.estimator == "H1":
        # an open-loop log whose modes are narrow for its bins: once more with longer segments
        # (an estimate under feedback keeps its averages: it needs them)
        default = 2 ** round(math.log2(log.t.size / 8))
        longer = finer_segment(result, log.t.size, default)
        if longer is not None:
            data = h1_estimate(log, longer)
            chosen = _chosen(data, band, exclude, args.min_coherence)
            factor = _factor(chosen.freq_Hz, args.down_weight)
            settings = replace(settings, segment=longer, welch_averages=data.averages,
                               points_read=int(data.freq_Hz.size))  # fmt: skip
            result = fit_frequency_response(
                chosen, n, delay=args.delay, sample_time=sample_time, settings=settings,
                point_weight=factor,
            )  # fmt: skip
    data_name = Path(args.data).name
    study, unusable = None, None
    if result.check.passed:
        try:
            study = study_toml(result, data_name, name)
        except InputError as err:  # e.g. modes the study's sample time cannot resolve
            unusable = str(err)
    with staged_output(args.out) as stage:
        write_fit(stage, result, data_name, formats, study)
    print(fit_text(result))
    print(f"wrote {', '.join(stage.names)} to {Path(args.out).as_posix()}", file=sys.stderr)
    for note in result.warnings:
        print(f"warning: {note}", file=sys.stderr)
    if unusable is not None:
        raise CheckFailed(
            f"the fitted plant makes no valid study, so no study.toml is written ({unusable}); "
            "fit.json and the figure show the fit"
        )
    if not result.check.passed:
        failed = "; ".join(o.detail for o in result.check.failures)
        raise CheckFailed(
            f"the fitted model does not explain the data, so no study.toml is proposed "
            f"({failed}); try: {'; '.join(result.check.advice)} (fit.json and the figure show "
            "the fit)"
        )
    return 0
