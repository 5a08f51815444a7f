"""The summary files of a design sweep: table (CSV, JSON), Markdown, trade-off figures, HTML.

``srcdob sweep --out DIR`` keeps two kinds of output apart:

* ``DIR/tasks/<task id>.json`` — the journal: one file per finished task, written atomically
  the moment it finishes (:func:`srcdob.pipeline.sweep_study`), so that a crash loses nothing
  finished and ``--resume`` continues from it;
* the summary set (this module): ``sweep.csv``, ``sweep.json`` (one row per task, in grid
  order, whoever ran what), ``sweep.md``, ``sweep.html`` (self-contained: the table and the
  figures) and the figures ``fig_pareto_Ms.*`` (when the grid sweeps ``max_Ms``) and
  ``fig_sample_rate.*`` (when it sweeps ``sample_time``) as PNG, SVG and PDF.  The summary is
  all-or-nothing: it is staged with the journal's files and the folder is replaced as a whole
  (:class:`srcdob.io.StagedOutput`).

Every file is deterministic byte for byte except for the ``seconds`` column (each task's own
wall time) and what sums it.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from srcdob.optimise.metrics import WORST_KEYS
from srcdob.reports.escape import md_text
from srcdob.reports.figures import FORMATS, figure_bytes
from srcdob.reports.objectives import objective_label

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from srcdob.io import StagedOutput
    from srcdob.optimise.sweep import SweepTask
    from srcdob.pipeline import Sweep, SweepRow

__all__ = [
    "SWEEP_COLUMNS",
    "TaskFiles",
    "pareto_figure",
    "sample_rate_figure",
    "stage_sweep",
    "sweep_csv",
    "sweep_html",
    "sweep_markdown",
    "sweep_summary",
]

# the result columns after the id and the grid keys
SWEEP_COLUMNS = (
    "status",
    "controller",
    "sample_time",
    "J_L_min",
    "J_L_max",
    "max_Ms",
    "min_disk_margin",
    "omega_C",
    "omega_Q",
    "objective_kind",
    "objective",
    "disturbance",
    *WORST_KEYS,
    "binding",
    "attempts",
    "seconds",
    "message",
)


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def sweep_csv(sweep: Sweep) -> str:
    """One line per task in grid order: id, the grid keys, then :data:`SWEEP_COLUMNS`
    (floats exactly, by ``repr``)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    keys = sweep.plan.keys
    columns = [c for c in SWEEP_COLUMNS if c not in keys]  # a grid key is shown once
    writer.writerow(["id", *keys, *columns])
    for row in sweep.rows:
        writer.writerow(
            [row.id, *(_text(row.settings[k]) for k in keys)]
            + [_text(row.value(c)) for c in columns]
        )
    return buffer.getvalue()


def _number(value: Any) -> float:
    return float(value) if isinstance(value, int | float) else math.nan


def _record_kinds(records: Sequence[Any]) -> list[str]:
    """The tuned objectives of a sweep's task records (``sweep.json``'s rows; one unless the
    grid sweeps ``objective``; a task file of an older srcdob records none)."""
    return sorted(
        {
            str(r["objective_kind"])
            for r in records
            if isinstance(r, dict) and r.get("objective_kind")
        }
    )


def _kinds(sweep: Sweep) -> list[str]:
    """The tuned objectives of the sweep's rows (as :func:`_record_kinds` of its records)."""
    return sorted({str(r.objective_kind) for r in sweep.rows if r.objective_kind})


def _ylabel(sweep: Sweep) -> str:
    """The fronts' axis: the tuned objective, or the disturbance for task files of an older
    srcdob (they record no objective; that version plotted the disturbance)."""
    kinds = _kinds(sweep)
    return objective_label(kinds or ["disturbance"], axis=True)


def _group(row: SweepRow, kinds: Sequence[str]) -> str:
    """A front's name: the controller, and the objective when the tasks tune several."""
    name = _NAMES.get(str(row.controller), str(row.controller))
    if len(kinds) <= 1:
        return name
    return f"{name}, {row.objective_kind or 'objective not recorded'}"


