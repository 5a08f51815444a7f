"""The designs a gain table hands to the drive: its rows, its interpolating schedule, its baseline.

A ``gains.json`` of ``srcdob tune`` holds one controller's rows (the robust design for the whole
J_L range, then one per schedule bin), the interpolating schedule of that controller in
``meta.scheduled`` and, in ``meta.comparison``, the baseline controller tuned under the same
constraints (PID+DOB beside SRC+SRCDOB, or the other way round). :func:`designs_of` turns them
into :class:`Design` objects: controllers rebuilt from the file alone, as
:meth:`srcdob.optimise.tables.GainTable.controller_of` does, each row checked against the
difference equations the file stores.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from srcdob.controllers import Controller, make_controller
from srcdob.digital import difference_equations
from srcdob.errors import InputError
from srcdob.optimise.schedule import ScheduledDesign
from srcdob.optimise.tables import SRC_TYPES, GainTable
from srcdob.params import Study

__all__ = ["TAGS", "Design", "DesignRow", "designs_of", "scheduled_design", "study_of"]

# controller name -> the C identifier part of its files and functions
TAGS = {"src+srcdob": "src_srcdob", "pid+dob": "pid_dob", "src": "src", "pid": "pid"}
_REL = 1e-12  # stored difference equations against the rebuilt controller's


@dataclass(frozen=True)
class DesignRow:
    """One gain set: ``label`` (as ``meta.rows`` names it), the J_L range it covers and the
    controller (designed with ``controller.nominal.J_L``)."""

    label: str
    J_L_range: tuple[float, float]
    controller: Controller


@dataclass(frozen=True)
class Design:
    """One controller type for the drive: its rows (the robust design first, then the bins of
    the binned schedule, ``first_bin`` onwards), its interpolating schedule (``None`` if the
    file has none for it) and where it comes from (``source``)."""

    controller: str
    rows: tuple[DesignRow, ...]
    first_bin: int
    schedule: ScheduledDesign | None
    b_mn_zero: bool
    source: str

    @property
    def tag(self) -> str:
        return TAGS[self.controller]


def study_of(table: GainTable) -> Study:
    """The study the table was tuned for (plant, uncertainty, implementation)."""
    return Study(
        name=str(table.meta.get("study", "gain table")),
        plant=table.plant,
        uncertainty=dict(table.uncertainty),
        implementation=table.implementation,
    )


def _number(field: str, value: object, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(field, value, "must be a finite number")
    if positive and not value > 0:
        raise InputError(field, value, "must be > 0")
    return float(value)


def _pair(field: str, value: object) -> tuple[float, float]:
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise InputError(field, value, "must be [low, high]")
    lo, hi = (_number(f"{field}[{i}]", v, positive=True) for i, v in enumerate(value))
    if lo > hi:
        raise InputError(field, list(value), "must satisfy low <= high")
    return lo, hi


def scheduled_design(meta: Mapping[str, Any], controller: str) -> ScheduledDesign | None:
    """The interpolating schedule of ``meta.scheduled`` (``None`` when the table has none, or
    one for another controller, or only the reason it is infeasible), its fields checked."""
    raw = meta.get("scheduled")
    if not isinstance(raw, Mapping) or "omega_C_coefficients" not in raw:
        return None
    if raw.get("controller") != controller:
        return None
    where = "meta.scheduled"
    coefficients = []
    for key in ("omega_C_coefficients", "omega_Q_coefficients"):
        values = raw.get(key)
        if not isinstance(values, list) or not 1 <= len(values) <= 8:
            raise InputError(f"{where}.{key}", values, "must be a list of 1 to 8 numbers")
        coefficients.append(tuple(_number(f"{where}.{key}[{i}]", v) for i, v in enumerate(values)))
    if len(coefficients[0]) != len(coefficients[1]):
        raise InputError(f"{where}.omega_Q_coefficients", list(coefficients[1]), "degree differs")
    b_mn_zero = raw.get("b_mn_zero", True)
    if not isinstance(b_mn_zero, bool):
        raise InputError(f"{where}.b_mn_zero", b_mn_zero, "must be true or false")
    half_span = _number(f"{where}.half_span", raw.get("half_span"))
    if half_span < 0:
        raise InputError(f"{where}.half_span", half_span, "must be >= 0")
    return ScheduledDesign(
        controller,
        _pair(f"{where}.J_L_range", raw.get("J_L_range")),
        _number(f"{where}.center", raw.get("center"), positive=True),
        half_span,
        coefficients[0],
        coefficients[1],
        (
            _pair(f"{where}.omega_C_bounds", raw.get("omega_C_bounds")),
            _pair(f"{where}.omega_Q_bounds", raw.get("omega_Q_bounds")),
        ),
        b_mn_zero,
        (),
        (),
        tuple(str(v) for v in raw.get("violations", ()) or ()),
    )


def _check_blocks(table: GainTable, index: int, ctrl: Controller) -> None:
    """The row's stored difference equations must be those of the controller it describes."""
    stored = table.rows[index].difference_equations
    if not stored:
        return
    expected = difference_equations(ctrl, table.implementation)["blocks"]
    for name in sorted(set(stored) | set(expected)):
        if name not in stored or name not in expected:
            raise InputError(f"rows[{index}].difference_equations", sorted(stored), "blocks differ")
        for part in ("b", "a"):
            got, want = getattr(stored[name], part), expected[name][part]
            scale = max(abs(v) for v in want) or 1.0
            if len(got) != len(want) or any(
                abs(g - w) > _REL * scale for g, w in zip(got, want, strict=False)
            ):
                raise InputError(
                    f"rows[{index}].difference_equations.{name}.{part}",
                    list(got),
                    f"must be {want!r}, the block of the row's omega_C, omega_Q",
                )


