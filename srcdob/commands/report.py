"""``srcdob report``: the design report (``report.html`` and ``report.pdf``) of a study.

``srcdob report [--config F] --out DIR`` runs every stage of the study in memory
(:func:`srcdob.pipeline.run_study`) and writes only the report: ``DIR/report.html``,
``DIR/report.pdf`` and the report's data ``DIR/report/report.json``.  ``srcdob report --from
DIR`` prints the report again from the data a finished ``srcdob run --out DIR`` (or ``srcdob
report``) saved, without recomputing; it writes into ``DIR`` unless ``--out`` says otherwise.
The exit code is the run's (1 when a stage failed, e.g. an infeasible tuning specification,
whose report says so at the top); 2 on bad input.

While the study runs, a progress line per stage (and the tuner's own bar) goes to stderr when
it is a terminal; ``--quiet`` silences both.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from collections.abc import Iterator
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from srcdob.commands import add_config, config_from_args
from srcdob.errors import InputError
from srcdob.io import StagedOutput, check_output_folder, staged_output
from srcdob.pipeline import STAGES

if TYPE_CHECKING:
    from srcdob.pipeline import StudyResults

__all__ = [
    "StageProgress",
    "add_arguments",
    "command_line",
    "quiet_stderr",
    "run",
    "stage_study_report",
    "study_source",
]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    parser.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="directory to write report.html, report.pdf and report/report.json into "
        "(required unless --from is given; default with --from: that directory)",
    )
    parser.add_argument(
        "--from",
        dest="from_dir",
        metavar="DIR",
        default=None,
        help="rebuild the report of a finished run from DIR/report/report.json, without "
        "recomputing",
    )
    parser.add_argument(
        "--sweep",
        metavar="DIR",
        default=None,
        help="add the summary of a finished `srcdob sweep` (DIR/sweep.json and its figures) "
        "as a section of the report",
    )
    add_quiet(parser)


def sweep_of(args: argparse.Namespace) -> list[dict[str, Any]] | None:
    """The report sections of ``--sweep DIR`` (checked before any other work), or ``None``."""
    folder = getattr(args, "sweep", None)
    if folder is None:
        return None
    from srcdob.reports.sweep import load_sweep_sections

    return load_sweep_sections(folder)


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


class StageProgress:
    """One line per stage on ``stream`` (stderr): ``[k/N] stage … done in 1.2 s``, only when
    it is a terminal and not ``quiet``."""

    def __init__(
        self, stages: int, label: str, *, quiet: bool = False, stream: TextIO | None = None
    ) -> None:
        self.stream = sys.stderr if stream is None else stream
        tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.enabled = tty and not quiet
        self.total, self.label, self.count = stages, label, 0
        self.start = time.perf_counter()

    def started(self, stage: str) -> None:
        self.count += 1
        self.start = time.perf_counter()
        self.write(f"{self.label}: [{self.count}/{self.total}] {stage} …")

    def finished(self, stage: str, result: Any = None) -> None:
        from srcdob.errors import CheckFailed

        outcome = "failed" if isinstance(result, CheckFailed) else "done"
        seconds = time.perf_counter() - self.start
        self.write(
            f"{self.label}: [{self.count}/{self.total}] {stage} {outcome} in {seconds:.1f} s"
        )

    def write(self, line: str) -> None:
        if self.enabled:
            self.stream.write(line + "\n")
            self.stream.flush()


class _NotATerminal:
    """stderr as the tuner's progress bar sees it under ``--quiet``: not a terminal."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def isatty(self) -> bool:
        return False

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


@contextlib.contextmanager
def quiet_stderr(quiet: bool) -> Iterator[None]:
    """Under ``quiet``, stderr reports that it is not a terminal (the tuner's progress bar,
    :class:`srcdob.optimise.tune.Progress`, stays silent); what is written still appears."""
    if not quiet:
        yield
        return
    saved = sys.stderr
    sys.stderr = _NotATerminal(saved)
    try:
        yield
    finally:
        sys.stderr = saved


def study_source(config: str | None) -> tuple[str, str]:
    """The study file's text and where it came from (the built-in study's own file)."""
    if config is None:
        text = resources.files("srcdob").joinpath("data/knee.toml").read_text(encoding="utf-8")
        return text, "the built-in knee study (Table I of the paper, read as SI values)"
    try:
        text = Path(config).read_text(encoding="utf-8")
    except OSError as err:
        raise InputError("--config", config, err.strerror or "cannot be read") from None
    return text, f"study file {config}"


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
    progress: StageProgress | None = None,
) -> list[str]:
    """Build the report of ``results`` and add its files to ``stage`` (the step ``srcdob run``
    ends with); their names, none when no stage produced a result."""
    from srcdob.reports.report import has_content, report_data, roundtrip, stage_report

    if not has_content(results):
        return []
    text, source = study_source(getattr(args, "config", None))
    if progress is not None:
        progress.started("report")
    data = report_data(results, study_text=text, source=source, command=command_line(command, args))
    data = with_sweep(data, sweep_of(args))
    before = set(stage.names)
    stage_report(stage, roundtrip(data))
    if progress is not None:
        progress.finished("report")
    return sorted(set(stage.names) - before)


def run(args: argparse.Namespace) -> int:
    from srcdob.pipeline import run_study
    from srcdob.reports.report import load_report_data, stage_report, write_report

    if args.from_dir is not None:
        if args.config is not None:
            raise InputError("--config", args.config, "not with --from (the run's study is used)")
        extra = sweep_of(args)
        data = with_sweep(load_report_data(args.from_dir), extra)
        if args.out is None or Path(args.out).resolve() == Path(args.from_dir).resolve():
            # beside the run's other files: the three report files replaced, each atomically
            written = [p.as_posix() for p in write_report(args.from_dir, data, save_data=False)]
        else:
            with staged_output(args.out) as files:
                stage_report(files, data)
            written = [Path(args.out, name).as_posix() for name in files.names]
        print(f"wrote {', '.join(written)}", file=sys.stderr)
        return 0
    if args.out is None:
        raise InputError("--out", None, "required (or --from DIR to rebuild a finished run)")
    from srcdob.params import Study

    study = config_from_args(args)
    if not isinstance(study, Study):  # a robot file: each joint's report and the robot's
        from srcdob.commands.robots import report_robot

        if args.sweep is not None:
            raise InputError("--sweep", args.sweep, "not with a robot file (give one study)")
        return report_robot(args, study)
    check_output_folder(args.out)
    sweep_of(args)  # a bad --sweep stops before the study runs (read again for the report)
    progress = StageProgress(len(STAGES) + 1, "srcdob report", quiet=args.quiet)
    with quiet_stderr(args.quiet):
        results = run_study(study, started=progress.started, finished=progress.finished)
    for stage, message in results.failures.items():
        print(f"srcdob report: {stage}: {message}", file=sys.stderr)
    with staged_output(args.out) as files:
        written = stage_study_report(results, files, args, "report", progress)
        if not written:
            raise InputError("--out", args.out, "no stage produced a result: nothing to report")
    print(f"wrote {', '.join(written)} to {Path(args.out).as_posix()}", file=sys.stderr)
    return results.exit_code
