"""Robot studies: several joints in one TOML file, each run as its own :class:`Study`.

A robot file has a top-level ``name``, shared ``[implementation]`` and ``[tuning]`` tables and
one ``[[joint]]`` entry per joint::

    name = "leg"
    [implementation]
    sample_time = 1e-4
    [tuning]
    max_Ms = 2.0

    [[joint]]
    name = "knee"
    [joint.plant]
    J_M = 4e-5
    ...
    [joint.uncertainty]          # optional
    J_L = [0.05, 0.3]
    [joint.implementation]       # optional: overrides the shared table key by key
    delay_samples = 2
    [joint.tuning]               # optional: overrides the shared table key by key
    bins = 2
    [joint.posture]              # optional: J_L against posture
    angle_deg = [0, 45, 90]
    J_L = [0.05, 0.12, 0.3]

A posture table gives the joint's J_L range, ``[min(J_L), max(J_L)]`` (then
``[joint.uncertainty]`` must not give J_L too), and, when neither ``[tuning]`` table gives
``bins``, the number of schedule bins: one per interval between neighbouring distinct J_L
values of the table, at most :data:`MAX_BINS` (the limit of ``bins``). The bins themselves are
geometric over the range, as for every study (:func:`srcdob.optimise.config.geometric_bins`).

Each joint's merged tables go through :func:`srcdob.params.parse_study`; an error names the
joint, ``joint[knee].plant.K = -1.0: must be > 0`` (a bad value of a shared table is named as
it is, ``implementation.sample_time = …``). The ``[tuning]`` keys are checked when the joints
are run (the tuner's own checks, with the same names).

>>> robot = load_robot(example_path())
>>> [name for name, _ in robot.joints]
['hip', 'knee', 'ankle']
>>> robot.postures["hip"].J_L_range, robot.study("hip").tuning["bins"]
((0.25, 0.6), 4)
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from srcdob import validate
from srcdob.errors import InputError
from srcdob.params import (
    Implementation,
    Study,
    check_name,
    loads_toml,
    parse_study,
    unknown_key,
)

__all__ = [
    "JOINT_KEYS",
    "MAX_BINS",
    "MAX_JOINTS",
    "POSTURE_KEYS",
    "ROBOT_KEYS",
    "Posture",
    "Robot",
    "c_identifier",
    "example_path",
    "is_robot_file",
    "load_config",
    "load_robot",
    "parse_robot",
]

ROBOT_KEYS = ("name", "implementation", "tuning", "joint")
JOINT_KEYS = ("name", "plant", "uncertainty", "implementation", "tuning", "posture", "source")
POSTURE_KEYS = ("angle_deg", "J_L")
MAX_JOINTS = 64
MAX_BINS = 64  # the upper limit of [tuning] bins (srcdob.optimise.config.TuningSpec)
# a joint name is its output folder and (with '-' as '_') part of C identifiers
_JOINT_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")
# names the robot's own outputs use at the top of --out
_RESERVED = ("report",)


def example_path() -> Path:
    """The example robot file shipped with the package: the paper's three-joint leg
    (``srcdob run --config "$(python -c 'import srcdob.robot as r; print(r.example_path())')"``).
    """
    return Path(str(resources.files("srcdob").joinpath("data/leg.toml")))


def is_robot_file(data: Mapping[str, Any]) -> bool:
    """Whether a parsed TOML file is a robot file: it has ``[[joint]]`` entries.

    >>> is_robot_file({"joint": [{"name": "knee"}]}), is_robot_file({"plant": {}})
    (True, False)
    """
    return "joint" in data


def c_identifier(name: str) -> str:
    """A joint name as it appears in C identifiers (``-`` becomes ``_``).

    >>> c_identifier("left-knee")
    'left_knee'
    """
    return name.replace("-", "_")


@dataclass(frozen=True)
class Posture:
    """A joint's load inertia against posture: ``angle_deg[k]`` (degrees, increasing) and
    ``J_L[k]`` (kg·m²)."""

    angle_deg: tuple[float, ...]
    J_L: tuple[float, ...]

    @property
    def J_L_range(self) -> tuple[float, float]:
        """``(min J_L, max J_L)``: the joint's J_L range."""
        return (min(self.J_L), max(self.J_L))

    @property
    def intervals(self) -> int:
        """The number of intervals between neighbouring distinct J_L values."""
        return len(set(self.J_L)) - 1

    @property
    def bins(self) -> int:
        """The schedule bins the table gives: one per interval, at most :data:`MAX_BINS`."""
        return min(self.intervals, MAX_BINS)

    def as_dict(self) -> dict[str, Any]:
        return {"angle_deg": list(self.angle_deg), "J_L": list(self.J_L)}


