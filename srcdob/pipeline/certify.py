"""Stage 6, certificates: LMI proofs of robust stability of a design or of every row of a gain
table, and the check that a gain table supports what it claims."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from srcdob.controllers import Controller, paper_controllers
from srcdob.params import LOOPS, Loop, Study
from srcdob.pipeline._common import check_study
from srcdob.validate import choice

if TYPE_CHECKING:
    from srcdob.optimise.certify import Certificate
    from srcdob.optimise.tables import GainTable

__all__ = [
    "CERTIFIED_LOOPS",
    "CertificateSet",
    "certify_design",
    "certify_table",
    "check_table",
    "study_of_table",
]

# the order in which certificates are listed
CERTIFIED_LOOPS: tuple[Loop, ...] = ("continuous", "digital")


@dataclass(frozen=True)
class CertificateSet:
    """LMI certificates: ``(design label, certificate)`` pairs, one per design and loop."""

    study: Study
    certificates: tuple[tuple[str, Certificate], ...]

    @property
    def unstable(self) -> bool:
        """Whether a design is unstable at a sampled J_L (``srcdob certify`` exits 1)."""
        return any(not cert.grid_stable for _, cert in self.certificates)

    def as_dict(self) -> dict[str, Any]:
        return {
            "certificates": [
                {"design": label, **cert.as_dict()} for label, cert in self.certificates
            ]
        }


def _loops(loops: Loop | Sequence[Loop]) -> tuple[Loop, ...]:
    chosen = (loops,) if isinstance(loops, str) else tuple(loops)
    for loop in chosen:
        choice("loop", loop, LOOPS, reason="must be digital or continuous")
    return chosen


def _certify(
    study: Study,
    designs: Sequence[tuple[str, Controller, tuple[float, float]]],
    loops: Loop | Sequence[Loop],
    fast: bool,
) -> CertificateSet:
    from srcdob.optimise.certify import certify

    chosen = _loops(loops)
    out = []
    for label, ctrl, J_L_range in designs:
        for loop in chosen:
            cert = certify(
                ctrl, study, loop=loop, J_L_range=J_L_range, bisections=0 if fast else 10
            )
            out.append((label, cert))
    return CertificateSet(study, tuple(out))


def certify_design(
    study: Study,
    ctrl: Controller | None = None,
    *,
    label: str | None = None,
    loops: Loop | Sequence[Loop] = CERTIFIED_LOOPS,
    J_L_range: tuple[float, float] | None = None,
    fast: bool = False,
) -> CertificateSet:
    """Certificates of one design (default: the paper's SRC+SRCDOB) over the study's J_L
    range, for the continuous and the digital loop (``loops``). ``fast`` proves stability
    without refining the certified decay rate."""
    check_study(study)
    if ctrl is None:
        ctrl = paper_controllers(study.plant)["src+srcdob"]
        label = label or "paper src+srcdob (omega_C = 50π)"
    rng = J_L_range if J_L_range is not None else study.range_of("J_L")
    return _certify(study, [(label or ctrl.name, ctrl, rng)], loops, fast)


def study_of_table(table: GainTable, name: str) -> Study:
    """The study a gain table was tuned for: its nominal plant, uncertainty and implementation."""
    return Study(
        name=name,
        plant=table.plant,
        uncertainty=dict(table.uncertainty),
        implementation=table.implementation,
    )


def check_table(table: GainTable, *, rtol: float = 1e-6) -> list[str]:
    """What a gain table claims that its own contents do not support, one sentence per finding
    (empty when every row holds):

    * the stored difference-equation coefficients (what the firmware runs) must be those of the
      controller its ω_C, ω_Q and nominal values describe (relative ``1e-12`` of each block's
      largest coefficient);
    * the stored ``stable`` flag and every ``worst_*`` value must agree (``rtol``) with the
      row's own robustness evaluation over its J_L range, with the table's grid.
    """
    from srcdob.digital import difference_equations
    from srcdob.optimise.robustness import Box, robustness

    study = study_of_table(table, "gain table")
    points = int(table.meta.get("tuning", {}).get("grid_points", 9))
    problems = []
    for k, row in enumerate(table.rows):
        ctrl = table.controller_of(row)
        expected = difference_equations(ctrl, table.implementation)["blocks"]
        for name, stored in sorted(row.difference_equations.items()):
            want = expected.get(name)
            if want is None:
                problems.append(f"row {k}: block {name} is not part of this controller")
                continue
            for part, got in (("b", stored.b), ("a", stored.a)):
                ref = list(want[part])
                scale = max((abs(x) for x in ref), default=1.0) or 1.0
                if len(got) != len(ref) or any(
                    abs(g - r) > 1e-12 * scale for g, r in zip(got, ref, strict=False)
                ):
                    problems.append(
                        f"row {k}: block {name}.{part} = {list(got)} disagrees with ω_C = "
                        f"{row.omega_C:.6g}, ω_Q = {_fmt_number(row.omega_Q)} and the nominal "
                        f"plant (expected {ref})"
                    )
        box = Box.from_study(study, _pair(row.J_L_range))
        report = robustness(ctrl, box, table.implementation, points=points)
        if report.stable != row.stable:
            problems.append(
                f"row {k}: stable = {row.stable} is not what its eigenvalues say ({report.verdict})"
            )
        for key, value in report.worst_fields().items():
            stored_value = getattr(row, key)
            if not key.endswith("_J_L") and not _agrees(stored_value, value, rtol):
                problems.append(f"row {k}: {key} = {stored_value:.6g}, re-evaluated {value:.6g}")
    return problems


def _fmt_number(value: float | None) -> str:
    return "none" if value is None else f"{value:.6g}"


def _agrees(a: float, b: float, rtol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= rtol * max(abs(a), abs(b), 1e-300)


def certify_table(
    table: GainTable,
    *,
    loops: Loop | Sequence[Loop] = CERTIFIED_LOOPS,
    fast: bool = False,
    name: str = "gain table",
) -> CertificateSet:
    """Certificates of every row of a gain table over the row's own J_L range, against the
    study the table was tuned for (:func:`study_of_table`), rebuilt from the table alone."""
    study = study_of_table(table, name)
    designs = [
        (f"row {k} ({table.controller})", table.controller_of(row), _pair(row.J_L_range))
        for k, row in enumerate(table.rows)
    ]
    return _certify(study, designs, loops, fast)


def _pair(values: Sequence[float]) -> tuple[float, float]:
    lo, hi = values
    return float(lo), float(hi)
