"""``srcdob run``, ``tune`` and ``report`` on a robot file (:mod:`srcdob.robot`).

Each joint is run as its own study, one after another, into ``DIR/<joint>/`` with the layout of
a single-study run of that command; at the top of ``DIR`` the robot's own files:
``gains.h`` (a struct per joint), ``robot.json`` and ``robot.md`` (the summary across joints;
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

from srcdob.errors import CheckFailed, InputError
from srcdob.io import StagedOutput, check_output_folder, staged_output
from srcdob.robot import Robot

if TYPE_CHECKING:
    from srcdob.pipeline import StudyResults

__all__ = ["check_robot", "report_robot", "run_robot", "tune_robot"]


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


def _joint_report(
    results: StudyResults, name: str, args: argparse.Namespace, command: str
) -> dict[str, Any] | None:
    from srcdob.commands.report import command_line
    from srcdob.reports.report import has_content, report_data, roundtrip

    if not has_content(results):
        return None
    data = report_data(
        results,
        source=f"joint {name} of the robot file {args.config} (its merged tables below)",
        command=command_line(command, args),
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
    from srcdob.commands.report import command_line
    from srcdob.io import STUDY_FILE_LIMIT, read_text_file
    from srcdob.reports.report import roundtrip, stage_report
    from srcdob.reports.robot import robot_report_data

    text = read_text_file(args.config, "--config", STUDY_FILE_LIMIT, "study")
    data = robot_report_data(
        robot,
        summary,
        reports,
        robot_text=text,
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
    from srcdob.commands.report import StageProgress, quiet_stderr
    from srcdob.commands.run import _finished
    from srcdob.pipeline import STAGES, run_study
    from srcdob.reports.report import stage_report

    check_robot(robot)
    _warnings(robot)
    results: list[StudyResults] = []
    reports: list[tuple[str, dict[str, Any]]] = []
    with staged_output(args.out) as files:
        for name, study in robot.joints:
            print(f"==== joint {name}")
            folder = files.folder(name)
            progress = StageProgress(
                len(STAGES) - len(set(args.skip)), f"srcdob run [{name}]", quiet=args.quiet
            )

            def started(stage: str, progress: StageProgress = progress) -> None:
                progress.started(stage)
                print(f"== srcdob {stage}")

            def finished(
                stage: str, result: Any, progress: StageProgress = progress, view: Any = folder
            ) -> None:
                _finished(view, stage, result)
                progress.finished(stage, result)

            with quiet_stderr(args.quiet):
                res = run_study(study, skip=args.skip, started=started, finished=finished)
            results.append(res)
            data = _joint_report(res, name, args, "run")
            if data is not None:
                stage_report(folder, data)
                reports.append((name, data))
        summary = _robot_files(files, robot, results)
        if reports:
            _robot_report(files, robot, summary, reports, args, command="run")
    return _done(args, files, int(summary["exit_code"]))


def tune_robot(args: argparse.Namespace, robot: Robot) -> int:
    """``srcdob tune --config ROBOT``: each joint's gain tables, ``gains.h``, the summary.
    A joint whose specification is infeasible is reported (exit 1); the others are written."""
    from srcdob.pipeline import StudyResults, tune_study, tuning_spec
    from srcdob.reports.outputs import tuning_text, write_tuning

    check_robot(robot, args.controller)
    _warnings(robot)
    results: list[StudyResults] = []
    with staged_output(args.out) as files:
        for name, study in robot.joints:
            print(f"==== joint {name}")
            spec = tuning_spec(study, args.controller)
            try:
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
    from srcdob.commands.report import StageProgress, quiet_stderr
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
            progress = StageProgress(len(STAGES), f"srcdob report [{name}]", quiet=args.quiet)
            with quiet_stderr(args.quiet):
                res = run_study(study, started=progress.started, finished=progress.finished)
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
