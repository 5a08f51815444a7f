"""Design sweeps: a grid of study settings, one robust tuning per grid point (``srcdob sweep``).

A grid is one or more ``--grid`` specifications, each ``KEY=VALUES``:

* ``KEY=v1,v2,…`` — the listed values;
* ``KEY=lo:hi:count`` — ``count`` values spaced linearly from ``lo`` to ``hi`` (both ends).

The tasks are the Cartesian product of the specifications in the order given (the last one
varying fastest): the *grid order*, the order of every table a sweep writes. A task is one
variant of the study with the task's settings applied, tuned with the robust design over its
J_L range only (:func:`srcdob.optimise.tune.tune_range`; no schedule, no comparison).

The keys (:data:`GRID_KEYS`) and where each goes:

* ``[implementation]``: ``sample_time`` (s), ``delay_samples``, ``observer``;
* ``[tuning]``: ``controller``, ``objective``, ``max_Ms``, ``min_disk_margin``,
  ``min_gain_margin_dB``, ``min_phase_margin_deg``, ``min_decay_rate``, ``min_damping``,
  ``horizon``, ``mix_weight``, ``motor_weight``, ``grid_points``, ``multistart``;
* ``[uncertainty]``: ``J_L_width`` = ``w ≥ 1``, the ratio ``J_L,max/J_L,min`` of a J_L range
  centred geometrically on the nominal: ``[J_Ln/√w, J_Ln·√w]`` (``w = 1``: the nominal only).

Every task's study is built and validated (the validators of the study file) before anything
is tuned: a bad value is an :class:`srcdob.errors.InputError` naming ``--grid``.  At most
:data:`MAX_TASKS` tasks.

A task's id is a stable hash of its settings and of the base study (:func:`task_id`), so that
a task file of an earlier sweep of a different study never passes for this one's.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import signal
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from srcdob.errors import CheckFailed, InputError
from srcdob.params import Implementation, Study

__all__ = [
    "GRID_KEYS",
    "KILL_ENV",
    "KILL_ONCE_ENV",
    "MAX_TASKS",
    "GridAxis",
    "SweepPlan",
    "SweepTask",
    "parse_grid",
    "plan_sweep",
    "run_task",
    "task_id",
]

MAX_TASKS = 10_000
# test-only hooks (tests/test_sweep.py): a task whose id is $SRCDOB_TEST_KILL_TASK kills the
# process that runs it (SIGKILL, as an out-of-memory killer would); with $SRCDOB_TEST_KILL_ONCE
# naming a file, only while that file does not exist (it is created just before dying)
KILL_ENV = "SRCDOB_TEST_KILL_TASK"
KILL_ONCE_ENV = "SRCDOB_TEST_KILL_ONCE"

_IMPLEMENTATION = {"sample_time": float, "delay_samples": int, "observer": str}
_TUNING = {
    "controller": str,
    "objective": str,
    "max_Ms": float,
    "min_disk_margin": float,
    "min_gain_margin_dB": float,
    "min_phase_margin_deg": float,
    "min_decay_rate": float,
    "min_damping": float,
    "horizon": float,
    "mix_weight": float,
    "motor_weight": float,
    "grid_points": int,
    "multistart": int,
}
_UNCERTAINTY = {"J_L_width": float}
# key -> (section, type)
GRID_KEYS: dict[str, tuple[str, type]] = (
    {k: ("implementation", t) for k, t in _IMPLEMENTATION.items()}
    | {k: ("tuning", t) for k, t in _TUNING.items()}
    | {k: ("uncertainty", t) for k, t in _UNCERTAINTY.items()}
)


@dataclass(frozen=True)
class GridAxis:
    """One ``--grid`` specification: its key, its values (typed) and the text it came from."""

    key: str
    values: tuple[Any, ...]
    text: str


@dataclass(frozen=True)
class SweepTask:
    """One grid point: its id, its settings (grid key → value, in grid order) and the study
    variant it tunes."""

    id: str
    index: int
    settings: Mapping[str, Any]
    study: Study


@dataclass(frozen=True)
class SweepPlan:
    """The validated tasks of a sweep, in grid order."""

    study: Study
    axes: tuple[GridAxis, ...]
    tasks: tuple[SweepTask, ...]
    study_digest: str

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(a.key for a in self.axes)


def _bad(text: str, problem: str) -> InputError:
    return InputError("grid", text, problem)


def _number(text: str, token: str, kind: type) -> Any:
    token = token.strip()
    if kind is str:
        if not token:
            raise _bad(text, "an empty value")
        return token
    try:
        value = float(token)
    except ValueError:
        raise _bad(text, f"{token!r} is not a number") from None
    if not math.isfinite(value):
        raise _bad(text, f"{token!r} is not a finite number")
    if kind is int:
        if value != int(value):
            raise _bad(text, f"{token!r} is not an integer")
        return int(value)
    return value


def parse_grid(text: str) -> GridAxis:
    """One ``KEY=v1,v2,…`` or ``KEY=lo:hi:count`` specification (values typed by key).

    >>> parse_grid("max_Ms=1.5:2.0:3").values
    (1.5, 1.75, 2.0)
    >>> parse_grid("controller=src+srcdob,pid+dob").values
    ('src+srcdob', 'pid+dob')
    >>> parse_grid("max_ms=2")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: grid = 'max_ms=2': unknown key 'max_ms'; did you mean 'max_Ms'?
    """
    if not isinstance(text, str) or "=" not in text:
        raise _bad(str(text), "must be KEY=v1,v2,… or KEY=lo:hi:count")
    key, _, rest = text.partition("=")
    key = key.strip()
    if key not in GRID_KEYS:
        lower = {k.lower(): k for k in GRID_KEYS}
        hint = f"; did you mean {lower[key.lower()]!r}?" if key.lower() in lower else ""
        raise _bad(
            text,
            f"unknown key {key!r}{hint}" + ("" if hint else f"; one of {', '.join(GRID_KEYS)}"),
        )
    kind = GRID_KEYS[key][1]
    if not rest.strip():
        raise _bad(text, "no values")
    values: tuple[Any, ...]
    if ":" in rest and kind is not str:
        parts = rest.split(":")
        if len(parts) != 3:
            raise _bad(text, "a range is lo:hi:count")
        lo = _number(text, parts[0], float)
        hi = _number(text, parts[1], float)
        count = _number(text, parts[2], int)
        if not 1 <= count <= MAX_TASKS:
            raise _bad(text, f"count must be an integer in [1, {MAX_TASKS}]")
        if count == 1:
            if lo != hi:
                raise _bad(text, "a single point needs lo = hi")
            raw = [lo]
        else:
            raw = [lo + (hi - lo) * k / (count - 1) for k in range(count)]
            raw[-1] = hi
        if kind is int:
            if any(v != int(v) for v in raw):
                raise _bad(text, f"{key} takes integers; the range gives {raw}")
            values = tuple(int(v) for v in raw)
        else:
            values = tuple(float(v) for v in raw)
    else:
        values = tuple(_number(text, token, kind) for token in rest.split(","))
    if len(set(values)) != len(values):
        raise _bad(text, "a value is repeated")
    return GridAxis(key, values, text)


def _canonical(data: Any) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def study_digest(study: Study) -> str:
    """A stable hash of everything of the study that a tuning depends on."""
    data = {
        "plant": study.plant.as_dict(),
        "uncertainty": {k: list(v) for k, v in sorted(study.uncertainty.items())},
        "implementation": study.implementation.as_dict(),
        "tuning": dict(study.tuning),
    }
    return hashlib.sha256(_canonical(data).encode()).hexdigest()[:16]


def task_id(settings: Mapping[str, Any], digest: str) -> str:
    """The id of a task: 16 hex digits of a SHA-256 of its settings and the base study's
    digest (floats by their exact ``repr``; independent of the key order)."""
    data = {"settings": {k: settings[k] for k in sorted(settings)}, "study": digest}
    return hashlib.sha256(_canonical(data).encode()).hexdigest()[:16]


def _variant(study: Study, settings: Mapping[str, Any]) -> Study:
    impl = dict(study.implementation.as_dict())
    tuning = dict(study.tuning)
    uncertainty = dict(study.uncertainty)
    for key, value in settings.items():
        section = GRID_KEYS[key][0]
        if section == "implementation":
            impl[key] = value
        elif section == "tuning":
            tuning[key] = value
        else:  # J_L_width
            width = float(value)
            if width < 1:
                raise InputError("J_L_width", value, "must be >= 1 (J_L,max / J_L,min)")
            J = study.plant.J_L
            uncertainty["J_L"] = (J / math.sqrt(width), J * math.sqrt(width))
    return Study(
        name=study.name,
        plant=study.plant,
        uncertainty=uncertainty,
        implementation=Implementation.from_mapping(impl),
        tuning=tuning,
        source=study.source,
    )


def plan_sweep(study: Study, specs: Sequence[str | GridAxis]) -> SweepPlan:
    """The tasks of the grid ``specs`` on ``study``, each study variant validated (its
    ``[tuning]`` too) before anything runs; bad input names ``--grid``."""
    from srcdob.optimise.config import TuningSpec

    axes = tuple(s if isinstance(s, GridAxis) else parse_grid(s) for s in specs)
    if not axes:
        raise InputError("grid", None, "at least one KEY=VALUES specification is required")
    seen: dict[str, str] = {}
    for axis in axes:
        if axis.key in seen:
            raise _bad(axis.text, f"{axis.key} is already swept by --grid {seen[axis.key]!r}")
        seen[axis.key] = axis.text
    count = math.prod(len(a.values) for a in axes)
    if count > MAX_TASKS:
        raise _bad(
            " ".join(a.text for a in axes), f"{count} tasks; a sweep has at most {MAX_TASKS}"
        )
    if "J_L" not in study.uncertainty and "J_L_width" not in seen:
        raise InputError("uncertainty.J_L", None, "a J_L range is required for tuning")
    digest = study_digest(study)
    tasks = []
    for index, combo in enumerate(itertools.product(*[a.values for a in axes])):
        settings = dict(zip((a.key for a in axes), combo, strict=True))
        try:
            variant = _variant(study, settings)
            TuningSpec.from_study(variant)
        except InputError as err:
            shown = ",".join(f"{k}={v}" for k, v in settings.items())  # the task's point
            raise _bad(shown, str(err)) from None
        tasks.append(SweepTask(task_id(settings, digest), index, settings, variant))
    return SweepPlan(study, axes, tuple(tasks), digest)


def _test_kill(ident: str) -> None:
    if os.environ.get(KILL_ENV) != ident:
        return
    marker = os.environ.get(KILL_ONCE_ENV)
    if marker:
        if os.path.exists(marker):
            return
        with open(marker, "w", encoding="utf-8") as handle:
            handle.write(ident)
    os.kill(os.getpid(), signal.SIGKILL)


def run_task(payload: tuple[str, Mapping[str, Any], Study]) -> dict[str, Any]:
    """Tune one task (``(id, settings, study)``): the record of its task file.

    An infeasible specification is a result (``feasible = False`` and the first line of the
    tuner's message); any other exception propagates (the runner retries it once).
    ``seconds`` is the task's own wall time, the only field that differs between runs."""
    from srcdob._threads import one_blas_thread
    from srcdob.optimise.config import TuningSpec
    from srcdob.optimise.tune import tune_range

    ident, settings, study = payload
    _test_kill(ident)
    start = time.perf_counter()
    spec = TuningSpec.from_study(study)
    record: dict[str, Any] = {
        "id": ident,
        "settings": dict(settings),
        "controller": spec.controller,
        "objective_kind": spec.objective,
        "J_L_range": list(study.range_of("J_L")),
        "sample_time": study.implementation.sample_time,
        "max_Ms": spec.max_Ms,
        "min_disk_margin": spec.min_disk_margin,
    }
    with one_blas_thread():
        try:
            result = tune_range(study, spec)
        except CheckFailed as err:
            record |= {"feasible": False, "infeasible": str(err).splitlines()[0]}
        else:
            ev = result.evaluation
            record |= {
                "feasible": True,
                "infeasible": None,
                "omega_C": float(ev.controller.omega_C),
                "omega_Q": None if ev.controller.omega_Q is None else float(ev.controller.omega_Q),
                "objective": float(ev.objective),
                "disturbance": float(ev.disturbance),
                **{k: float(v) for k, v in ev.report.worst_fields().items()},
                "binding": result.binding,
            }
    record["seconds"] = time.perf_counter() - start
    return record


def variant_of(task: SweepTask) -> tuple[str, Mapping[str, Any], Study]:
    """The payload :func:`run_task` takes."""
    return (task.id, dict(task.settings), task.study)
