"""``srcdob verify``: every identity checked exactly, and the paper's errata (exit 1 on failure)."""

from __future__ import annotations

import argparse
import json
import textwrap

from srcdob.commands import add_config, study_from_args

__all__ = ["add_arguments", "render_table", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object instead")


def render_table(checks: list[dict[str, object]], errata: list[dict[str, object]]) -> str:
    """The human-readable verification table and errata list."""
    lines = [f"{'check':<26} {'equations':<14} {'holds':<6} claim"]
    lines.append("-" * 100)
    for c in checks:
        eqs = ", ".join(str(e) for e in c["equations"])  # type: ignore[attr-defined]
        claim = textwrap.wrap(str(c["claim"]), 52) or [""]
        lines.append(f"{c['id']:<26} {eqs:<14} {'yes' if c['holds'] else 'NO':<6} {claim[0]}")
        lines += [" " * 48 + more for more in claim[1:]]
    failed = [c for c in checks if not c["holds"]]
    lines.append("")
    lines.append(f"{len(checks) - len(failed)} of {len(checks)} checks hold")
    lines.append("")
    lines.append(f"{'erratum':<10} {'status':<11} note")
    lines.append("-" * 100)
    for e in errata:
        note = textwrap.wrap(str(e["note"]), 77) or [""]
        lines.append(f"{e['equation']!s:<10} {e['status']!s:<11} {note[0]}")
        lines += [" " * 22 + more for more in note[1:]]
    counts = {s: sum(e["status"] == s for e in errata) for s in ("holds", "convention", "wrong")}
    lines.append("")
    lines.append(", ".join(f"{v} {k}" for k, v in counts.items()))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    study_from_args(args)  # validates --config; the identities are symbolic
    from srcdob.symbolic.checks import run_checks
    from srcdob.symbolic.errata import errata

    checks = [c.as_dict() for c in run_checks()]
    found = [e.as_dict() for e in errata()]
    if args.json:
        print(json.dumps({"checks": checks, "errata": found}, indent=2, ensure_ascii=False))
    else:
        print(render_table(checks, found))
    return 0 if all(c["holds"] for c in checks) else 1
