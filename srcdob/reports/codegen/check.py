"""What a ``float`` build changes: the margins of each design with its numbers in binary32.

For every row of every design, at the ends of its J_L range and at their geometric mean, the
margins of the designed (double) controller and of the same program with every number rounded
to binary32 (:func:`srcdob.precision.single_precision`), both by
:func:`srcdob.precision.program_margins` on the true plant at that J_L. What the rounded
arithmetic does in closed loop is measured by ``simulate(..., single_precision=True)`` and by
the test suite's harness; it is not part of this table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from srcdob.margins import Margins
from srcdob.params import Implementation
from srcdob.precision import program_margins, single_precision
from srcdob.reports.codegen.common import program_of
from srcdob.reports.codegen.designs import Design

__all__ = ["MARGIN_FIELDS", "PrecisionRow", "precision_check"]

# (Margins attribute, name in the tables)
MARGIN_FIELDS = (
    ("Ms", "Ms"),
    ("disk_margin", "disk_margin"),
    ("gain_margin_abs_dB", "gain_margin_dB"),
    ("phase_margin_deg", "phase_margin_deg"),
)


@dataclass(frozen=True)
class PrecisionRow:
    """One design row at one J_L: its margins in double and with binary32 numbers."""

    controller: str
    row: str
    J_L: float
    double: Margins
    single: Margins

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "controller": self.controller,
            "row": self.row,
            "J_L": self.J_L,
            "stable": self.double.stable,
            "stable_single": self.single.stable,
        }
        for attr, name in MARGIN_FIELDS:
            out[name] = getattr(self.double, attr)
            out[f"{name}_single"] = getattr(self.single, attr)
        return out

    def largest_change(self) -> float:
        """The largest relative change of Ms, disk margin, GM and PM (nan if unstable)."""
        changes = []
        for attr, _ in MARGIN_FIELDS:
            a, b = getattr(self.double, attr), getattr(self.single, attr)
            if math.isfinite(a) and math.isfinite(b) and a != 0:
                changes.append(abs(b - a) / abs(a))
        return max(changes) if changes else math.nan


def _points(lo: float, hi: float) -> list[float]:
    return [lo] if hi <= lo else [lo, math.sqrt(lo * hi), hi]


def precision_check(
    designs: tuple[Design, ...], impl: Implementation, plant_at: Any
) -> tuple[PrecisionRow, ...]:
    """:class:`PrecisionRow` of every row of ``designs`` at its ends and middle; ``plant_at``
    gives the true plant at a J_L (the table's nominal plant with that J_L)."""
    rows = []
    for design in designs:
        for index, row in enumerate(design.rows):
            program = program_of(design, impl, index)
            rounded = single_precision(program)
            for J in _points(*row.J_L_range):
                plant = plant_at(J)
                rows.append(
                    PrecisionRow(
                        design.controller,
                        row.label,
                        J,
                        program_margins(program, row.controller, plant, impl),
                        program_margins(rounded, row.controller, plant, impl),
                    )
                )
    return tuple(rows)
