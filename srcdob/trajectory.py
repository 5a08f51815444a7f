"""Reference trajectories: minimum-jerk segments, the built-in knee step cycle, and CSV input.

The built-in trajectory stands in for the "real reference of a humanoid robot's step" of
section V-C (Figs. 13 and 14), which the paper does not print.  It is synthetic and documented
in :func:`knee_step_trajectory`: the leg is first taken to an initial posture, then two steps of
knee flexion and extension are made, every move a minimum-jerk segment (smooth position,
velocity and acceleration).  The simultaneous hip and ankle motion of the paper is modelled as a
load-side reaction torque on the knee, :func:`hip_reaction_torque`.

A user's trajectory comes from a CSV file with columns ``t`` (s) and ``theta_L_ref`` (rad),
sampled uniformly at the controller's sample time (:func:`load_trajectory_csv`).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from srcdob import validate
from srcdob.arrays import FloatArray
from srcdob.errors import InputError

__all__ = [
    "Segment",
    "Trajectory",
    "hip_reaction_torque",
    "knee_step_segments",
    "knee_step_trajectory",
    "load_trajectory_csv",
    "minimum_jerk",
    "parse_trajectory_csv",
    "piecewise_minimum_jerk",
]


# |θ_L^ref| of a trajectory file at most (about 160 000 turns of the joint)
MAX_REFERENCE_ANGLE = 1e6

# relative tolerance on the sample interval of a CSV trajectory (clock jitter in logged files)
_DT_RTOL = 1e-6


def minimum_jerk(tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Minimum-jerk blend ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`` on ``τ ∈ [0, 1]`` and its derivatives.

    Returns ``(s, ds/dτ, d²s/dτ²)``; ``τ`` is clipped to ``[0, 1]`` so the blend holds its end
    values outside the segment.

    >>> s, ds, dds = minimum_jerk(np.array([0.0, 0.5, 1.0]))
    >>> s.tolist(), ds.tolist()
    ([0.0, 0.5, 1.0], [0.0, 1.875, 0.0])
    >>> bool(np.all(dds == 0.0))  # at rest at both ends, inflexion at τ = 1/2 (τ = 1 gives −0.0)
    True
    """
    x = np.clip(np.asarray(tau, dtype=float), 0.0, 1.0)
    s = x**3 * (10.0 - 15.0 * x + 6.0 * x**2)
    ds = 30.0 * x**2 * (1.0 - x) ** 2
    dds = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
    return s, ds, dds


@dataclass(frozen=True)
class Segment:
    """A minimum-jerk move to ``target`` (rad) from ``start`` (s) lasting ``duration`` (s)."""

    start: float
    duration: float
    target: float

    def __post_init__(self) -> None:
        for name in ("start", "duration", "target"):  # first: is each a finite number?
            validate.number(name, getattr(self, name))
        checks = (validate.nonnegative, validate.positive, validate.number)
        for name, check in zip(("start", "duration", "target"), checks, strict=True):
            object.__setattr__(self, name, check(name, getattr(self, name)))


