"""``srcdob codegen``: the tuned controllers as a C99 library for the drive.

:func:`generate` prints the designs of a gain table (the table's controller with its rows and
its interpolating schedule, and the baseline of its comparison) as C99 source from the
controller's block description (:func:`srcdob.digital.controller_program`), the one that
margins, tables and simulations analyse; :class:`srcdob.runtime.DriveController` steps the
same description in Python, bit for bit what the ``double`` build computes.
:func:`stage_codegen` stages the files into an output folder. See
:mod:`srcdob.reports.codegen.library` for the files.
"""

from __future__ import annotations

from srcdob.io import StagedOutput
from srcdob.optimise.tables import GainTable
from srcdob.reports.codegen.designs import Design, DesignRow, designs_of
from srcdob.reports.codegen.library import Library, generate

__all__ = ["Design", "DesignRow", "Library", "designs_of", "generate", "stage_codegen"]


def stage_codegen(
    stage: StagedOutput,
    table: GainTable,
    *,
    prefix: str = "srcdob",
    source: str = "gains.json",
    digest: str | None = None,
    check: bool = True,
) -> Library:
    """Stage the C library of ``table`` (:func:`generate` with these arguments) into
    ``stage``, every file at the top of that folder, and return it.

    As a stage of ``srcdob run``, after the tuning stage and from its result
    (:class:`srcdob.pipeline.Tuning`), beside :func:`srcdob.reports.outputs.write_tuning`::

        library = stage_codegen(stage.folder("codegen"), tuning.table,
                                source="tuning/gains.json")

    writes ``DIR/codegen/`` (about 1 s on the default study, most of it the single-precision
    margins; ``check=False`` skips them). ``digest=None`` is the SHA-256 of
    :func:`srcdob.optimise.tables.to_json` of the table, which is the byte content of the
    ``tuning/gains.json`` that ``write_tuning`` stages, so every generated file names that
    file exactly. For a robot, one library per joint into ``DIR/<joint>/codegen/`` with
    ``prefix=f"srcdob_{name}"`` (``-`` as ``_``) keeps the joints' symbols apart, so that
    they link into one firmware. Nothing here reads or writes outside ``stage``; the same
    table gives the same bytes.

    The report's gains section (:mod:`srcdob.reports.report.gains`) lists the files from the
    returned library, which the run's results should carry (the report computes nothing):
    ``library.about`` maps each file name, in name order, to one line on what it holds (the
    same list is ``codegen.json`` ``files``) — a table of ``codegen/<name>`` and that line —
    and ``library.check`` (:class:`srcdob.reports.codegen.check.PrecisionRow`, ``as_dict()``;
    also ``codegen.json`` ``single_precision_margins``) gives the margins with the numbers
    rounded to single precision, whose largest relative change (``largest_change()``) is the
    one number worth quoting.
    """
    library = generate(table, prefix=prefix, source=source, digest=digest, check=check)
    for name, text in library.files.items():
        stage.write_text(name, text)
    return library
