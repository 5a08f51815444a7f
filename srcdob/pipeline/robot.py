"""A robot's joints through the job: each joint a study of its own, one after another or in
parallel local processes (:func:`srcdob.execution.run_tasks`), results in joint order."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from srcdob.errors import CheckFailed
from srcdob.pipeline._common import tuning_spec
from srcdob.pipeline.run import StudyResults, run_study
from srcdob.pipeline.tune import Tuning, tune_study

if TYPE_CHECKING:
    from srcdob.progress import Progress
    from srcdob.robot import Robot

__all__ = ["ROBOT_PRELOAD", "joint_tasks", "run_joint", "run_robot", "tune_joint", "tune_robot"]

# what each local worker's forkserver imports once, warmed (the modules of a tuning)
ROBOT_PRELOAD = ("srcdob.optimise.sweep_worker",)


def run_joint(payload: tuple[Any, tuple[str, ...]]) -> StudyResults:
    """A worker's task: every stage of one joint (``(study, skip)``)."""
    from srcdob._threads import one_blas_thread

    study, skip = payload
    with one_blas_thread():
        return run_study(study, skip=skip)


def tune_joint(payload: tuple[Any, Any, bool]) -> Tuning | CheckFailed:
    """A worker's task: one joint's tuning (``(study, spec, schedule)``), or the
    :class:`CheckFailed` of its infeasibility."""
    from srcdob._threads import one_blas_thread

    study, spec, schedule = payload
    with one_blas_thread():
        try:
            return tune_study(study, spec, schedule=schedule)
        except CheckFailed as err:
            return err


def joint_tasks(
    robot: Robot,
    func: Callable[[Any], Any],
    payloads: Sequence[Any],
    workers: int,
    progress: Progress | None = None,
) -> list[Any]:
    """``func`` of each joint's payload in ``workers`` local processes, in joint order; a
    joint whose task failed twice (its process died, or it raised) is a :class:`CheckFailed`.
    ``progress`` hears of each joint that finishes."""
    from srcdob.execution import prestart, run_tasks
    from srcdob.progress import Step

    prestart(ROBOT_PRELOAD)
    count = [0]

    def finished(outcome: Any) -> None:
        count[0] += 1
        if progress is not None:
            progress(Step(count[0], len(payloads), "joints", outcome.key, outcome.ok))

    outcomes = run_tasks(
        func,
        [(name, payload) for (name, _), payload in zip(robot.joints, payloads, strict=True)],
        workers=workers,
        preload=ROBOT_PRELOAD,
        finished=finished,
    )
    out = []
    for name, _ in robot.joints:
        outcome = outcomes[name]
        out.append(outcome.value if outcome.ok else CheckFailed(f"joint {name}: {outcome.error}"))
    return out


def run_robot(
    robot: Robot,
    *,
    skip: Sequence[str] = (),
    workers: int = 1,
    progress: Progress | None = None,
) -> tuple[tuple[str, StudyResults], ...]:
    """Every stage of every joint (:func:`run_study` on each joint's study), ``(name,
    results)`` in joint order: one after another in this process with ``workers = 1``, else in
    that many local processes (a joint whose process fails has the failure in its results).

    >>> import srcdob
    >>> leg = srcdob.load_robot(srcdob.robot.example_path())
    >>> done = srcdob.run_robot(leg, skip=("derive", "analyse", "simulate", "tune", "certify",
    ...                                    "compare"))
    >>> [(name, res.verification.holds) for name, res in done]
    [('hip', True), ('knee', True), ('ankle', True)]
    """
    for _, study in robot.joints:
        tuning_spec(study)  # every joint's [tuning] checked before any work
    if workers <= 1:
        return tuple((name, run_study(study, skip=skip)) for name, study in robot.joints)
    payloads = [(study, tuple(skip)) for _, study in robot.joints]
    done = joint_tasks(robot, run_joint, payloads, workers, progress)
    return tuple(
        (name, res if isinstance(res, StudyResults) else _failed(study, res))
        for (name, study), res in zip(robot.joints, done, strict=True)
    )


def tune_robot(
    robot: Robot,
    *,
    controller: str | None = None,
    schedule: bool = True,
    workers: int = 1,
    progress: Progress | None = None,
) -> tuple[tuple[str, Tuning | CheckFailed], ...]:
    """Each joint's tuning (:func:`tune_study`), or the :class:`CheckFailed` of an infeasible
    joint, ``(name, result)`` in joint order, one after another or in ``workers`` processes."""
    payloads = [(study, tuning_spec(study, controller), schedule) for _, study in robot.joints]
    if workers <= 1:
        done = [tune_joint(payload) for payload in payloads]
    else:
        done = joint_tasks(robot, tune_joint, payloads, workers, progress)
    return tuple((name, res) for (name, _), res in zip(robot.joints, done, strict=True))


def _failed(study: Any, err: CheckFailed) -> StudyResults:
    return StudyResults(study=study, failures={"run": str(err)})
