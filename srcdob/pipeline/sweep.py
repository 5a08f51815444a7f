"""Design sweeps (``srcdob sweep``): one robust tuning per point of a grid of study settings,
on local processes or a Dask cluster, with a journal of finished tasks that a resume reads."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, Protocol

from srcdob.errors import InputError
from srcdob.params import Study

if TYPE_CHECKING:
    from srcdob.execution import Outcome
    from srcdob.optimise.sweep import SweepPlan, SweepTask
    from srcdob.progress import Progress

__all__ = ["SWEEP_PRELOAD", "Journal", "Sweep", "SweepRow", "matches", "sweep_study"]

# what the forkserver of a sweep's local workers imports once (warmed: every worker forks warm)
SWEEP_PRELOAD = ("srcdob.optimise.sweep_worker",)

Status = Literal["feasible", "infeasible", "failed"]
_STATUSES: tuple[Status, ...] = ("feasible", "infeasible", "failed")
# the record's optional numbers (None where the task has none)
_NUMBERS: tuple[str, ...] = ("sample_time", "max_Ms", "min_disk_margin", "omega_C", "omega_Q")
_NUMBERS += ("objective", "disturbance", "seconds")


_NON_FINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}  # as srcdob.io writes them


def _number(record: Mapping[str, Any], key: str, *, finite: bool = False) -> float | None:
    value = record.get(key)
    if value is None:
        return None
    if isinstance(value, str) and value in _NON_FINITE and not finite:
        return _NON_FINITE[value]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(key, value, "must be a number")
    if finite and not math.isfinite(value):
        raise InputError(key, value, "must be a finite number")
    return float(value)


def _text(record: Mapping[str, Any], key: str) -> str | None:
    value = record.get(key)
    if value is not None and not isinstance(value, str):
        raise InputError(key, value, "must be text")
    return value


@dataclass(frozen=True)
class SweepRow:
    """One task of a sweep: its id and settings, ``status`` (``"feasible"``, ``"infeasible"``
    or ``"failed"``), how many ``attempts`` it took, and what the robust tuning found — the
    tuned ``omega_C``, ``omega_Q``, the value of the tuned objective (``objective_kind``, the
    study's ``[tuning] objective``) and the worst-case disturbance, the worst-case
    margins (``worst``: the gain-table fields ``worst_*`` and ``*_J_L``) and what binds — or
    why it found nothing (``infeasible``: the tuner's first line; ``error``: a failed task's)."""

    id: str
    settings: Mapping[str, Any]
    status: Status
    attempts: int
    controller: str | None = None
    objective_kind: str | None = None  # the tuned objective (the study's [tuning] objective)
    J_L_range: tuple[float, float] | None = None
    sample_time: float | None = None
    max_Ms: float | None = None
    min_disk_margin: float | None = None
    omega_C: float | None = None
    omega_Q: float | None = None
    objective: float | None = None
    disturbance: float | None = None
    worst: Mapping[str, float] = field(default_factory=dict)
    binding: str | None = None
    infeasible: str | None = None
    error: str | None = None
    seconds: float | None = None
    study_digest: str | None = None

    def value(self, column: str) -> Any:
        """The value of a column of ``sweep.csv`` (``J_L_min``, ``J_L_max`` and ``message``
        derived; a ``worst_*`` field from :attr:`worst`)."""
        if column in ("J_L_min", "J_L_max"):
            rng = self.J_L_range
            return rng[0 if column == "J_L_min" else 1] if rng else None
        if column == "message":
            return self.infeasible or self.error
        if column in self.worst:
            return self.worst[column]
        return getattr(self, column, None)

    def record(self) -> dict[str, Any]:
        """The JSON record (a task file of the journal; a row of ``sweep.json``)."""
        if self.status == "failed":
            return {
                "id": self.id,
                "settings": dict(self.settings),
                "status": self.status,
                "error": self.error,
                "attempts": self.attempts,
            }
        out: dict[str, Any] = {
            "id": self.id,
            "settings": dict(self.settings),
            "controller": self.controller,
            "objective_kind": self.objective_kind,
            "J_L_range": list(self.J_L_range) if self.J_L_range is not None else None,
            "feasible": self.status == "feasible",
            "infeasible": self.infeasible,
            "status": self.status,
            "study_digest": self.study_digest,
            "attempts": self.attempts,
        }
        out |= {key: getattr(self, key) for key in _NUMBERS}
        if self.status == "feasible":
            out |= {**self.worst, "binding": self.binding}
        else:
            for key in ("omega_C", "omega_Q", "objective", "disturbance"):
                out.pop(key)
        return out

    @classmethod
    def from_record(cls, record: object) -> SweepRow:
        """A row from its JSON record, every field checked (type, finite where a tuned value
        must be): a task file that is not one raises :class:`srcdob.errors.InputError`."""
        from srcdob.optimise.metrics import WORST_KEYS, worst_where

        if not isinstance(record, Mapping):
            raise InputError("record", type(record).__name__, "must be a JSON object")
        status = record.get("status")
        if status not in _STATUSES:
            raise InputError("status", status, f"must be one of {', '.join(_STATUSES)}")
        ident, settings = _text(record, "id"), record.get("settings")
        if not ident or not isinstance(settings, Mapping):
            raise InputError("id", ident, "a task record has an id and settings")
        attempts = record.get("attempts")
        if isinstance(attempts, bool) or not isinstance(attempts, int) or attempts < 0:
            raise InputError("attempts", attempts, "must be a count")
        if status == "failed":
            return cls(ident, dict(settings), status, attempts, error=_text(record, "error"))
        if record.get("feasible") is not (status == "feasible"):
            raise InputError("feasible", record.get("feasible"), f"disagrees with {status}")
        rng = record.get("J_L_range")
        if not (isinstance(rng, Sequence) and len(rng) == 2):
            raise InputError("J_L_range", rng, "must be [lo, hi]")
        lo, hi = (_number({"J_L_range": v}, "J_L_range", finite=True) for v in rng)
        feasible = status == "feasible"
        numbers = {key: _number(record, key, finite=feasible) for key in _NUMBERS}
        worst: dict[str, float] = {}
        if feasible:
            for key in ("omega_C", "objective", "disturbance"):
                if numbers[key] is None:
                    raise InputError(key, None, "a feasible task records it")
            for metric in WORST_KEYS:
                for key in (metric, worst_where(metric)):
                    value = _number(record, key)
                    if value is None:
                        raise InputError(key, None, "a feasible task records it")
                    worst[key] = value
        return cls(
            ident,
            dict(settings),
            status,
            attempts,
            controller=_text(record, "controller"),
            objective_kind=_text(record, "objective_kind"),
            J_L_range=(float(lo or 0.0), float(hi or 0.0)),
            worst=worst,
            binding=_text(record, "binding"),
            infeasible=_text(record, "infeasible"),
            study_digest=_text(record, "study_digest"),
            sample_time=numbers["sample_time"],
            max_Ms=numbers["max_Ms"],
            min_disk_margin=numbers["min_disk_margin"],
            omega_C=numbers["omega_C"],
            omega_Q=numbers["omega_Q"],
            objective=numbers["objective"],
            disturbance=numbers["disturbance"],
            seconds=numbers["seconds"],
        )


@dataclass(frozen=True)
class Sweep:
    """A finished design sweep: the plan, one row per task in grid order, and how many tasks
    ran now and how many were resumed from the journal."""

    plan: SweepPlan
    rows: tuple[SweepRow, ...]
    ran: int
    resumed: int

    @property
    def failed(self) -> tuple[SweepRow, ...]:
        return tuple(r for r in self.rows if r.status == "failed")


class Journal(Protocol):
    """Where a sweep keeps its finished tasks (:class:`srcdob.reports.sweep.TaskFiles` keeps
    them as files): :meth:`read` gives the row kept for a task, ``None`` when there is none or
    it is not this task's (see :func:`matches`); :meth:`write` keeps a finished row."""

    def read(self, task: SweepTask, digest: str) -> SweepRow | None: ...

    def write(self, row: SweepRow) -> None: ...


def matches(row: SweepRow, task: SweepTask, digest: str) -> bool:
    """Whether a journal row is ``task``'s, on the study of ``digest``."""
    return (
        row.id == task.id
        and row.study_digest == digest
        and dict(row.settings) == dict(task.settings)
        and row.status != "failed"
    )


def sweep_study(
    study: Study,
    grid: Sequence[str],
    *,
    journal: Journal | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: Progress | None = None,
    planned: Callable[[SweepPlan, int], None] | None = None,
) -> Sweep:
    """Tune every task of the grid (:func:`srcdob.optimise.sweep.plan_sweep`; bad specs raise
    before any work) with :func:`srcdob.execution.run_tasks`. Each finished task's row goes
    to the ``journal`` at once; ``resume`` takes the tasks the journal already holds for this
    study and these settings instead of running them. Failed tasks are not journaled (a resume
    runs them again). ``planned(plan, resumed)`` is called before the first task runs,
    ``progress`` after each one (:class:`srcdob.progress.Step`, ``ok`` false for a failure)."""
    from srcdob.execution import run_tasks
    from srcdob.optimise.sweep import plan_sweep, run_task, variant_of
    from srcdob.progress import Step

    plan = plan_sweep(study, grid)
    done: dict[str, SweepRow] = {}
    if resume and journal is not None:
        for task in plan.tasks:
            row = journal.read(task, plan.study_digest)
            if row is not None:
                done[task.id] = row
    resumed = len(done)
    if planned is not None:
        planned(plan, resumed)
    todo = [task for task in plan.tasks if task.id not in done]
    failures: dict[str, SweepRow] = {}
    by_id = {task.id: task for task in plan.tasks}

    def finished(outcome: Outcome) -> None:
        task = by_id[outcome.key]
        if outcome.ok:
            record = dict(outcome.value) | {
                "status": "feasible" if outcome.value["feasible"] else "infeasible",
                "study_digest": plan.study_digest,
                "attempts": outcome.runs,
            }
            row = SweepRow.from_record(record)
            if journal is not None:
                journal.write(row)
            done[task.id] = row
        else:
            failures[task.id] = SweepRow(
                task.id, dict(task.settings), "failed", outcome.runs, error=outcome.error
            )
        if progress is not None:
            count = len(done) + len(failures)
            progress(Step(count, len(plan.tasks), "sweep", task.id, ok=outcome.ok))

    run_tasks(
        run_task,
        [(task.id, variant_of(task)) for task in todo],
        workers=workers,
        scheduler=scheduler,
        finished=finished,
        preload=SWEEP_PRELOAD,
    )
    rows = tuple(done.get(task.id) or failures[task.id] for task in plan.tasks)
    return Sweep(plan, rows, len(todo), resumed)
