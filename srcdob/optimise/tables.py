"""Gain tables: one data structure (rows of tuned gains), ``gains.json`` and its reader.

A :class:`GainTable` is what ``srcdob tune`` produces: the nominal plant, the uncertainty box,
the implementation, the controller name and one :class:`GainRow` per range of ``J_L`` (one row
for the robust design, one per bin for the schedule).  :func:`to_json` writes ``gains.json``
and :func:`from_json` reads it back, so every row's claims can be re-checked from that file
alone; the CSV, Markdown, LaTeX and C writers are in :mod:`srcdob.reports.gain_tables`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

from srcdob import validate
from srcdob.controllers import CONTROLLER_NAMES, Controller, controller_gains, make_controller
from srcdob.digital import q_pole
from srcdob.errors import InputError
from srcdob.io import dumps_json
from srcdob.optimise.metrics import worst_where
from srcdob.params import PLANT_KEYS, Implementation, TwoInertiaParams

__all__ = [
    "DifferenceEquation",
    "GainRow",
    "GainTable",
    "from_json",
    "gain_fields",
    "to_json",
]

SRC_TYPES = ("src", "src+srcdob")  # controllers with the SRC parameters α…δ
_OBSERVER_TYPES = ("src+srcdob", "pid+dob")
_SRC_PARAMS = ("alpha", "beta", "gamma", "delta")
_OBSERVER_PARAMS = ("omega_Q", "q_pole", "q_gain")
_NONFINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}  # as srcdob.io writes them
_REL = 1e-12  # consistency of values that are formulas of each other (exact up to rounding)


def _float(name: str, value: object, *, finite: bool = True) -> float:
    if not finite and isinstance(value, str) and value in _NONFINITE:
        return _NONFINITE[value]
    return validate.number(name, value, allow_inf=not finite, allow_nan=not finite)


@dataclass(frozen=True)
class DifferenceEquation:
    """A discrete block ``B(z⁻¹)/A(z⁻¹)``, coefficients in powers of ``z⁻¹`` (as ``lfilter``).

    ``a[0] y[k] = Σᵢ b[i] u[k−i] − Σ_{i≥1} a[i] y[k−i]``.

    >>> DifferenceEquation(b=[0.0, 0.25], a=[1.0, -0.75]).b
    (0.0, 0.25)
    """

    b: tuple[float, ...]
    a: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("b", "a"):
            values = getattr(self, name)
            if isinstance(values, str | bytes) or not isinstance(values, Sequence):
                raise InputError(name, values, "must be a list of numbers")
            if not values:
                raise InputError(name, list(values), "must not be empty")
            object.__setattr__(self, name, tuple(_float(name, v) for v in values))
        if self.a[0] == 0:
            raise InputError("a", list(self.a), "leading coefficient a[0] must be non-zero")

    def as_dict(self) -> dict[str, list[float]]:
        return {"b": list(self.b), "a": list(self.a)}


@dataclass(frozen=True)
class GainRow:
    """One tuned design and its worst-case robustness over the load-inertia range it covers.

    ``nominal_J_L``: the load inertia the controller is designed with (the table's plant gives
    the other nominal values); ``b_mn_zero``: the ``B_Mn = 0`` design of section III-C (``None``
    for the PID types); ``omega_C``, ``omega_Q``: feedback root (section IV) and Q-filter
    cut-off (eq. (21)), rad/s;
    ``alpha``…``delta``: SRC parameters of eq. (11) (``None`` for the PID types); ``kp``,
    ``ki``, ``kd``: ``C_FB`` gains; ``q_pole = exp(−ω_Q T_s)`` and ``q_gain = 1 − q_pole`` of the
    exactly discretised Q filter ``z[k+1] = a z[k] + (1 − a) v[k]`` (``None`` without an
    observer); ``stable``: closed-loop eigenvalues inside the unit circle over the whole range;
    ``worst_*``: worst case over the range (the smallest margin, decay rate or damping; the
    largest Ms) and ``worst_*_J_L`` the load inertia where it occurs; ``binding``: the constraint
    active at the optimum (``"none"`` for an interior optimum) and ``binding_J_L`` where it binds
    (``None`` for a bound on ω_C/ω_Q); ``objective``: the tuner's objective value (see the
    table's ``meta``); ``difference_equations``: the controller's discrete blocks by name.
    """

    J_L_range: tuple[float, float]
    nominal_J_L: float
    b_mn_zero: bool | None
    omega_C: float
    omega_Q: float | None
    alpha: float | None
    beta: float | None
    gamma: float | None
    delta: float | None
    kp: float
    ki: float
    kd: float
    q_pole: float | None
    q_gain: float | None
    stable: bool
    objective: float
    worst_disk_margin: float
    worst_disk_margin_J_L: float
    worst_Ms: float
    worst_Ms_J_L: float
    worst_gain_margin_dB: float
    worst_gain_margin_J_L: float
    worst_phase_margin_deg: float
    worst_phase_margin_J_L: float
    worst_decay_rate: float
    worst_decay_rate_J_L: float
    worst_damping: float
    worst_damping_J_L: float
    binding: str
    binding_J_L: float | None
    difference_equations: Mapping[str, DifferenceEquation] = field(default_factory=dict)

    def __post_init__(self) -> None:
        lo, hi = validate.pair("J_L_range", self.J_L_range)
        rng = validate.interval(
            "J_L_range", lo, hi, sign="positive", reason="must satisfy 0 < low <= high"
        )
        object.__setattr__(self, "J_L_range", rng)
        for name in ("nominal_J_L", "omega_C", "kp", "ki", "kd"):
            object.__setattr__(self, name, _float(name, getattr(self, name)))
        for name in ("nominal_J_L", "omega_C"):
            validate.positive(name, getattr(self, name))
        if self.b_mn_zero is not None:
            validate.boolean("b_mn_zero", self.b_mn_zero, reason="must be true, false or null")
        for name in (*_SRC_PARAMS, *_OBSERVER_PARAMS):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _float(name, getattr(self, name)))
        self._check_observer()
        validate.boolean("stable", self.stable)
        self._check_worst_cases()
        if not isinstance(self.binding, str) or not self.binding.strip():
            raise InputError("binding", self.binding, "must be a non-empty string")
        if self.binding_J_L is not None:
            object.__setattr__(self, "binding_J_L", self._in_range("binding_J_L"))
        self._set_difference_equations()

    def _check_observer(self) -> None:
        given = [getattr(self, n) is not None for n in _OBSERVER_PARAMS]
        if any(given) and not all(given):
            raise InputError("omega_Q", self.omega_Q, "omega_Q, q_pole, q_gain: all or none")
        if self.omega_Q is None or self.q_pole is None or self.q_gain is None:
            return
        validate.positive("omega_Q", self.omega_Q)
        why = "must be in (0, 1) (a = exp(-omega_Q T_s))"
        validate.within("q_pole", self.q_pole, 0, 1, low_open=True, high_open=True, reason=why)
        if not math.isclose(self.q_gain, 1 - self.q_pole, rel_tol=_REL, abs_tol=1e-15):
            raise InputError("q_gain", self.q_gain, f"must equal 1 - q_pole = {1 - self.q_pole!r}")

    def _check_worst_cases(self) -> None:
        object.__setattr__(self, "objective", _float("objective", self.objective, finite=False))
        for f in fields(self):
            if f.name.startswith("worst_") and not f.name.endswith("_J_L"):
                value = _float(f.name, getattr(self, f.name), finite=False)
                object.__setattr__(self, f.name, value)
                # an unstable loop has no meaningful margins: nan, and nan for where, too
                where = worst_where(f.name)
                at = _float(where, getattr(self, where), finite=False)
                object.__setattr__(self, where, at if math.isnan(at) else self._in_range(where))
        if self.stable:
            for name in ("worst_disk_margin", "worst_Ms"):
                validate.number(name, getattr(self, name), reason="must be finite for a stable row")
            validate.within("worst_disk_margin", self.worst_disk_margin, 0, 2)
            validate.within(
                "worst_Ms", self.worst_Ms, 1, math.inf, reason="must be >= 1 (Ms = ‖S‖∞)"
            )

    def _in_range(self, name: str) -> float:
        value = _float(name, getattr(self, name))
        lo, hi = self.J_L_range
        slack = 1e-9 * hi  # the worst case may be found at an end up to rounding
        why = f"must lie in the row's J_L_range [{lo!r}, {hi!r}]"
        return validate.within(name, value, lo - slack, hi + slack, reason=why)

    def _set_difference_equations(self) -> None:
        raw = self.difference_equations
        if not isinstance(raw, Mapping):
            raise InputError("difference_equations", raw, "must map block names to {b, a}")
        blocks: dict[str, DifferenceEquation] = {}
        for name in sorted(raw):
            block = raw[name]
            if not isinstance(name, str) or not name:
                raise InputError("difference_equations", name, "block names must be strings")
            if isinstance(block, Mapping):
                if set(block) != {"b", "a"}:
                    raise InputError(f"difference_equations.{name}", block, "needs keys b, a")
                block = DifferenceEquation(b=block["b"], a=block["a"])
            elif not isinstance(block, DifferenceEquation):
                raise InputError(f"difference_equations.{name}", block, "must be {b, a}")
            blocks[name] = block
        object.__setattr__(self, "difference_equations", blocks)

    def as_dict(self) -> dict[str, Any]:
        """The row as it appears in ``gains.json``."""
        out: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        out["J_L_range"] = list(self.J_L_range)
        out["difference_equations"] = {
            name: block.as_dict() for name, block in self.difference_equations.items()
        }
        return out


def gain_fields(ctrl: Controller, sample_time: float) -> dict[str, Any]:
    """The design part of a :class:`GainRow` for a controller (margins are the tuner's).

    ``q_pole = exp(−ω_Q T_s)``: the exactly discretised Q filter (docs/design.md, "The digital
    implementation").
    """
    pole = None if ctrl.omega_Q is None else q_pole(ctrl.omega_Q, sample_time)
    gains = {k: v for k, v in controller_gains(ctrl).items() if k != "controller"}
    return {
        "nominal_J_L": ctrl.nominal.J_L,
        **gains,
        "q_pole": pole,
        "q_gain": None if pole is None else 1.0 - pole,
    }


def _check_meta(meta: object) -> dict[str, Any]:
    if not isinstance(meta, Mapping) or not all(isinstance(k, str) for k in meta):
        raise InputError("meta", meta, "must be a table with string keys")
    try:
        json.dumps(meta, allow_nan=True)
    except (TypeError, ValueError) as err:
        raise InputError("meta", meta, f"must be JSON data ({err})") from None
    return dict(meta)


@dataclass(frozen=True)
class GainTable:
    """Rows of one controller for one study: what ``gains.json`` holds (docs/design.md,
    "gains.json").

    ``plant``: nominal values (a :class:`TwoInertiaParams` or its mapping); ``uncertainty``:
    ranges of the true plant; ``implementation``: the digital timing the rows were tuned for;
    ``controller``: one of the four controller names; ``rows``: at least one; ``meta``: free
    JSON data (objective definition, tuning options, comparison with the paper …).
    Checked: the rows fit the controller (SRC parameters, observer), ``q_pole`` equals
    ``exp(−ω_Q T_s)`` for this sample time, rows lie inside the J_L uncertainty and share
    their difference-equation blocks.
    """

    plant: TwoInertiaParams
    uncertainty: Mapping[str, tuple[float, float]]
    implementation: Implementation
    controller: str
    rows: tuple[GainRow, ...]
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if isinstance(self.plant, Mapping):
            object.__setattr__(self, "plant", TwoInertiaParams.from_mapping(self.plant))
        if not isinstance(self.plant, TwoInertiaParams):
            raise InputError("plant", self.plant, "must be the nominal plant values")
        if isinstance(self.implementation, Mapping):
            impl = Implementation.from_mapping(self.implementation)
            object.__setattr__(self, "implementation", impl)
        if not isinstance(self.implementation, Implementation):
            raise InputError("implementation", self.implementation, "must be an implementation")
        object.__setattr__(self, "uncertainty", self._checked_uncertainty())
        validate.choice("controller", self.controller, CONTROLLER_NAMES)
        rows = tuple(self.rows) if isinstance(self.rows, Sequence) else ()
        if not rows or not all(isinstance(r, GainRow) for r in rows):
            raise InputError("rows", self.rows, "must be a non-empty list of gain rows")
        object.__setattr__(self, "rows", rows)
        for index, row in enumerate(rows):
            try:
                self._check_row(row)
            except InputError as err:
                raise InputError(f"rows[{index}].{err.field}", err.value, err.problem) from None
        object.__setattr__(self, "meta", _check_meta(self.meta))

    def _checked_uncertainty(self) -> dict[str, tuple[float, float]]:
        if not isinstance(self.uncertainty, Mapping):
            raise InputError("uncertainty", self.uncertainty, "must map plant keys to ranges")
        out: dict[str, tuple[float, float]] = {}
        for key in sorted(self.uncertainty):
            bounds = self.uncertainty[key]
            if key not in PLANT_KEYS:
                raise InputError(f"uncertainty.{key}", bounds, "not a plant parameter")
            lo, hi = validate.pair(f"uncertainty.{key}", bounds)
            out[key] = validate.interval(f"uncertainty.{key}", lo, hi)
        return out

    def controller_of(self, row: GainRow) -> Controller:
        """The controller a row describes, rebuilt from its design values (eq. (11), sec. IV)."""
        nominal = self.plant.with_values(J_L=row.nominal_J_L)
        return make_controller(
            self.controller, nominal, row.omega_C, row.omega_Q, b_mn_zero=bool(row.b_mn_zero)
        )

    def _check_row(self, row: GainRow) -> None:
        src = self.controller in SRC_TYPES
        if (row.b_mn_zero is None) == src:
            need = "true or false" if src else "None (no SRC error)"
            raise InputError("b_mn_zero", row.b_mn_zero, f"must be {need} for {self.controller}")
        for name in _SRC_PARAMS:
            if (getattr(row, name) is None) == src:
                need = "given" if src else "None (no SRC error)"
                raise InputError(name, getattr(row, name), f"must be {need} for {self.controller}")
        observer = self.controller in _OBSERVER_TYPES
        if (row.omega_Q is None) == observer:
            need = "given" if observer else "None (no observer)"
            raise InputError("omega_Q", row.omega_Q, f"must be {need} for {self.controller}")
        if row.omega_Q is not None and row.q_pole is not None:
            pole = q_pole(row.omega_Q, self.implementation.sample_time)
            if not math.isclose(row.q_pole, pole, rel_tol=_REL):
                raise InputError("q_pole", row.q_pole, f"must equal exp(-omega_Q T_s) = {pole!r}")
        # the gains must be the formulas' values for the design point, so that a reader of
        # gains.json can rebuild the controller from nominal_J_L, omega_C, omega_Q alone
        design = gain_fields(self.controller_of(row), self.implementation.sample_time)
        for name in (*_SRC_PARAMS, "kp", "ki", "kd"):
            got, want = getattr(row, name), design[name]
            if got is not None and not math.isclose(got, want, rel_tol=_REL):
                raise InputError(name, got, f"must equal {want!r} (the design formula)")
        lo, hi = self.uncertainty.get("J_L", (self.plant.J_L, self.plant.J_L))
        slack = 1e-9 * hi
        if row.J_L_range[0] < lo - slack or row.J_L_range[1] > hi + slack:
            raise InputError("J_L_range", list(row.J_L_range), f"outside J_L range [{lo}, {hi}]")
        blocks = sorted(self.rows[0].difference_equations)
        if sorted(row.difference_equations) != blocks:
            raise InputError(
                "difference_equations", sorted(row.difference_equations), f"must be {blocks}"
            )

    def as_dict(self) -> dict[str, Any]:
        """The content of ``gains.json``."""
        return {
            "plant": self.plant.as_dict(),
            "uncertainty": {k: list(v) for k, v in self.uncertainty.items()},
            "implementation": self.implementation.as_dict(),
            "controller": self.controller,
            "rows": [row.as_dict() for row in self.rows],
            "meta": dict(self.meta),
        }


# ---------------------------------------------------------------------------------------------
# gains.json


def to_json(table: GainTable) -> str:
    """``gains.json``: sorted keys, shortest round-trip floats, non-finite as strings."""
    return dumps_json(table.as_dict())


# ---------------------------------------------------------------------------------------------
# Reading gains.json back

_TOP_KEYS = ("controller", "implementation", "meta", "plant", "rows", "uncertainty")


def from_json(text: str) -> GainTable:
    """The table of a ``gains.json`` written by :func:`to_json`, validated like a new one."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError("gains.json", text[:40], f"not valid JSON ({err})") from None
    if not isinstance(data, dict):
        raise InputError("gains.json", type(data).__name__, "must be a JSON object")
    for key in data:
        if key not in _TOP_KEYS:
            raise InputError(key, data[key], f"unknown key; allowed: {', '.join(_TOP_KEYS)}")
    for key in ("plant", "implementation", "controller", "rows"):
        if key not in data:
            raise InputError(key, None, "missing")
    if not isinstance(data["rows"], list):
        raise InputError("rows", data["rows"], "must be a list")
    allowed = tuple(f.name for f in fields(GainRow))
    rows = []
    for index, raw in enumerate(data["rows"]):
        if not isinstance(raw, dict):
            raise InputError(f"rows[{index}]", raw, "must be an object")
        unknown = sorted(set(raw) - set(allowed))
        missing = sorted(set(allowed) - set(raw) - {"difference_equations"})
        if unknown or missing:
            key = (unknown or missing)[0]
            raise InputError(
                f"rows[{index}].{key}", raw.get(key), "unknown key" if unknown else "missing"
            )
        try:
            rows.append(GainRow(**raw))
        except InputError as err:
            raise InputError(f"rows[{index}].{err.field}", err.value, err.problem) from None
    return GainTable(
        plant=data["plant"],
        uncertainty=data.get("uncertainty", {}),
        implementation=data["implementation"],
        controller=data["controller"],
        rows=tuple(rows),
        meta=data.get("meta", {}),
    )
