"""A finished stage of ``srcdob run`` as the command shows it: its files staged into the stage's
folder under ``--out`` (:data:`FOLDERS`) and the text its own command prints. Shared by
``srcdob run`` and the robot commands (which replay a joint's finished stages)."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING, Any

from srcdob.errors import CheckFailed

if TYPE_CHECKING:
    from srcdob.commands.progress import Display
    from srcdob.io import StagedOutput
    from srcdob.pipeline import StudyResults
    from srcdob.reports.codegen.library import Library

__all__ = ["FOLDERS", "replay", "write_stage"]

# stage -> its folder under --out (verify writes nothing)
FOLDERS = {
    "derive": "derivation",
    "analyse": "analysis",
    "simulate": "simulation",
    "tune": "tuning",
    "certify": "certificates",
}
# stage -> its field of StudyResults
_FIELDS = {
    "verify": "verification",
    "derive": "derivation",
    "analyse": "analysis",
    "simulate": "simulation",
    "tune": "tuning",
    "certify": "certificates",
    "compare": "tuned",
}


def write_stage(
    files: StagedOutput, stage: str, result: Any, show: Display, *, prefix: str = "srcdob"
) -> Library | None:
    """Stage the files of a finished stage and print what its own command prints; after the
    tuning, also the C library of its designs into ``codegen/`` (``prefix`` in front of every
    C name; :func:`srcdob.reports.codegen.stage_codegen`), which is returned for the report."""
    from srcdob.reports import outputs

    if isinstance(result, CheckFailed):  # e.g. an infeasible tuning spec: report, go on
        show.echo(f"srcdob {stage}: {result}", sys.stderr)
        return None
    if stage == "compare":  # the report's: nothing to write or print
        return None
    if result is None:
        show.echo(f"== srcdob {stage}: skipped (it needs the output of a failed stage)")
        return None
    if stage == "verify":
        show.echo(outputs.verification_text(result))
        return None
    folder = files.folder(FOLDERS[stage])
    if stage == "derive":
        outputs.write_derivation(folder, result)
        show.echo(outputs.derivation_text(result))
    elif stage == "analyse":
        outputs.write_analysis(folder, result)
        show.echo(outputs.analysis_text(result))
        if result.unstable:
            show.echo(f"srcdob analyse: {outputs.unstable_analysis_text(result)}", sys.stderr)
    elif stage == "simulate":
        outputs.write_simulation(folder, result)
        show.echo(outputs.simulation_text(result))
        if result.unstable:
            names = ", ".join(result.unstable)
            show.echo(f"srcdob simulate: unstable on the true plant: {names}", sys.stderr)
    elif stage == "tune":
        from srcdob.reports.codegen import stage_codegen

        outputs.write_tuning(folder, result)
        show.echo(outputs.tuning_text(result))
        library = stage_codegen(
            files.folder("codegen"), result.table, prefix=prefix, source="tuning/gains.json"
        )
        show.echo(
            f"codegen: the C99 controller library of the tuned designs, {len(library.files)} files"
        )
        return library
    else:
        outputs.write_certificates(folder, result)
        show.echo(outputs.certificates_text(result))
    return None


def replay(results: StudyResults, view: StagedOutput, *, prefix: str = "srcdob") -> Library | None:
    """The files and texts of a joint's finished stages, as ``srcdob run`` writes them while
    they finish (in the order they ran); the C library of its tuning, if any."""
    from srcdob.commands.progress import Display

    show = Display(quiet=True)
    library = None
    for stage in results.stages:
        if stage != "compare":
            show.echo(f"== srcdob {stage}")
        if stage in results.failures:
            write_stage(view, stage, CheckFailed(results.failures[stage]), show, prefix=prefix)
        else:
            made = write_stage(view, stage, getattr(results, _FIELDS[stage]), show, prefix=prefix)
            library = made if made is not None else library
    return library
