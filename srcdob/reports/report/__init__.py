"""The design report: one HTML file and one PDF from the results of ``srcdob run``.

One module per part: :mod:`.text` (numbers, prose with notation, blocks), :mod:`.context`
(what every section reads), a module per section (:mod:`.summary`, :mod:`.plant`,
:mod:`.derivation`, :mod:`.analysis`, :mod:`.tuning`, :mod:`.simulation`, :mod:`.gains`,
:mod:`.reproducibility`) and :mod:`.files` (HTML, PDF and the data file).

The report is the document an engineer sends to a colleague or attaches to a design review: a
summary first (recommended gains, guaranteed margins, what binds, the certificates' verdict, the
comparison with the paper and the baseline, warnings), then the plant, the derivation, the
frequency analysis, the tuning problem, the certificates, the time responses, the gain tables
and what is needed to reproduce it.

How it is built:

1. :func:`report_data` turns the result objects (never the output files) into the report's
   data (:mod:`srcdob.reports.document`): plain JSON holding exactly what the report shows,
   with the figures as SVG and the equations as trees of :mod:`srcdob.reports.maths`.
   ``srcdob run`` saves it as ``DIR/report/report.json``; ``srcdob report --from DIR`` prints
   the report again from it, byte for byte, without recomputing. The report computes
   nothing of the design: what it shows beyond the stages' files (the tuned design's time
   responses and sensitivities) is the pipeline's ``compare`` stage.
2. :func:`render_html` and :func:`render_pdf` print the data.

Why these formats and tools.  HTML: one self-contained file (inline CSS, figures as inline
SVG, equations as MathML, which Chromium, Firefox and Safari lay out natively) needs nothing on
the reader's machine and no network, and prints.  PDF: typst (the ``typst`` wheel on PyPI) is a
complete typesetter in one pip-installable binary with its fonts embedded (Libertinus Serif,
New Computer Modern Math, DejaVu Sans Mono), so no TeX installation is needed; it typesets
mathematics from a compact syntax (printed here from the same trees as the MathML), embeds SVG
as vector graphics, makes an outline with links and page numbers, writes real (searchable,
tagged) text, compiles a report in well under a second, and takes the PDF's creation date as an
argument, so that the output is deterministic.  The alternatives were heavier or weaker:
LaTeX needs a TeX installation; WeasyPrint needs Pango and cannot lay out MathML; a browser's
print-to-PDF needs a browser; matplotlib's PDF backend has no text flow.

Determinism: the same study gives the same bytes; the only date in either file is the report's
date, the current time unless ``SOURCE_DATE_EPOCH`` (seconds since 1970, UTC) fixes it.
User-provided strings (the study's name, file names, warnings that quote values) are text in
both outputs: escaped in HTML, string literals in typst.
"""

from __future__ import annotations

import datetime as _dt
from typing import TYPE_CHECKING, Any

from srcdob._version import __version__
from srcdob.reports.report import (
    analysis,
    derivation,
    gains,
    plant,
    reproducibility,
    simulation,
    summary,
    tuning,
)
from srcdob.reports.report.context import Context
from srcdob.reports.report.files import (
    FORMAT,
    REPORT_DATA,
    check_report,
    load_report_data,
    render_html,
    render_pdf,
    report_files,
    roundtrip,
    stage_report,
    write_report,
)
from srcdob.reports.report.text import User, fmt, report_time, rich

if TYPE_CHECKING:
    from srcdob.pipeline import StudyResults
    from srcdob.reports.codegen.library import Library

__all__ = [
    "FORMAT",
    "REPORT_DATA",
    "User",
    "check_report",
    "fmt",
    "has_content",
    "load_report_data",
    "render_html",
    "render_pdf",
    "report_data",
    "report_files",
    "report_time",
    "rich",
    "roundtrip",
    "stage_report",
    "write_report",
]


def has_content(results: StudyResults) -> bool:
    """Whether a stage produced something to report (every stage skipped or failed: no)."""
    stages = (
        results.verification,
        results.derivation,
        results.analysis,
        results.simulation,
        results.tuning,
        results.certificates,
    )
    return any(stage is not None for stage in stages)


def report_data(
    results: StudyResults,
    *,
    study_text: str | None = None,
    source: str | None = None,
    command: str = "srcdob run",
    date: _dt.datetime | None = None,
    codegen: Library | None = None,
) -> dict[str, Any]:
    """The report's data (see :mod:`srcdob.reports.document`) from the pipeline's results.

    ``study_text``: the study file as read (default: the study as TOML); ``source``: where it
    came from (a path, or the built-in study); ``command``: the command line that made the run;
    ``date``: the report's date (default :func:`report_time`); ``codegen``: the C library
    ``srcdob run`` wrote into ``codegen/`` (the gains section lists its files)."""
    date = date if date is not None else report_time()
    study = results.study
    text = study_text if study_text is not None else reproducibility.canonical_toml(study)
    where = source if source is not None else "the study object given to the library"
    b = Context(results, codegen)
    summary.build_summary(b)
    plant.build_plant(b, where)
    derivation.build_derivation(b)
    analysis.build_analysis(b)
    tuning.build_tuning(b)
    tuning.build_certificates(b)
    simulation.build_simulation(b)
    gains.build_gains(b)
    reproducibility.build_reproducibility(b, text, where, command)
    stamp = date.astimezone(_dt.UTC)
    status = (
        "infeasible specification"
        if "tune" in results.failures
        else ("all checks hold" if results.exit_code == 0 else "see the warnings")
    )
    return {
        "format": FORMAT,
        "title": f"Design report: {study.name}",
        "subtitle": [
            [
                "Self Resonance Cancellation control with the SRC disturbance observer (SRC + "
                "SRCDOB) for a two-inertia servo joint, against PID + DOB"
            ],
            [
                f"Study “{study.name}” · {status} · srcdob {__version__} · "
                f"{stamp.strftime('%Y-%m-%d %H:%M UTC')}"
            ],
        ],
        "date": stamp.strftime("%Y-%m-%d"),
        "timestamp": [stamp.year, stamp.month, stamp.day, stamp.hour, stamp.minute, stamp.second],
        "generator": f"srcdob {__version__}",
        "footer": f"Generated by srcdob {__version__} on {stamp.strftime('%Y-%m-%d %H:%M:%S UTC')} "
        f"from the study “{study.name}”.",
        "sections": b.sections,
    }