def _fronts(sweep: Sweep, key: str) -> dict[str, tuple[list[float], list[float], list[float]]]:
    """Per controller (and objective, when the grid sweeps it): the values of ``key``
    (sorted), the best value of the tuned objective among the feasible tasks at each, and its
    running minimum (the front: a looser limit can only keep the best design feasible) — for
    ``max_Ms``; for ``sample_time`` the best per value. Every objective is minimised."""
    out: dict[str, tuple[list[float], list[float], list[float]]] = {}
    best: dict[str, dict[float, float]] = {}
    kinds = _kinds(sweep)
    for row in sweep.rows:
        if row.status != "feasible":
            continue
        x = float(row.settings[key]) if key in row.settings else float(row.value(key))
        # a sweep whose task files record no objective (an older srcdob's): its disturbance,
        # as that version plotted
        y = _number(row.objective if kinds else row.disturbance)
        per = best.setdefault(_group(row, kinds), {})
        per[x] = min(per.get(x, math.inf), y)
    for name in sorted(best):
        xs = sorted(best[name])
        ys = [best[name][x] for x in xs]
        front, low = [], math.inf
        for y in ys:
            low = min(low, y)
            front.append(low)
        out[name] = (xs, ys, front)
    return out


def _axes(title: str) -> tuple[Figure, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 4.2))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.13, right=0.97, top=0.9, bottom=0.14)
    ax = fig.add_subplot(1, 1, 1)
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    return fig, ax


_COLOURS = {"src+srcdob": "tab:red", "pid+dob": "tab:blue"}


_NAMES = {"src+srcdob": "SRC+SRCDOB", "pid+dob": "PID+DOB"}


def _infeasible(sweep: Sweep, key: str, ax: Any, scale: Callable[[float], float]) -> None:
    """The infeasible tasks as crosses along the bottom of the axes (no objective to plot)."""
    from matplotlib.transforms import blended_transform_factory

    for name in sorted({str(r.controller) for r in sweep.rows}):
        xs = [
            scale(float(r.settings[key]) if key in r.settings else float(r.value(key)))
            for r in sweep.rows
            if r.status == "infeasible" and str(r.controller) == name
        ]
        if xs:
            ax.plot(xs, [0.04] * len(xs), linestyle="none", marker="x", markersize=7,
                    color=_COLOURS.get(name, "tab:gray"),
                    transform=blended_transform_factory(ax.transData, ax.transAxes),
                    label=f"{_NAMES.get(name, name)} infeasible")  # fmt: skip


def _colour(name: str) -> str:
    controller = name.split(",", maxsplit=1)[0]
    inverse = {v: k for k, v in _NAMES.items()}
    return _COLOURS.get(inverse.get(controller, controller), "tab:gray")


def _log_if_positive(ax: Any, fronts: Mapping[str, tuple[list[float], ...]]) -> None:
    values = [y for _, ys, *_ in fronts.values() for y in ys if math.isfinite(y)]
    if values and min(values) > 0:  # "bandwidth" is a negative logarithm
        ax.set_yscale("log")


def pareto_figure(sweep: Sweep) -> Figure:
    """Best value of the tuned objective against the ``max_Ms`` limit, per controller: the
    feasible tasks as dots, the Pareto front (running minimum) as a line, the infeasible
    tasks as crosses along the bottom."""
    fig, ax = _axes("Robustness against performance: the best design a limit on Ms admits")
    fronts = _fronts(sweep, "max_Ms")
    for name, (xs, ys, front) in fronts.items():
        colour = _colour(name)
        ax.plot(xs, ys, linestyle="none", marker="o", color=colour, alpha=0.5)
        ax.plot(xs, front, drawstyle="steps-post", color=colour, label=f"{name} front")
    _infeasible(sweep, "max_Ms", ax, float)
    _log_if_positive(ax, fronts)
    ax.set_xlabel(r"limit on Ms, the worst-case |S| over the $J_L$ range")
    ax.set_ylabel(_ylabel(sweep))
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    return fig


def sample_rate_figure(sweep: Sweep) -> Figure:
    """Best achievable value of the tuned objective against the sampling rate; the
    infeasible tasks as crosses along the bottom."""
    fig, ax = _axes("Achievable performance against sampling rate")
    fronts = _fronts(sweep, "sample_time")
    for name, (xs, ys, _) in fronts.items():
        rates = [1.0 / x for x in xs]
        ax.plot(rates, ys, marker="o", color=_colour(name), label=name)
    _infeasible(sweep, "sample_time", ax, lambda x: 1.0 / x)
    ax.set_xscale("log")
    _log_if_positive(ax, fronts)
    ax.set_xlabel(r"sampling rate $1/T_s$ [Hz]")
    ax.set_ylabel("best " + _ylabel(sweep))
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    return fig


# the trade-off figures, each drawn when the grid sweeps its key (max_Ms, sample_time)
FIGURES = ("fig_pareto_Ms", "fig_sample_rate")


