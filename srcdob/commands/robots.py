"""``srcdob run``, ``tune`` and ``report`` on a robot file (:mod:`srcdob.robot`).

Each joint is run as its own study into ``DIR/<joint>/`` with the layout of a single-study run
of that command: with ``--workers N > 1`` (default: the number of cores) the joints run in
parallel in local processes (:func:`srcdob.execution.run_tasks`) and their files and texts are
written in joint order afterwards, byte for byte those of ``--workers 1``, which runs them one
after another in this process with each stage's progress. At the top of ``DIR`` the robot's own
files: ``gains.h`` (a struct per joint), ``robot.json`` and ``robot.md`` (the summary across joints;
``run`` and ``tune``), and the robot report ``report.html``, ``report.pdf``,
``report/report.json`` (``run`` and ``report``). Everything is staged in memory and committed
as a whole at the end (:class:`srcdob.io.StagedOutput`); the exit code is the worst of the
joints'.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from srcdob.commands.stages import replay
from srcdob.errors import CheckFailed, InputError
from srcdob.io import StagedOutput, check_output_folder, staged_output
from srcdob.robot import Robot

if TYPE_CHECKING:
    from srcdob.pipeline import StudyResults
    from srcdob.reports.codegen.library import Library

__all__ = ["add_workers", "check_robot", "report_robot", "run_robot", "tune_robot"]


def add_workers(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="robot files: joints run in N local processes (default: the number of cores; "
        "1: one after another in this process)",
    )


def workers_of(args: argparse.Namespace, robot: Robot | None) -> int:
    """The ``--workers`` of a robot run (default the number of cores, at most the joints);
    exit 2 for a value below 1, or given with a single study."""
    import os

    value = getattr(args, "workers", None)
    if value is not None and value < 1:
        raise InputError("--workers", value, "must be an integer >= 1")
    if robot is None:
        if value is not None:
            raise InputError(
                "--workers", value, "only for a robot file (one study runs in one process)"
            )
        return 1
    return max(1, min(value or os.cpu_count() or 1, len(robot.joints)))


def _parallel(
    robot: Robot, func: Any, payloads: list[Any], workers: int, *, quiet: bool = False
) -> list[Any]:
    """:func:`srcdob.pipeline.robot.joint_tasks` with the joints' progress shown."""
    from srcdob.commands.progress import TaskDisplay
    from srcdob.pipeline.robot import joint_tasks

    with TaskDisplay(len(payloads), "srcdob joints", quiet=quiet) as bar:
        return joint_tasks(robot, func, payloads, workers, bar.step)


def check_robot(robot: Robot, controller: str | None = None) -> None:
    """Every joint's ``[tuning]`` checked before any work, a bad value named as in the file
    (``joint[knee].tuning.max_Ms`` or, from the shared table, ``tuning.max_Ms``)."""
    from srcdob.pipeline import tuning_spec

    for name, study in robot.joints:
        try:
            tuning_spec(study, controller)
        except InputError as err:
            raise robot.field_name(name, err) from None


def _warnings(robot: Robot) -> None:
    for name, study in robot.joints:
        for note in study.warnings:
            print(f"warning: joint[{name}]: {note}", file=sys.stderr)


def _prefix(joint: str) -> str:
    """The C prefix of a joint's library (its symbols apart from the other joints')."""
    return f"srcdob_{joint.replace('-', '_')}"


def _joint_report(
    results: StudyResults,
    name: str,
    args: argparse.Namespace,
    command: str,
    codegen: Library | None = None,
) -> dict[str, Any] | None:
    from srcdob.commands.reporting import command_line
    from srcdob.reports.report import has_content, report_data, roundtrip

    if not has_content(results):
        return None
    data = report_data(
        results,
        source=f"joint {name} of the robot file {args.config} (its merged tables below)",
        command=command_line(command, args),
        codegen=codegen,
    )
    return roundtrip(data)


