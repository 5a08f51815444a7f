"""Stages 1 and 2, exact (sympy): the identities of the derivation and the errata, and the
derived expressions with the study's numbers."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from srcdob.params import Study
from srcdob.pipeline._common import check_study

if TYPE_CHECKING:
    from srcdob.symbolic.artifacts import Derivation
    from srcdob.symbolic.checks import Check
    from srcdob.symbolic.errata import Erratum

__all__ = ["Verification", "derive_study", "verify_study"]


@dataclass(frozen=True)
class Verification:
    """The exact checks of the derivation and the errata of the paper."""

    checks: tuple[Check, ...]
    errata: tuple[Erratum, ...]
    # False: the outcome of the last proof of this symbolic code (srcdob/data/verification.json,
    # :mod:`srcdob.symbolic.proven`), not proven again in this process
    proven_now: bool = True

    @property
    def holds(self) -> bool:
        """Whether every check holds (``srcdob verify`` exits 1 otherwise)."""
        return all(c.holds for c in self.checks)

    def as_dict(self) -> dict[str, Any]:
        return {
            "checks": [c.as_dict() for c in self.checks],
            "errata": [e.as_dict() for e in self.errata],
        }


def verify_study(study: Study, *, reuse: bool = False) -> Verification:
    """Every identity checked by polynomial arithmetic, and the errata. The identities are
    symbolic: the study only has to be valid. ``reuse`` (``srcdob run``): the outcome shipped
    for this very symbolic code and sympy (:mod:`srcdob.symbolic.proven`) when there is one,
    instead of proving everything again (``srcdob verify`` always proves)."""
    check_study(study)
    if reuse:
        from srcdob.symbolic.proven import shipped

        known = shipped()
        if known is not None:
            return Verification(*known, proven_now=False)
    from srcdob.symbolic.checks import run_checks
    from srcdob.symbolic.errata import errata

    return Verification(tuple(run_checks()), tuple(errata()))


def derive_study(study: Study, verification: Verification | None = None) -> Derivation:
    """The derived expressions, the checks and errata, and the study's numbers (resonance,
    anti-resonance, α…δ). ``verification`` reuses the checks of :func:`verify_study`."""
    from srcdob.symbolic.artifacts import derivation

    check_study(study)
    if verification is None:
        return derivation(study.plant.as_dict())
    return derivation(study.plant.as_dict(), checks=verification.checks, errata=verification.errata)