@dataclass(frozen=True)
class Robot:
    """A robot study: its ``name``, the ``(joint name, study)`` pairs in file order, the
    joints' posture tables (by joint name), and for each joint the notes of what its study
    took from the robot file (e.g. bins from the posture table)."""

    name: str
    joints: tuple[tuple[str, Study], ...]
    postures: Mapping[str, Posture] = field(default_factory=dict)
    notes: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    # each joint's own [tuning] keys (to name a bad tuning value: joint[...] or the shared one)
    own_tuning: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    # the robot file as it was read, once (None: made in code)
    text: str | None = field(default=None, compare=False, repr=False)

    def study(self, name: str) -> Study:
        """The study of joint ``name``."""
        for joint, study in self.joints:
            if joint == name:
                return study
        raise InputError("joint", name, f"no such joint in robot {self.name!r}")

    def field_name(self, joint: str, err: InputError) -> InputError:
        """``err`` (from checking joint's merged study) with its field named as in the file:
        ``joint[knee].tuning.max_Ms``, or ``tuning.max_Ms`` when the shared table gave it."""
        parts = err.field.split(".")
        if (
            parts[0] == "tuning"
            and len(parts) > 1
            and parts[1] not in self.own_tuning.get(joint, ())
        ):
            return err
        return InputError(f"joint[{joint}].{err.field}", err.value, err.problem)


def _table(name: str, value: object) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise InputError(name, "{…}" if isinstance(value, list) else value, "must be a table")
    return value


def _posture(where: str, value: object) -> Posture:
    table = _table(where, value)
    for key in table:
        if key not in POSTURE_KEYS:
            raise unknown_key(where, key, POSTURE_KEYS, table[key])
    columns: dict[str, tuple[float, ...]] = {}
    for key in POSTURE_KEYS:
        name = f"{where}.{key}"
        if key not in table:
            raise InputError(name, None, "missing")
        raw = table[key]
        if not isinstance(raw, list) or len(raw) < 2:
            raise InputError(name, raw, "must be a list of at least 2 numbers")
        check = validate.positive if key == "J_L" else validate.number
        columns[key] = tuple(check(f"{name}[{k}]", v) for k, v in enumerate(raw))
    angles, inertia = columns["angle_deg"], columns["J_L"]
    if len(angles) != len(inertia):
        raise InputError(
            f"{where}.J_L", list(inertia), f"must have as many values as angle_deg ({len(angles)})"
        )
    for k in range(1, len(angles)):
        if not angles[k] > angles[k - 1]:
            raise InputError(f"{where}.angle_deg", list(angles), "must increase strictly")
    if min(inertia) == max(inertia):
        raise InputError(f"{where}.J_L", list(inertia), "must vary with posture (min = max)")
    return Posture(angles, inertia)


def _joint_name(k: int, entry: Mapping[str, Any], seen: dict[str, str]) -> str:
    where = f"joint[{k}].name"
    if "name" not in entry:
        raise InputError(where, None, "missing")
    name = entry["name"]
    if not isinstance(name, str) or not _JOINT_NAME.fullmatch(name):
        raise InputError(
            where,
            name,
            "must be a letter then up to 63 letters, digits, '_' or '-' (it names the joint's "
            "output folder and C struct)",
        )
    if name.lower() in _RESERVED:
        raise InputError(where, name, "is reserved (the robot report's own folder)")
    key = c_identifier(name).lower()
    if key in seen:
        raise InputError(where, name, f"duplicate joint name (as {seen[key]!r} before it)")
    seen[key] = name
    return name