def _robot_files(
    files: StagedOutput,
    robot: Robot,
    results: list[StudyResults],
    *,
    summary_files: bool = True,
) -> dict[str, Any]:
    from srcdob.reports.robot import combined_header, robot_markdown, robot_summary

    summary = robot_summary(robot, results)
    if summary_files:
        files.write_json("robot.json", summary)
        files.write_text("robot.md", robot_markdown(summary))
    tables = [
        (name, res.tuning.table)
        for (name, _), res in zip(robot.joints, results, strict=True)
        if res.tuning is not None
    ]
    if tables:
        files.write_text("gains.h", combined_header(robot, tables))
    return summary


def _robot_report(
    files: StagedOutput,
    robot: Robot,
    summary: dict[str, Any],
    reports: list[tuple[str, dict[str, Any]]],
    args: argparse.Namespace,
    *,
    command: str,
) -> None:
    from srcdob.commands.reporting import command_line
    from srcdob.reports.report import roundtrip, stage_report
    from srcdob.reports.robot import robot_report_data

    data = robot_report_data(
        robot,
        summary,
        reports,
        robot_text=robot.text or "",
        source=str(args.config),
        command=command_line(command, args),
    )
    stage_report(files, roundtrip(data))


def _done(args: argparse.Namespace, files: StagedOutput, code: int) -> int:
    for name in sorted({n.split("/")[0] for n in files.names}):
        print(f"wrote {Path(args.out, name).as_posix()}", file=sys.stderr)
    print(f"== done: results in {args.out}" + ("" if code == 0 else f" (exit code {code})"))
    return code


def run_robot(args: argparse.Namespace, robot: Robot) -> int:
    """``srcdob run --config ROBOT``: every stage of every joint, then the robot's files."""
    from srcdob.commands.progress import StageDisplay
    from srcdob.commands.stages import write_stage
    from srcdob.pipeline import STAGES, run_study

    check_robot(robot)
    _warnings(robot)
    workers = workers_of(args, robot)
    if workers > 1:
        return _run_robot_parallel(args, robot, workers)
    results: list[StudyResults] = []
    reports: list[tuple[str, dict[str, Any]]] = []
    with staged_output(args.out) as files:
        for name, study in robot.joints:
            print(f"==== joint {name}")
            folder = files.folder(name)
            stages = len(STAGES) - len(set(args.skip))
            with StageDisplay(stages, f"srcdob run [{name}]", quiet=args.quiet) as show:

                def started(stage: str, show: StageDisplay = show) -> None:
                    show.started(stage)
                    if stage != "compare":
                        show.echo(f"== srcdob {stage}")

                made: list[Any] = []

                def finished(
                    stage: str,
                    result: Any,
                    *,
                    show: StageDisplay = show,
                    view: Any = folder,
                    made: list[Any] = made,
                    prefix: str = _prefix(name),
                ) -> None:
                    library = write_stage(view, stage, result, show, prefix=prefix)
                    if library is not None:
                        made.append(library)
                    show.finished(stage, result)

                res = run_study(
                    study, skip=args.skip, started=started, finished=finished, progress=show.step
                )
            codegen = made[0] if made else None
            _joint_done(res, name, folder, args, results=results, reports=reports, codegen=codegen)
        summary = _robot_run_files(files, robot, results, reports, args)
    return _done(args, files, int(summary["exit_code"]))


def _joint_done(
    res: StudyResults,
    name: str,
    folder: StagedOutput,
    args: argparse.Namespace,
    *,
    results: list[StudyResults],
    reports: list[tuple[str, dict[str, Any]]],
    codegen: Library | None = None,
) -> None:
    """A joint's run is over: keep its results, stage its own report."""
    from srcdob.reports.report import stage_report

    results.append(res)
    data = _joint_report(res, name, args, "run", codegen)
    if data is not None:
        stage_report(folder, data)
        reports.append((name, data))


def _robot_run_files(
    files: StagedOutput,
    robot: Robot,
    results: list[StudyResults],
    reports: list[tuple[str, dict[str, Any]]],
    args: argparse.Namespace,
) -> dict[str, Any]:
    """The robot's own files of ``srcdob run`` (summary, header, report); the summary."""
    summary = _robot_files(files, robot, results)
    if reports:
        _robot_report(files, robot, summary, reports, args, command="run")
    return summary


