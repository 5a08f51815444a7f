"""``srcdob codegen``: the tuned controllers of a ``gains.json`` as a C99 library for the drive.

Writes into ``--out`` the C source of the table's controller (every row, the binned schedule's
row selection, the interpolating schedule) and of the baseline in its comparison, printed from
the block description that srcdob analyses, with ``README.md`` (the integration example,
timing, switching, anti-windup, the single-precision margins) and ``codegen.json``.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import sys

from srcdob.errors import InputError
from srcdob.io import staged_output

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--gains", metavar="FILE", required=True, help="gains.json of `srcdob tune` or `run`"
    )
    parser.add_argument("--out", metavar="DIR", required=True, help="directory to write into")
    parser.add_argument(
        "--prefix",
        default="srcdob",
        help="C identifier in front of every file, type and function (default: srcdob)",
    )
    parser.add_argument(
        "--no-check",
        action="store_true",
        help="skip the margins with single-precision numbers (about 1 s)",
    )


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from srcdob.io import GAINS_FILE_LIMIT, read_text_file
    from srcdob.optimise.tables import from_json
    from srcdob.reports.codegen import stage_codegen

    text = read_text_file(args.gains, "--gains", GAINS_FILE_LIMIT, "gains file")
    try:
        table = from_json(text)
    except RecursionError:
        raise InputError("--gains", args.gains, "not a gains.json (nested too deeply)") from None
    except InputError as err:
        raise InputError(f"--gains {args.gains}: {err.field}", err.value, err.problem) from None
    except (ValueError, KeyError, TypeError) as err:
        raise InputError(
            "--gains", args.gains, f"not a gains.json of srcdob tune ({err})"
        ) from None
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    try:
        with staged_output(args.out) as stage:
            library = stage_codegen(
                stage,
                table,
                prefix=args.prefix,
                source=Path(args.gains).name,
                digest=digest,
                check=not args.no_check,
            )
    except InputError as err:
        if err.field == "prefix":
            raise InputError("--prefix", err.value, err.problem) from None
        raise InputError(f"--gains {args.gains}: {err.field}", err.value, err.problem) from None
    for design in library.designs:
        rows = ", ".join(f"{r.label} (ω_C {r.controller.omega_C:.4g})" for r in design.rows)
        extra = "; interpolating schedule" if design.schedule is not None else ""
        sets = f"{len(design.rows)} gain set" + "s" * (len(design.rows) > 1)
        print(f"{design.controller}: {sets}: {rows}{extra}")
    if library.check:
        worst = max(
            (row.largest_change() for row in library.check if math.isfinite(row.largest_change())),
            default=math.nan,
        )
        same = all(row.double.stable == row.single.stable for row in library.check)
        print(
            f"single precision: margins change by at most {worst:.2g} (relative) over "
            f"{len(library.check)} checks; stability {'unchanged' if same else 'CHANGES'}"
        )
    print(f"wrote {args.out}/: {', '.join(library.names())}", file=sys.stderr)
    return 0