def parse_robot(data: Mapping[str, Any]) -> Robot:
    """Validate a robot file given as a mapping (the parsed TOML)."""
    for key in data:
        if key not in ROBOT_KEYS:
            raise unknown_key("", key, ROBOT_KEYS, data[key])
    name = check_name("name", data.get("name", "robot"))
    shared_impl = _table("implementation", data.get("implementation", {}))
    shared_tuning = _table("tuning", data.get("tuning", {}))
    Implementation.from_mapping(shared_impl)  # a bad shared value is named as it is
    entries = data.get("joint")
    if not isinstance(entries, list) or not all(isinstance(e, Mapping) for e in entries):
        raise InputError("joint", "{…}", "must be an array of tables [[joint]]")
    if not 1 <= len(entries) <= MAX_JOINTS:
        raise InputError("joint", f"{len(entries)} entries", f"must have 1 to {MAX_JOINTS} joints")
    seen: dict[str, str] = {}
    joints: list[tuple[str, Study]] = []
    postures: dict[str, Posture] = {}
    notes: dict[str, tuple[str, ...]] = {}
    own: dict[str, tuple[str, ...]] = {}
    for k, entry in enumerate(entries):
        joint = _joint_name(k, entry, seen)
        where = f"joint[{joint}]"
        for key in entry:
            if key not in JOINT_KEYS:
                raise unknown_key(where, key, JOINT_KEYS, entry[key])
        tables = {
            key: _table(f"{where}.{key}", entry[key])
            for key in ("plant", "uncertainty", "implementation", "tuning", "source")
            if key in entry
        }
        if "plant" not in tables:
            raise InputError(f"{where}.plant", None, "missing")
        tuning = {**shared_tuning, **tables.get("tuning", {})}
        uncertainty = dict(tables.get("uncertainty", {}))
        joint_notes: list[str] = []
        if "posture" in entry:
            posture = _posture(f"{where}.posture", entry["posture"])
            if "J_L" in uncertainty:
                raise InputError(
                    f"{where}.uncertainty.J_L",
                    uncertainty["J_L"],
                    "not with [joint.posture]: the posture table gives the J_L range",
                )
            uncertainty["J_L"] = list(posture.J_L_range)
            postures[joint] = posture
            lo, hi = posture.J_L_range
            joint_notes.append(f"J_L range [{lo:g}, {hi:g}] from the posture table")
            if "bins" not in tuning:
                tuning["bins"] = posture.bins
                joint_notes.append(
                    f"bins = {posture.bins} from the posture table (one per J_L interval, at "
                    f"most {MAX_BINS})"
                )
        merged: dict[str, Any] = {
            "name": joint,
            "plant": tables["plant"],
            "implementation": {**shared_impl, **tables.get("implementation", {})},
            "tuning": tuning,
        }
        if uncertainty:
            merged["uncertainty"] = uncertainty
        if "source" in tables:
            merged["source"] = tables["source"]
        try:
            study = parse_study(merged)
        except InputError as err:
            parts = err.field.split(".")
            if parts[0] == "tuning" and len(parts) > 1 and parts[1] not in tables.get("tuning", {}):
                raise  # a value of the shared [tuning] table, named as it is
            raise InputError(f"{where}.{err.field}", err.value, err.problem) from None
        joints.append((joint, study))
        notes[joint] = tuple(joint_notes)
        own[joint] = tuple(tables.get("tuning", {}))
    return Robot(name, tuple(joints), postures, notes, own)


def _read(path: str | Path, field_name: str) -> tuple[dict[str, Any], str]:
    from srcdob.io import STUDY_FILE_LIMIT, read_text_file

    text = read_text_file(path, field_name, STUDY_FILE_LIMIT, "study")
    return loads_toml(text, field_name, str(path)), text


def load_robot(path: str | Path, *, field: str = "path") -> Robot:
    """Load a robot file (:func:`example_path` for the shipped leg); errors name ``field``."""
    data, text = _read(path, field)
    if not is_robot_file(data):
        raise InputError(field, str(path), "not a robot file (it has no [[joint]] entries)")
    return replace(parse_robot(data), text=text)


def load_config(path: str | Path | None, *, field: str = "path") -> Study | Robot:
    """A study file, a robot file (one with ``[[joint]]``), or with ``None`` the built-in
    knee study; errors name ``field`` (the command line passes ``--config``)."""
    from srcdob.params import load_study

    if path is None:
        return load_study(None)
    data, text = _read(path, field)
    if is_robot_file(data):
        return replace(parse_robot(data), text=text)
    return replace(parse_study(data), text=text)