def _run_robot_parallel(args: argparse.Namespace, robot: Robot, workers: int) -> int:
    from srcdob.pipeline import StudyResults

    check_output_folder(args.out)
    payloads = [(study, tuple(args.skip)) for _, study in robot.joints]
    from srcdob.pipeline.robot import run_joint

    done = _parallel(robot, run_joint, payloads, workers, quiet=args.quiet)
    results: list[StudyResults] = []
    reports: list[tuple[str, dict[str, Any]]] = []
    with staged_output(args.out) as files:
        for (name, study), outcome in zip(robot.joints, done, strict=True):
            print(f"==== joint {name}")
            res = outcome
            if isinstance(outcome, CheckFailed):
                print(f"srcdob run: {outcome}", file=sys.stderr)
                res = StudyResults(study=study, failures={"run": str(outcome)})
            folder = files.folder(name)
            codegen = replay(res, folder, prefix=_prefix(name))
            _joint_done(res, name, folder, args, results=results, reports=reports, codegen=codegen)
        summary = _robot_run_files(files, robot, results, reports, args)
    return _done(args, files, int(summary["exit_code"]))


def tune_robot(args: argparse.Namespace, robot: Robot) -> int:
    """``srcdob tune --config ROBOT``: each joint's gain tables, ``gains.h``, the summary.
    A joint whose specification is infeasible is reported (exit 1); the others are written."""
    from srcdob.pipeline import StudyResults, tune_study, tuning_spec
    from srcdob.reports.outputs import tuning_text, write_tuning

    check_robot(robot, args.controller)
    _warnings(robot)
    workers = workers_of(args, robot)
    results: list[StudyResults] = []
    done: list[Any] = []
    if workers > 1:
        check_output_folder(args.out)
        payloads = [
            (study, tuning_spec(study, args.controller), not args.no_schedule)
            for _, study in robot.joints
        ]
        from srcdob.pipeline.robot import tune_joint

        done = _parallel(robot, tune_joint, payloads, workers, quiet=getattr(args, "quiet", False))
    with staged_output(args.out) as files:
        for k, (name, study) in enumerate(robot.joints):
            print(f"==== joint {name}")
            spec = tuning_spec(study, args.controller)
            try:
                if done:
                    tuning = done[k]
                    if isinstance(tuning, CheckFailed):
                        raise tuning
                else:
                    tuning = tune_study(study, spec, schedule=not args.no_schedule)
            except CheckFailed as err:
                print(f"srcdob tune: joint {name}: {err}", file=sys.stderr)
                results.append(StudyResults(study=study, failures={"tune": str(err)}))
                continue
            write_tuning(files.folder(name), tuning)
            print(tuning_text(tuning))
            results.append(StudyResults(study=study, tuning=tuning))
        summary = _robot_files(files, robot, results)
    return _done(args, files, int(summary["exit_code"]))


def report_robot(args: argparse.Namespace, robot: Robot) -> int:
    """``srcdob report --config ROBOT --out DIR``: every joint run in memory; each joint's
    report in ``DIR/<joint>/``, the robot report (summary first) at the top."""
    from srcdob.commands.progress import StageDisplay
    from srcdob.pipeline import STAGES, run_study
    from srcdob.reports.report import stage_report
    from srcdob.reports.robot import robot_summary

    check_robot(robot)
    _warnings(robot)
    check_output_folder(args.out)
    results: list[StudyResults] = []
    reports: list[tuple[str, dict[str, Any]]] = []
    with staged_output(args.out) as files:
        for name, study in robot.joints:
            with StageDisplay(len(STAGES), f"srcdob report [{name}]", quiet=args.quiet) as show:
                res = run_study(
                    study, started=show.started, finished=show.finished, progress=show.step
                )
            for stage, message in res.failures.items():
                print(f"srcdob report: joint {name}: {stage}: {message}", file=sys.stderr)
            results.append(res)
            data = _joint_report(res, name, args, "report")
            if data is not None:
                stage_report(files.folder(name), data)
                reports.append((name, data))
        if not reports:
            raise InputError("--out", args.out, "no stage produced a result: nothing to report")
        summary = robot_summary(robot, results)
        _robot_report(files, robot, summary, reports, args, command="report")
    names = sorted({n.split("/")[0] for n in files.names})
    print(f"wrote {', '.join(names)} to {Path(args.out).as_posix()}", file=sys.stderr)
    return int(summary["exit_code"])
