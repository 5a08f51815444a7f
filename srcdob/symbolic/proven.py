"""The exact checks and the errata as last proven for this version of the symbolic code.

The identities are symbolic: their outcome depends on the code of :mod:`srcdob.symbolic` and
on sympy, never on a study. ``srcdob verify`` proves all of them every time it runs; ``srcdob
run`` takes their outcome from ``srcdob/data/verification.json`` when that file was made from
the same symbolic code and sympy version (its digest), and proves them afresh otherwise.
:func:`regenerate` rewrites the file; ``tests/test_checks.py`` proves every identity again and
checks that the file says what the proof says, so a stale or edited file fails the suite.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from srcdob.symbolic.checks import Check
from srcdob.symbolic.errata import Erratum

__all__ = ["SHIPPED", "regenerate", "shipped", "symbolic_digest", "write_shipped"]

SHIPPED = Path(__file__).parents[1] / "data" / "verification.json"


def symbolic_digest() -> str:
    """SHA-256 of the symbolic code (every module of :mod:`srcdob.symbolic`) and the sympy
    version: what the checks' outcome depends on."""
    import sympy as sp

    here = Path(__file__).parent
    sources = [
        (f.name, hashlib.sha256(f.read_bytes()).hexdigest()) for f in sorted(here.glob("*.py"))
    ]
    payload = {"sources": sources, "sympy": sp.__version__}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _check(data: dict[str, Any]) -> Check:
    return Check(
        str(data["id"]),
        tuple(str(e) for e in data["equations"]),
        str(data["claim"]),
        bool(data["holds"]),
        str(data["detail"]),
    )


def _erratum(data: dict[str, Any]) -> Erratum:
    return Erratum(**{key: str(value) for key, value in data.items()})


def shipped(path: Path = SHIPPED) -> tuple[tuple[Check, ...], tuple[Erratum, ...]] | None:
    """The checks and errata of ``path`` when it was made from this symbolic code (``None``
    when it is missing, unreadable or made from other code)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(data, dict) or data.get("digest") != symbolic_digest():
            return None
        return (
            tuple(_check(c) for c in data["checks"]),
            tuple(_erratum(e) for e in data["errata"]),
        )
    except (OSError, ValueError, KeyError, TypeError):
        return None


def write_shipped(
    checks: tuple[Check, ...], errata: tuple[Erratum, ...], path: Path = SHIPPED
) -> None:
    """Write the outcome of a proof with the digest of the code that proved it."""
    data = {
        "digest": symbolic_digest(),
        "checks": [c.as_dict() for c in checks],
        "errata": [e.as_dict() | {"derived_kind": e.derived_kind} for e in errata],
    }
    path.write_text(json.dumps(data, ensure_ascii=False, indent=1) + "\n", encoding="utf-8")


def regenerate() -> Path:
    """Prove every identity and rewrite the shipped file (after a change to the symbolic code
    or to sympy): ``python -c "import srcdob.symbolic.proven as p; p.regenerate()"``."""
    from srcdob.symbolic.checks import run_checks
    from srcdob.symbolic.errata import errata

    write_shipped(tuple(run_checks()), tuple(errata()))
    return SHIPPED