def _labels(table: GainTable) -> list[str]:
    names = table.meta.get("rows")
    if isinstance(names, list) and len(names) == len(table.rows):
        return [str(n) for n in names]
    return ["robust design for the whole range"] + [
        f"schedule bin {i}" for i in range(1, len(table.rows))
    ]


def _baseline(table: GainTable) -> Design | None:
    """The other controller of ``meta.comparison``, tuned under the same constraints."""
    comparison = table.meta.get("comparison")
    if not isinstance(comparison, list):
        return None
    tuning = table.meta.get("tuning")
    b_mn_zero = True
    if isinstance(tuning, Mapping) and isinstance(tuning.get("b_mn_zero"), bool):
        b_mn_zero = tuning["b_mn_zero"]
    for index, entry in enumerate(comparison):
        if not isinstance(entry, Mapping):
            continue
        name, label = entry.get("controller"), entry.get("label")
        if (
            name == table.controller
            or name not in TAGS
            or not isinstance(label, str)
            or not label.startswith("tuned ")
            or "infeasible" in entry
        ):
            continue
        where = f"meta.comparison[{index}]"
        omega_C = _number(f"{where}.omega_C", entry.get("omega_C"), positive=True)
        raw_Q = entry.get("omega_Q")
        omega_Q = None if raw_Q is None else _number(f"{where}.omega_Q", raw_Q, positive=True)
        ctrl = make_controller(str(name), table.plant, omega_C, omega_Q, b_mn_zero=b_mn_zero)
        lo, hi = table.uncertainty.get("J_L", (table.plant.J_L, table.plant.J_L))
        row = DesignRow(f"{label}: robust design for the whole range", (lo, hi), ctrl)
        return Design(
            str(name), (row,), 1, None, b_mn_zero, f"gains.json meta.comparison: {label!r}"
        )
    return None


def designs_of(table: GainTable) -> tuple[Design, ...]:
    """The table's own controller (every row, the interpolating schedule) and the baseline of
    its comparison, when there is one (see the module docstring)."""
    rows = []
    for index, (row, label) in enumerate(zip(table.rows, _labels(table), strict=True)):
        ctrl = table.controller_of(row)
        _check_blocks(table, index, ctrl)
        rows.append(DesignRow(label, row.J_L_range, ctrl))
    src = table.controller in SRC_TYPES
    b_mn_zero = bool(table.rows[0].b_mn_zero) if src else True
    if src and any(bool(r.b_mn_zero) != b_mn_zero for r in table.rows):
        raise InputError("rows[].b_mn_zero", [r.b_mn_zero for r in table.rows], "must agree")
    own = Design(
        table.controller,
        tuple(rows),
        1,
        scheduled_design(table.meta, table.controller),
        b_mn_zero,
        "gains.json rows" + (" and meta.scheduled" if "scheduled" in table.meta else ""),
    )
    baseline = _baseline(table)
    return (own,) if baseline is None else (own, baseline)