def piecewise_minimum_jerk(
    t: FloatArray, segments: tuple[Segment, ...], initial: float = 0.0
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Position, velocity and acceleration of consecutive minimum-jerk moves (segments in order)."""
    pos = np.full_like(np.asarray(t, dtype=float), initial)
    vel = np.zeros_like(pos)
    acc = np.zeros_like(pos)
    level = initial
    end = 0.0
    for k, seg in enumerate(segments):
        if seg.start < end:
            raise InputError(f"segments[{k}].start", seg.start, "overlaps the previous segment")
        s, ds, dds = minimum_jerk((t - seg.start) / seg.duration)
        step = seg.target - level
        pos += step * s
        vel += step * ds / seg.duration
        acc += step * dds / seg.duration**2
        level = seg.target
        end = seg.start + seg.duration
    return pos, vel, acc


def knee_step_segments(
    posture: float = 0.3, flexion: float = 0.5, step_period: float = 1.0
) -> tuple[Segment, ...]:
    """The moves of the built-in knee cycle (see :func:`knee_step_trajectory`)."""
    moves = [Segment(0.2, 0.8, posture)]  # initial posture
    start = 1.5
    for _ in range(2):  # two steps: flexion (swing), extension (stance)
        half = 0.4 * step_period
        moves.append(Segment(start, half, posture + flexion))
        moves.append(Segment(start + half + 0.05 * step_period, half, posture))
        start += step_period + 0.3
    return tuple(moves)


def hip_reaction_torque(
    t: FloatArray, amplitude: float = 0.4, coupling_inertia: float = 1.0
) -> FloatArray:
    """Load-side reaction torque on the knee from the hip moving with the steps (N·m, opposing).

    The hip swings by ``amplitude`` rad forward and back in the same minimum-jerk timing as the
    knee flexion; the reaction on the knee is modelled as ``d_L = J_c θ̈_hip`` with a coupling
    inertia ``J_c = coupling_inertia`` kg·m² (an order of magnitude for a shank and foot about
    the knee).  A crude stand-in for the simultaneous hip/ankle motion of section V-C.
    """
    # the step moves alternate flexion (odd index) and extension (even index) after the posture
    hip = tuple(
        Segment(seg.start, seg.duration, amplitude if k % 2 == 1 else 0.0)
        for k, seg in enumerate(knee_step_segments())
        if k > 0
    )
    _, _, acc = piecewise_minimum_jerk(t, hip, 0.0)
    return np.asarray(coupling_inertia * acc, dtype=float)


def knee_step_trajectory(sample_time: float, duration: float = 4.5) -> Trajectory:
    """The built-in synthetic humanoid-step knee reference (Figs. 13, 14), sampled at ``T_s``.

    Timeline (load angle, rad): hold 0 for 0.2 s; minimum-jerk move to the initial posture
    0.3 rad over 0.8 s; then two steps, each a flexion to 0.8 rad over 0.4 s, a 0.05 s pause and
    an extension back to 0.3 rad over 0.4 s, steps starting at 1.5 s and 2.8 s; hold until
    ``duration``.  Peak load speed ≈ 2.3 rad/s, peak acceleration ≈ 18 rad/s².
    """
    t = _grid(sample_time, duration)
    pos, _, _ = piecewise_minimum_jerk(t, knee_step_segments(), 0.0)
    return Trajectory(t=t, theta_L_ref=pos, source="built-in knee step cycle")


def _grid(sample_time: float, duration: float) -> FloatArray:
    sample_time = validate.positive("sample_time", sample_time, reason="must be > 0")
    duration = validate.positive("duration", duration, reason="must be > 0")
    steps = round(duration / sample_time)
    return np.arange(steps + 1, dtype=float) * sample_time


@dataclass(frozen=True)
class Trajectory:
    """A load-angle reference ``theta_L_ref`` (rad) on uniform sample times ``t`` (s)."""

    t: FloatArray
    theta_L_ref: FloatArray
    source: str = ""

    def __post_init__(self) -> None:
        # read-only copies: the caller's arrays are neither shared nor frozen
        t = validate.array("t", self.t, finite=False)
        ref = validate.array("theta_L_ref", self.theta_L_ref, finite=False)
        if t.ndim != 1 or t.size < 2:
            raise InputError("t", t.size, "needs at least two samples")
        if ref.shape != t.shape:
            raise InputError("theta_L_ref", ref.shape, f"length differs from t ({t.size})")
        for name, arr in (("t", t), ("theta_L_ref", ref)):
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise InputError(name, arr[bad[0]], f"not finite at data row {bad[0] + 1}")
        steps = np.diff(t)
        if np.any(steps <= 0):
            k = int(np.flatnonzero(steps <= 0)[0])
            raise InputError("t", t[k + 1], f"times not increasing at data row {k + 2}")
        dt = (t[-1] - t[0]) / (t.size - 1)
        uneven = np.abs(steps - dt) > _DT_RTOL * dt + 1e-12
        if np.any(uneven):
            k = int(np.flatnonzero(uneven)[0])
            raise InputError("t", t[k + 1], f"times not uniformly spaced at data row {k + 2}")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "theta_L_ref", ref)

    @property
    def sample_time(self) -> float:
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    def check_sample_time(self, sample_time: float) -> None:
        """Raise :class:`InputError` when the trajectory is not sampled at ``sample_time``."""
        if abs(self.sample_time - sample_time) > _DT_RTOL * sample_time:
            raise InputError(
                "trajectory sample interval",
                self.sample_time,
                f"differs from the controller's sample time {sample_time:g} s",
            )


def parse_trajectory_csv(text: str, source: str = "<text>") -> Trajectory:
    """Parse CSV text with a header holding columns ``t`` and ``theta_L_ref`` (others ignored)."""
    reader = csv.reader(io.StringIO(text))
    rows = [row for row in reader if row and any(cell.strip() for cell in row)]
    if not rows:
        raise InputError("trajectory", source, "empty file")
    header = [cell.strip() for cell in rows[0]]
    for column in ("t", "theta_L_ref"):
        if column not in header:
            raise InputError("trajectory", source, f"missing column {column!r}")
    it, ir = header.index("t"), header.index("theta_L_ref")
    values = np.empty((len(rows) - 1, 2))
    for k, row in enumerate(rows[1:]):
        for j, (column, index) in enumerate((("t", it), ("theta_L_ref", ir))):
            cell = row[index].strip() if index < len(row) else ""
            try:
                values[k, j] = float(cell)
            except ValueError:
                raise InputError(column, cell, f"not a number at data row {k + 1}") from None
            if not math.isfinite(values[k, j]):
                raise InputError(column, cell, f"not finite at data row {k + 1}")
            if j == 1 and abs(values[k, j]) > MAX_REFERENCE_ANGLE:
                raise InputError(
                    column,
                    cell,
                    f"beyond ±{MAX_REFERENCE_ANGLE:g} rad at data row {k + 1} (the largest "
                    "reference angle srcdob simulates: its squared errors must stay finite)",
                )
    return Trajectory(t=values[:, 0], theta_L_ref=values[:, 1], source=source)


def load_trajectory_csv(
    path: str | Path, sample_time: float | None = None, *, field: str = "path"
) -> Trajectory:
    """Read a trajectory CSV; with ``sample_time``, also check it is sampled at that rate.
    Errors about the file name ``field`` (the command line passes ``--trajectory``)."""
    from srcdob.io import TRAJECTORY_FILE_LIMIT, read_text_file

    text = read_text_file(path, field, TRAJECTORY_FILE_LIMIT, "trajectory file")
    trajectory = parse_trajectory_csv(text, source=str(path))
    if sample_time is not None:
        trajectory.check_sample_time(sample_time)
    return trajectory
