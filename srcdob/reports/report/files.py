"""Printing the report's data: HTML, PDF (typst), the data file and reading it back."""

from __future__ import annotations

import datetime as _dt
import json
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from srcdob.errors import InputError
from srcdob.io import dumps_json
from srcdob.reports.document import to_html, to_typst_source

if TYPE_CHECKING:
    from srcdob.io import StagedOutput

FORMAT = "srcdob-report/1"
REPORT_DATA = "report/report.json"  # under the run's directory


# ---------------------------------------------------------------------------------------------
# printing and files


def render_html(data: Mapping[str, Any]) -> str:
    """The report as one self-contained HTML file."""
    _check(data)
    return to_html(data)


def render_pdf(data: Mapping[str, Any]) -> bytes:
    """The report as PDF (typst; fonts embedded, system fonts ignored for determinism)."""
    import typst

    _check(data)
    stamp = data["timestamp"]
    source, figures = to_typst_source(data, stamp)
    year, month, day, hour, minute, second = (int(v) for v in stamp)
    when = _dt.datetime(year, month, day, hour, minute, second, tzinfo=_dt.UTC)
    with tempfile.TemporaryDirectory(prefix="srcdob-report-") as tmp:
        root = Path(tmp)
        for name, svg in figures.items():
            (root / name).write_text(svg, encoding="utf-8")
        (root / "report.typ").write_text(source, encoding="utf-8")
        pdf = typst.compile(
            str(root / "report.typ"),
            root=str(root),
            format="pdf",
            ignore_system_fonts=True,
            timestamp=when,
        )
    if not isinstance(pdf, bytes):
        raise TypeError("typst returned no PDF")
    return pdf


def _check(data: Mapping[str, Any]) -> None:
    if not isinstance(data, Mapping) or data.get("format") != FORMAT:
        found = data.get("format") if isinstance(data, Mapping) else type(data).__name__
        raise InputError("report.json", found, f"not report data of format {FORMAT}")


def report_files(data: Mapping[str, Any], *, save_data: bool = True) -> dict[str, bytes]:
    """``report.html``, ``report.pdf`` and (``save_data``) ``report/report.json`` as bytes."""
    files = {"report.html": render_html(data).encode("utf-8"), "report.pdf": render_pdf(data)}
    if save_data:
        files[REPORT_DATA] = dumps_json(data).encode("utf-8")
    return files


def stage_report(stage: StagedOutput, data: Mapping[str, Any], *, save_data: bool = True) -> None:
    """Add the report's files (:func:`report_files`) to an output being staged."""
    for name, payload in report_files(data, save_data=save_data).items():
        stage.write_bytes(name, payload)


def write_report(out: str | Path, data: Mapping[str, Any], *, save_data: bool = True) -> list[Path]:
    """``out/report.html``, ``out/report.pdf`` and (``save_data``) ``out/report/report.json``
    written beside a finished run's other files (``srcdob report --from``), each replaced
    atomically. Both documents are printed before anything is written."""
    from srcdob.io import add_to_output

    files = report_files(data, save_data=save_data)
    return add_to_output(Path(out), files)


def load_report_data(run_dir: str | Path) -> dict[str, Any]:
    """The report data a run saved in ``run_dir/report/report.json``."""
    path = Path(run_dir) / REPORT_DATA
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise InputError(
            "run_dir",
            str(run_dir),
            f"no report data ({path.as_posix()}: "
            f"{err.strerror or 'cannot be read'}); run srcdob run first",
        ) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError("run_dir", path.as_posix(), f"not valid JSON ({err})") from None
    _check(data)
    return dict(data)


def roundtrip(data: Mapping[str, Any]) -> dict[str, Any]:
    """The data as ``report.json`` holds it (what ``--from`` reads back): printing from this
    makes a fresh build and a rebuild byte-identical."""
    return dict(json.loads(dumps_json(data)))