def caption(stem: str, kinds: Sequence[str]) -> str:
    """The caption of figure ``stem`` (the figure is drawn when the grid sweeps its key) for
    the tuned objectives ``kinds``."""
    what = (
        f"value of the objective the tasks were tuned for ({', '.join(kinds)}: "
        f"{objective_label(kinds)}; lower is better)"
        if kinds
        else "worst-case disturbance objective (rad²·s; the task files record no objective)"
    )
    if stem == "fig_pareto_Ms":
        return (
            f"Pareto front: the best {what} a limit on Ms admits, per controller (dots: best "
            "feasible task at each limit over the other grid keys; line: running minimum; "
            "crosses along the bottom: infeasible tasks)."
        )
    per_rate = (
        " With goals each point is normalised by the paper's gains at its own sample time."
        if "goals" in kinds
        else ""
    )
    return (
        f"The best {what} against the sampling rate, per controller (best feasible task over "
        f"the other grid keys; crosses along the bottom: infeasible tasks).{per_rate}"
    )


def _figures(sweep: Sweep) -> list[tuple[str, str, Figure]]:
    out = []
    kinds = _kinds(sweep)
    if "max_Ms" in sweep.plan.keys:
        out.append(("fig_pareto_Ms", caption("fig_pareto_Ms", kinds), pareto_figure(sweep)))
    if "sample_time" in sweep.plan.keys:
        out.append(
            ("fig_sample_rate", caption("fig_sample_rate", kinds), sample_rate_figure(sweep))
        )
    return out


def sweep_summary(sweep: Sweep) -> dict[str, Any]:
    """The JSON of ``sweep.json``: the grid, counts and the rows (grid order)."""
    counts = {s: sum(r.status == s for r in sweep.rows) for s in ("feasible", "infeasible")}
    counts["failed"] = len(sweep.failed)
    return {
        "study": sweep.plan.study.name,
        "study_digest": sweep.plan.study_digest,
        "grid": [{"key": a.key, "values": list(a.values), "spec": a.text} for a in sweep.plan.axes],
        "tasks": len(sweep.rows),
        "counts": counts,
        "rows": [r.record() for r in sweep.rows],
    }


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


_SHOWN = (
    "status", "omega_C", "omega_Q", "objective", "disturbance", "worst_Ms", "worst_disk_margin",
)  # fmt: skip
# what a column means, with its unit (the key is the study file's or the CSV's)
_HEADS = {
    "omega_C": "ω_C (rad/s)",
    "omega_Q": "ω_Q (rad/s)",
    "disturbance": "worst-case disturbance (rad²·s)",
    "objective": "tuned objective",
    "worst_Ms": "worst Ms",
    "worst_disk_margin": "worst disk margin α",
    "max_Ms": "Ms limit",
    "min_disk_margin": "disk-margin limit",
    "min_gain_margin_dB": "gain-margin limit (dB)",
    "min_phase_margin_deg": "phase-margin limit (°)",
    "min_decay_rate": "decay-rate limit (1/s)",
    "min_damping": "damping limit",
    "sample_time": "T_s (s)",
    "delay_samples": "delay (samples)",
    "horizon": "horizon (s)",
    "J_L_width": "J_L range ratio",
    "grid_points": "J_L samples",
}


def _head(key: str) -> str:
    return _HEADS.get(key, key.replace("_", " "))


def _table(summary: Mapping[str, Any]) -> tuple[list[str], list[list[str]]]:
    keys = [axis["key"] for axis in summary["grid"]]
    head = ["#", *keys, *_SHOWN]
    rows = [
        [str(k + 1), *(_fmt(r["settings"][key]) for key in keys)] + [_fmt(r.get(c)) for c in _SHOWN]
        for k, r in enumerate(summary["rows"])
    ]
    return head, rows


def _lines(summary: Mapping[str, Any]) -> list[str]:
    c = summary["counts"]
    grid = "; ".join(axis["spec"] for axis in summary["grid"])
    tasks = summary["tasks"]
    lines = [
        f"{tasks} task{'' if tasks == 1 else 's'} over the grid {grid} on the study "
        f"{summary['study']}: {c['feasible']} feasible, {c['infeasible']} infeasible, "
        f"{c['failed']} failed.",
    ]
    kinds = _record_kinds(summary["rows"])
    if kinds:
        lines.append(
            f"Each task is tuned for the objective {', '.join(kinds)}: the column 'tuned "
            f"objective' is its value ({objective_label(kinds)}; lower is better); 'worst-case "
            "disturbance' is the disturbance objective of the same design (rad²·s), for "
            "comparison."
        )
    controllers = {r.get("controller") for r in summary["rows"] if r.get("controller")}
    if "goals" in kinds and len(controllers) > 1:
        lines.append(
            "With objective goals each task's targets are the goals of its own controller's "
            "paper gains (section IV): the tuned objective "
            "compares designs of one controller, the worst-case disturbance compares the "
            "controllers."
        )
    for row in summary["rows"]:
        if row["status"] == "failed":
            lines.append(
                f"Task {row['id']} failed after {row['attempts']} attempts: {row['error']}"
            )
    return lines


