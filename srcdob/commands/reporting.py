"""The design report as the commands build it: the study's text and source, the command line
that made the run, an optional finished sweep as a section (``--sweep``), and the report staged
beside a run's files. Shared by ``srcdob run``, ``srcdob report`` and the robot commands."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from srcdob.commands.progress import StageDisplay
    from srcdob.io import StagedOutput
    from srcdob.params import Study
    from srcdob.pipeline import StudyResults
    from srcdob.reports.codegen.library import Library

__all__ = [
    "add_quiet",
    "command_line",
    "stage_study_report",
    "study_source",
    "sweep_of",
    "with_sweep",
]


def sweep_of(args: argparse.Namespace) -> list[dict[str, Any]] | None:
    """The report sections of ``--sweep DIR`` (checked before any other work), or ``None``."""
    folder = getattr(args, "sweep", None)
    if folder is None:
        return None
    from srcdob.reports.sweep import load_sweep_sections

    return load_sweep_sections(folder, field="--sweep")


def with_sweep(data: dict[str, Any], extra: list[dict[str, Any]] | None) -> dict[str, Any]:
    """The report data with a sweep's sections (:func:`sweep_of`) before the reproducibility
    section (``data`` itself when there are none)."""
    if extra is None:
        return data
    sections = list(data["sections"])
    at = next(
        (k for k, sec in enumerate(sections) if sec.get("id") == "reproducibility"), len(sections)
    )
    return {**data, "sections": [*sections[:at], *extra, *sections[at:]]}


def add_quiet(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quiet", action="store_true", help="no progress display on stderr")


def study_source(study: Study, config: str | None) -> tuple[str | None, str]:
    """The study file's text as it was read when the command started (never read again: the
    report shows what was run) and where it came from."""
    if config is None:
        return study.text, "the built-in knee study (Table I of the paper, read as SI values)"
    return study.text, f"study file {config}"


def command_line(command: str, args: argparse.Namespace) -> str:
    """The command as it can be typed again (from the parsed options, not from sys.argv)."""
    import shlex

    parts = ["srcdob", command]
    if getattr(args, "config", None) is not None:
        parts += ["--config", args.config]
    if getattr(args, "out", None) is not None:
        parts += ["--out", args.out]
    for stage in getattr(args, "skip", None) or []:
        parts += ["--skip", stage]
    if getattr(args, "sweep", None) is not None:
        parts += ["--sweep", args.sweep]
    return shlex.join(parts)


def stage_study_report(
    results: StudyResults,
    stage: StagedOutput,
    args: argparse.Namespace,
    command: str,
    progress: StageDisplay | None = None,
    *,
    sweep: list[dict[str, Any]] | None = None,
    codegen: Library | None = None,
) -> list[str]:
    """Build the report of ``results`` and add its files to ``stage`` (the step ``srcdob run``
    ends with); their names, none when no stage produced a result. ``sweep``: the sections of
    ``--sweep`` (:func:`sweep_of`, read once when the command started)."""
    from srcdob.reports.report import has_content, report_data, roundtrip, stage_report

    if not has_content(results):
        return []
    text, source = study_source(results.study, getattr(args, "config", None))
    if progress is not None:
        progress.started("report")
    data = report_data(
        results,
        study_text=text,
        source=source,
        command=command_line(command, args),
        codegen=codegen,
    )
    data = with_sweep(data, sweep)
    before = set(stage.names)
    stage_report(stage, roundtrip(data))
    if progress is not None:
        progress.finished("report")
    return sorted(set(stage.names) - before)
