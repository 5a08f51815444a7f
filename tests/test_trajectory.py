"""Tests of srcdob.trajectory: minimum-jerk segments, the knee cycle, CSV input and validation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from srcdob.errors import InputError
from srcdob.trajectory import (
    Segment,
    Trajectory,
    hip_reaction_torque,
    knee_step_trajectory,
    load_trajectory_csv,
    minimum_jerk,
    parse_trajectory_csv,
    piecewise_minimum_jerk,
)

TS = 1e-4


def test_minimum_jerk_derivatives_match_finite_differences() -> None:
    tau = np.linspace(0.0, 1.0, 20001)
    s, ds, dds = minimum_jerk(tau)
    assert_allclose(np.gradient(s, tau), ds, atol=1e-6)
    assert_allclose(np.gradient(ds, tau), dds, atol=2e-3)
    # boundary conditions of a rest-to-rest move: position 0 -> 1, velocity and acceleration 0
    assert_allclose([s[0], s[-1], ds[0], ds[-1], dds[0], dds[-1]], [0, 1, 0, 0, 0, 0], atol=1e-12)


def test_piecewise_moves_reach_each_target_and_hold() -> None:
    t = np.arange(0.0, 3.0, 1e-4)
    segments = (Segment(0.5, 0.5, 1.0), Segment(2.0, 0.5, -0.5))
    pos, vel, acc = piecewise_minimum_jerk(t, segments, initial=0.2)
    assert_allclose(pos[t < 0.5], 0.2, atol=1e-15)
    assert_allclose(pos[(t > 1.0) & (t < 2.0)], 1.0, atol=1e-12)
    assert_allclose(pos[t > 2.5], -0.5, atol=1e-12)
    assert_allclose(np.gradient(pos, t), vel, atol=2e-3)
    # the jerk jumps at segment ends (720 rad/s³ here): central differences err by ~h·jerk/2
    assert_allclose(np.gradient(vel, t), acc, atol=0.05)


def test_overlapping_segments_are_refused() -> None:
    with pytest.raises(InputError, match="overlaps"):
        piecewise_minimum_jerk(np.zeros(3), (Segment(0.0, 1.0, 1.0), Segment(0.5, 1.0, 0.0)))


@pytest.mark.parametrize(
    ("start", "duration", "target", "field"),
    [(-1.0, 1.0, 0.0, "start"), (0.0, 0.0, 0.0, "duration"), (0.0, 1.0, float("nan"), "target")],
    ids=["negative-start", "zero-duration", "nan-target"],
)
def test_segment_validation(start: float, duration: float, target: float, field: str) -> None:
    with pytest.raises(InputError) as err:
        Segment(start, duration, target)
    assert err.value.field == field


def test_knee_cycle_shape() -> None:
    traj = knee_step_trajectory(TS)
    assert traj.t[0] == 0.0
    assert_allclose(traj.t[-1], 4.5, rtol=1e-12)
    assert_allclose(traj.sample_time, TS, rtol=1e-9)
    ref = traj.theta_L_ref
    assert_allclose([ref.min(), ref.max(), ref[-1]], [0.0, 0.8, 0.3], atol=1e-9)
    # two steps: the reference crosses 0.55 rad upwards exactly twice
    crossings = np.flatnonzero((ref[:-1] < 0.55) & (ref[1:] >= 0.55))
    assert crossings.size == 2
    speed = np.abs(np.diff(ref)) / TS
    assert 2.0 < speed.max() < 2.6  # documented ≈ 2.3 rad/s


def test_hip_reaction_torque_is_smooth_and_zero_mean() -> None:
    t = np.arange(0.0, 4.5, TS)
    d = hip_reaction_torque(t, amplitude=0.4, coupling_inertia=1.0)
    assert_allclose(d[t < 1.5], 0.0, atol=1e-15)
    # the acceleration of rest-to-rest moves integrates to zero velocity
    assert abs(np.sum(d) * TS) < 1e-6
    assert 5.0 < np.abs(d).max() < 20.0


def test_csv_round_trip() -> None:
    t = np.arange(5) * TS
    rows = "".join(f"{float(a)!r},{0.1 * i!r},x\n" for i, a in enumerate(t))
    text = "t,theta_L_ref,extra\n" + rows
    traj = parse_trajectory_csv(text)
    assert_allclose(traj.t, t, rtol=0, atol=0)
    assert_allclose(traj.theta_L_ref, 0.1 * np.arange(5), rtol=1e-15)
    traj.check_sample_time(TS)


_GOOD = [f"{k * TS!r},{0.01 * k}" for k in range(6)]


def _csv(rows: list[str], header: str = "t,theta_L_ref") -> str:
    return "\n".join([header, *rows]) + "\n"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        (_csv(_GOOD, "time,theta_L_ref"), "missing column 't'"),
        (_csv(_GOOD, "t,theta"), "missing column 'theta_L_ref'"),
        ("", "empty file"),
        (_csv([*_GOOD[:3], "0.0003,nan", *_GOOD[4:]]), "not finite at data row 4"),
        (_csv([*_GOOD[:3], "0.0003,abc"]), "not a number at data row 4"),
        (_csv([_GOOD[0], _GOOD[2], _GOOD[1], *_GOOD[3:]]), "not increasing"),
        (_csv([*_GOOD[:3], "0.00035,0.03"]), "not uniformly spaced"),
        (_csv(_GOOD[:1]), "at least two samples"),
    ],
    ids=["no-t", "no-theta", "empty", "nan", "text", "unsorted", "non-uniform", "one-row"],
)
def test_bad_csv_names_the_problem(text: str, match: str) -> None:
    with pytest.raises(InputError, match=match):
        parse_trajectory_csv(text)


def test_sample_rate_mismatch(tmp_path: Path) -> None:
    path = tmp_path / "traj.csv"
    rows = [f"{k * 2e-4!r},0.0" for k in range(4)]
    path.write_text(_csv(rows), encoding="utf-8")
    assert_allclose(load_trajectory_csv(path).sample_time, 2e-4, rtol=1e-12)
    with pytest.raises(InputError, match="differs from the controller's sample time"):
        load_trajectory_csv(path, sample_time=TS)


def test_missing_file_is_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError) as err:
        load_trajectory_csv(tmp_path / "nope.csv")
    assert err.value.field == "path"
    with pytest.raises(InputError) as err:
        load_trajectory_csv(tmp_path / "nope.csv", field="--trajectory")
    assert err.value.field == "--trajectory"


def test_trajectory_arrays_are_read_only() -> None:
    traj = Trajectory(t=np.array([0.0, 1.0]), theta_L_ref=np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="read-only"):
        traj.t[0] = 5.0