def sweep_sections(
    summary: Mapping[str, Any], figures: Sequence[tuple[str, str, str]] = (), prefix: str = ""
) -> list[dict[str, Any]]:
    """The sweep as sections of the report printer (:mod:`srcdob.reports.document`): the
    counts and the task table, then the figures (``(stem, caption, svg)``); from the data of
    ``sweep.json`` alone, so that ``srcdob report --sweep DIR`` can show a finished sweep.
    ``prefix`` starts the ids and titles (a section of a bigger report)."""
    from srcdob.reports.report.text import rich

    head, rows = _table(summary)
    blocks: list[dict[str, Any]] = [{"type": "p", "content": [line]} for line in _lines(summary)]
    blocks.append(
        {
            "type": "table",
            "id": f"{prefix}tab-sweep",
            "caption": ["The tasks in grid order (every value: sweep.csv)."],
            "head": [rich(_head(h)) for h in head],
            "rows": [[[_NAMES.get(c, c)] for c in r] for r in rows],
            "align": "r" * len(head),
            "size": "small",
        }
    )
    title = "Design sweep" if prefix else "Tasks"
    sections = [{"id": f"{prefix}sweep", "title": title, "level": 1, "blocks": blocks}]
    if figures:
        sections.append(
            {
                "id": f"{prefix}trade-offs",
                "title": "Trade-offs",
                "level": 2 if prefix else 1,
                "blocks": [
                    {"type": "fig", "id": f"{prefix}{stem}", "svg": svg, "caption": [caption]}
                    for stem, caption, svg in figures
                ],
            }
        )
    return sections


def sweep_markdown(sweep: Sweep, figures: Sequence[tuple[str, str]] = ()) -> str:
    """``sweep.md``: counts, the table of the tasks, links to the figures (every string as
    Markdown text, :func:`srcdob.reports.escape.md_text`: a study name or an error message
    cannot add a column or markup)."""
    head, rows = _table(sweep_summary(sweep))
    out = ["# Design sweep", "", *map(md_text, _lines(sweep_summary(sweep))), ""]
    out.append("| " + " | ".join(md_text(_head(h)) for h in head) + " |")
    out.append("|" + "|".join("---" for _ in head) + "|")
    out += ["| " + " | ".join(map(md_text, r)) + " |" for r in rows]
    out.append("")
    for stem, caption in figures:
        out += [f"![{caption}]({stem}.png)", ""]
    out.append("Every value of a task: `tasks/<id>.json`, `sweep.csv`, `sweep.json`.")
    return "\n".join(out) + "\n"


def load_sweep_sections(folder: str | Path, field: str = "folder") -> list[dict[str, Any]]:
    """The sections of :func:`sweep_sections` of a finished sweep's folder (its
    ``sweep.json`` and the SVG figures beside it), ids and titles prefixed for a report; an
    :class:`srcdob.errors.InputError` naming ``field`` when the folder holds no sweep."""
    import json

    from srcdob.errors import InputError
    from srcdob.io import GAINS_FILE_LIMIT, read_text_file

    root = Path(folder)
    path = root / "sweep.json"
    text = read_text_file(path, field, GAINS_FILE_LIMIT, "sweep summary")
    try:
        summary = json.loads(text)
    except (ValueError, RecursionError) as err:
        raise InputError(
            field, path.as_posix(), f"not a sweep.json of srcdob sweep ({err})"
        ) from None
    keys = ("study", "grid", "tasks", "counts", "rows")
    if not isinstance(summary, dict) or any(k not in summary for k in keys):
        raise InputError(field, path.as_posix(), "not a sweep.json of srcdob sweep")
    kinds = _record_kinds(summary["rows"] if isinstance(summary["rows"], list) else [])
    figures = []
    for stem in FIGURES:
        svg = root / f"{stem}.svg"
        if svg.is_file():
            text = read_text_file(svg, field, GAINS_FILE_LIMIT, "figure")
            figures.append((stem, caption(stem, kinds), text))
    try:
        sections = sweep_sections(summary, figures, prefix="sweep-")
    except (KeyError, TypeError, AttributeError, ValueError) as err:
        raise InputError(
            field, path.as_posix(), f"not a sweep.json of srcdob sweep ({err})"
        ) from None
    # what a report prints, checked and its figures sanitised as the report's own
    from srcdob.reports.report.files import FORMAT, check_report

    shell = {
        "format": FORMAT, "title": "", "subtitle": [], "date": "", "generator": "",
        "footer": "", "timestamp": [2000, 1, 1, 0, 0, 0], "sections": sections,
    }  # fmt: skip
    return list(check_report(shell, field, path.as_posix())["sections"])


def sweep_html(sweep: Sweep, figures: Sequence[tuple[str, str, str]] = ()) -> str:
    """``sweep.html``: the report printer's HTML (:func:`srcdob.reports.document.to_html`)
    with the counts, the table and the figures (``(stem, caption, svg)``)."""
    from srcdob._version import __version__
    from srcdob.reports.document import to_html

    report = {
        "title": f"Design sweep of {sweep.plan.study.name}",
        "subtitle": [["srcdob sweep: one robust tuning per grid point"]],
        "generator": f"srcdob {__version__}",
        "footer": f"srcdob {__version__}",
        "sections": sweep_sections(sweep_summary(sweep), figures),
    }
    return to_html(report)


def stage_sweep(stage: StagedOutput, sweep: Sweep) -> None:
    """Stage the summary set (see the module docstring) and the journal's files."""
    from srcdob.io import dumps_json

    tasks = stage.folder("tasks")
    for row in sweep.rows:
        if row.status != "failed":
            tasks.write_json(f"{row.id}.json", row.record())
    stage.write_text("sweep.csv", sweep_csv(sweep))
    stage.write_text("sweep.json", dumps_json(sweep_summary(sweep)))
    drawn = []
    for stem, caption, fig in _figures(sweep):
        files = {fmt: figure_bytes(fig, fmt) for fmt in FORMATS}
        for fmt, payload in files.items():
            stage.write_bytes(f"{stem}.{fmt}", payload)
        drawn.append((stem, caption, files["svg"].decode("utf-8")))
    stage.write_text("sweep.md", sweep_markdown(sweep, [(s, c) for s, c, _ in drawn]))
    stage.write_text("sweep.html", sweep_html(sweep, drawn))


class TaskFiles:
    """The journal of a sweep as files, ``<folder>/<task id>.json`` (the
    :class:`srcdob.pipeline.Journal` that ``srcdob sweep`` gives the pipeline): a finished row
    is written the moment it finishes, atomically; a resume reads a task's file back only
    when it is a valid record (:meth:`srcdob.pipeline.SweepRow.from_record`) of this task, on
    this study, with these settings, and with the content srcdob wrote (its digest in the
    folder's manifest) — anything else is run again, and ``warn`` hears why."""

    def __init__(self, folder: str | Path, warn: Callable[[str], None] | None = None) -> None:
        self.folder = Path(folder)
        self.warn = warn
        self.started = False

    def read(self, task: SweepTask, digest: str) -> SweepRow | None:
        import hashlib
        import json

        from srcdob.errors import InputError
        from srcdob.io import GAINS_FILE_LIMIT, read_manifest, read_text_file
        from srcdob.pipeline.sweep import SweepRow, matches

        path = self.folder / f"{task.id}.json"
        if not path.exists():
            return None
        listed = (read_manifest(self.folder) or {}).get(path.name) or ()
        try:
            text = read_text_file(path, "tasks", GAINS_FILE_LIMIT, "task file")
            if hashlib.sha256(text.encode("utf-8")).hexdigest() not in listed:
                raise InputError("tasks", path.name, "changed since srcdob wrote it")
            row = SweepRow.from_record(json.loads(text))
        except (InputError, ValueError, RecursionError) as err:
            problem = str(err)
        else:
            if matches(row, task, digest):
                return row
            problem = "another task's, study's or settings' record"
        if self.warn is not None:
            self.warn(
                f"{path.as_posix()}: not a finished task of this sweep ({problem}); run again"
            )
        return None

    def write(self, row: SweepRow) -> None:
        """Keep a finished row: the first one creates the folder and marks it srcdob's (in
        its parent's manifest too), so that nothing exists before the first result."""
        from srcdob.io import dumps_json, journal_write, list_in_manifest

        if not self.started:
            list_in_manifest(self.folder.parent, self.folder.name, folder_entry=True)
            self.started = True
        journal_write(self.folder, f"{row.id}.json", dumps_json(row.record()).encode())
