"""Gain tables: one data structure (rows of tuned gains) and its JSON, CSV, Markdown, LaTeX and C.

A :class:`GainTable` is what ``srcdob tune`` produces: the nominal plant, the uncertainty box,
the implementation, the controller name and one :class:`GainRow` per range of ``J_L`` (one row
for the robust design, one per bin for the schedule).  Writers return strings (the caller does
the I/O); :func:`from_json` reads ``gains.json`` back, so every row's claims can be re-checked
from that file alone.  Columns are listed once (``_COLUMNS``) and every writer walks that list.
"""

from __future__ import annotations

import csv
import io
import json
import math
import numbers
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

from srcdob.controllers import CONTROLLER_NAMES, Controller, make_controller
from srcdob.errors import InputError
from srcdob.io import dumps_json
from srcdob.params import PLANT_KEYS, Implementation, TwoInertiaParams

__all__ = [
    "DifferenceEquation",
    "GainRow",
    "GainTable",
    "from_json",
    "gain_fields",
    "to_c_header",
    "to_csv",
    "to_json",
    "to_latex",
    "to_markdown",
]

_SRC_TYPES = ("src", "src+srcdob")
_OBSERVER_TYPES = ("src+srcdob", "pid+dob")
_SRC_PARAMS = ("alpha", "beta", "gamma", "delta")
_OBSERVER_PARAMS = ("omega_Q", "q_pole", "q_gain")
_NONFINITE = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}  # as srcdob.io writes them
_REL = 1e-12  # consistency of values that are formulas of each other (exact up to rounding)


def _float(name: str, value: object, *, finite: bool = True) -> float:
    if not finite and isinstance(value, str) and value in _NONFINITE:
        return _NONFINITE[value]
    # numbers.Real admits numpy scalars (converted to float here) and rejects bool only by hand
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(name, value, "must be a number")
    number = float(value)
    if finite and not math.isfinite(number):
        raise InputError(name, value, "must be finite")
    return number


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
        rng = self.J_L_range
        if isinstance(rng, str) or not isinstance(rng, Sequence) or len(rng) != 2:
            raise InputError("J_L_range", rng, "must be a range [low, high]")
        lo, hi = (_float("J_L_range", v) for v in rng)
        if lo <= 0 or lo > hi:
            raise InputError("J_L_range", [lo, hi], "must satisfy 0 < low <= high")
        object.__setattr__(self, "J_L_range", (lo, hi))
        for name in ("nominal_J_L", "omega_C", "kp", "ki", "kd"):
            object.__setattr__(self, name, _float(name, getattr(self, name)))
        for name in ("nominal_J_L", "omega_C"):
            if getattr(self, name) <= 0:
                raise InputError(name, getattr(self, name), "must be > 0")
        if self.b_mn_zero is not None and not isinstance(self.b_mn_zero, bool):
            raise InputError("b_mn_zero", self.b_mn_zero, "must be true, false or null")
        for name in (*_SRC_PARAMS, *_OBSERVER_PARAMS):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _float(name, getattr(self, name)))
        self._check_observer()
        if not isinstance(self.stable, bool):
            raise InputError("stable", self.stable, "must be true or false")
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
        if self.omega_Q <= 0:
            raise InputError("omega_Q", self.omega_Q, "must be > 0")
        if not 0 < self.q_pole < 1:
            raise InputError("q_pole", self.q_pole, "must be in (0, 1) (a = exp(-omega_Q T_s))")
        if not math.isclose(self.q_gain, 1 - self.q_pole, rel_tol=_REL, abs_tol=1e-15):
            raise InputError("q_gain", self.q_gain, f"must equal 1 - q_pole = {1 - self.q_pole!r}")

    def _check_worst_cases(self) -> None:
        object.__setattr__(self, "objective", _float("objective", self.objective, finite=False))
        for f in fields(self):
            if f.name.startswith("worst_") and not f.name.endswith("_J_L"):
                value = _float(f.name, getattr(self, f.name), finite=False)
                object.__setattr__(self, f.name, value)
                # an unstable loop has no meaningful margins: nan, and nan for where, too
                where = _where_of(f.name)
                at = _float(where, getattr(self, where), finite=False)
                object.__setattr__(self, where, at if math.isnan(at) else self._in_range(where))
        if self.stable:
            for name in ("worst_disk_margin", "worst_Ms"):
                if not math.isfinite(getattr(self, name)):
                    raise InputError(name, getattr(self, name), "must be finite for a stable row")
            if not 0 <= self.worst_disk_margin <= 2:
                raise InputError("worst_disk_margin", self.worst_disk_margin, "must be in [0, 2]")
            if self.worst_Ms < 1:
                raise InputError("worst_Ms", self.worst_Ms, "must be >= 1 (Ms = ‖S‖∞)")

    def _in_range(self, name: str) -> float:
        value = _float(name, getattr(self, name))
        lo, hi = self.J_L_range
        slack = 1e-9 * hi  # the worst case may be found at an end up to rounding
        if not lo - slack <= value <= hi + slack:
            raise InputError(name, value, f"must lie in the row's J_L_range [{lo!r}, {hi!r}]")
        return value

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


def _where_of(name: str) -> str:
    return f"{name.removesuffix('_dB').removesuffix('_deg')}_J_L"


def gain_fields(ctrl: Controller, sample_time: float) -> dict[str, Any]:
    """The design part of a :class:`GainRow` for a controller (margins are the tuner's).

    ``q_pole = exp(−ω_Q T_s)``: the exactly discretised Q filter of DESIGN.md.
    """
    pole = None if ctrl.omega_Q is None else math.exp(-ctrl.omega_Q * sample_time)
    return {
        "nominal_J_L": ctrl.nominal.J_L,
        "b_mn_zero": getattr(ctrl, "b_mn_zero", None),
        "omega_C": ctrl.omega_C,
        "omega_Q": ctrl.omega_Q,
        "alpha": ctrl.alpha,
        "beta": ctrl.beta,
        "gamma": ctrl.gamma,
        "delta": ctrl.delta,
        "kp": ctrl.kp,
        "ki": ctrl.ki,
        "kd": ctrl.kd,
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
    """Rows of one controller for one study: what ``gains.json`` holds (DESIGN.md).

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
        if self.controller not in CONTROLLER_NAMES:
            choices = ", ".join(CONTROLLER_NAMES)
            raise InputError("controller", self.controller, f"must be one of {choices}")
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
            if isinstance(bounds, str) or not isinstance(bounds, Sequence) or len(bounds) != 2:
                raise InputError(f"uncertainty.{key}", bounds, "must be a range [low, high]")
            lo, hi = (_float(f"uncertainty.{key}", v) for v in bounds)
            if lo > hi:
                raise InputError(f"uncertainty.{key}", [lo, hi], "low end exceeds high end")
            out[key] = (lo, hi)
        return out

    def controller_of(self, row: GainRow) -> Controller:
        """The controller a row describes, rebuilt from its design values (eq. (11), sec. IV)."""
        nominal = self.plant.with_values(J_L=row.nominal_J_L)
        return make_controller(self.controller, nominal, row.omega_C, row.omega_Q,
                               b_mn_zero=bool(row.b_mn_zero))

    def _check_row(self, row: GainRow) -> None:
        src = self.controller in _SRC_TYPES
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
            pole = math.exp(-row.omega_Q * self.implementation.sample_time)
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
# Columns: (record key, Markdown head, LaTeX head, unit key, description); the unit key is
# looked up per controller because the C_FB gains act on e_SRC (SRC) or on e_M (PID).


@dataclass(frozen=True)
class _Column:
    key: str
    md: str
    tex: str
    unit: str
    doc: str


_COLUMNS = (
    _Column("J_L_lo", "J_L low", r"$J_{L,\mathrm{lo}}$", "inertia", "low end of the J_L range"),
    _Column("J_L_hi", "J_L high", r"$J_{L,\mathrm{hi}}$", "inertia", "high end of the J_L range"),
    _Column("nominal_J_L", "J_Ln", r"$J_{Ln}$", "inertia", "design (nominal) load inertia"),
    _Column("b_mn_zero", "B_Mn = 0", r"$B_{Mn}=0$", "bool", "designed with B_Mn = 0 (1 = yes)"),
    _Column("omega_C", "ω_C", r"$\omega_C$", "rad/s", "triple root of C_FB (section IV)"),
    _Column("omega_Q", "ω_Q", r"$\omega_Q$", "rad/s", "Q-filter cut-off, eq. (21)"),
    _Column("alpha", "α", r"$\alpha$", "inertia", "SRC alpha = J_Mn, eq. (11)"),
    _Column("beta", "β", r"$\beta$", "damping", "SRC beta = B_Mn, eq. (11)"),
    _Column("gamma", "γ", r"$\gamma$", "inertia", "SRC gamma = J_Ln/n, eq. (11)"),
    _Column("delta", "δ", r"$\delta$", "damping", "SRC delta = B_Ln/n, eq. (11)"),
    _Column("kp", "k_p", r"$k_p$", "kp", "proportional gain of C_FB"),
    _Column("ki", "k_i", r"$k_i$", "ki", "integral gain of C_FB"),
    _Column("kd", "k_d", r"$k_d$", "kd", "derivative gain of C_FB"),
    _Column("q_pole", "a_Q", r"$a_Q$", "1", "Q pole a = exp(-omega_Q T_s)"),
    _Column("q_gain", "1 − a_Q", r"$1-a_Q$", "1", "Q input gain 1 - a"),
    _Column("stable", "stable", "stable", "bool",
            "closed loop stable over the whole range (1 = yes)"),
    _Column("objective", "objective", "objective", "objective", "objective value"),
    _Column("worst_disk_margin", "disk margin", r"$\alpha_{\mathrm{disk}}$", "1",
            "worst symmetric disk margin 1/||S - 1/2||_inf"),
    _Column("worst_disk_margin_J_L", "at J_L", r"at $J_L$", "inertia", "J_L of that worst case"),
    _Column("worst_Ms", "Ms", r"$M_s$", "1", "worst peak sensitivity ||S||_inf"),
    _Column("worst_Ms_J_L", "at J_L", r"at $J_L$", "inertia", "J_L of that worst case"),
    _Column("worst_gain_margin_dB", "GM", r"GM", "dB",
            "worst classical gain margin, either direction: min(upper, -lower) in dB"),
    _Column("worst_gain_margin_J_L", "at J_L", r"at $J_L$", "inertia", "J_L of that worst case"),
    _Column("worst_phase_margin_deg", "PM", r"PM", "deg", "worst classical phase margin"),
    _Column("worst_phase_margin_J_L", "at J_L", r"at $J_L$", "inertia", "J_L of that worst case"),
    _Column("worst_decay_rate", "decay rate", r"$\sigma_{\min}$", "1/s",
            "slowest closed-loop decay rate -ln|z|/T_s"),
    _Column("worst_decay_rate_J_L", "at J_L", r"at $J_L$", "inertia", "J_L of that worst case"),
    _Column("worst_damping", "ζ_min", r"$\zeta_{\min}$", "1", "smallest closed-loop damping"),
    _Column("worst_damping_J_L", "at J_L", r"at $J_L$", "inertia", "J_L of that worst case"),
    _Column("binding", "binding", "binding", "text", "constraint active at the optimum"),
    _Column("binding_J_L", "at J_L", r"at $J_L$", "inertia", "J_L where it binds"),
)
_GAIN_KEYS = ("nominal_J_L", "omega_C", "omega_Q", "alpha", "beta", "gamma", "delta", "kp", "ki",
              "kd", "q_pole")
_ROBUST_KEYS = ("stable", "worst_disk_margin", "worst_Ms", "worst_gain_margin_dB",
                "worst_phase_margin_deg", "worst_decay_rate", "worst_damping", "binding",
                "objective")

# unit key -> (ASCII for CSV heads and C comments, Markdown, LaTeX)
_UNITS = {
    "inertia": ("kg*m^2", "kg·m²", r"kg\,m$^2$"),
    "damping": ("N*m*s/rad", "N·m·s/rad", r"N\,m\,s/rad"),
    "rad/s": ("rad/s", "rad/s", "rad/s"),
    "1/s": ("1/s", "1/s", r"s$^{-1}$"),
    "dB": ("dB", "dB", "dB"),
    "deg": ("deg", "°", r"$^\circ$"),
    "1": ("1", "", ""),
    "bool": ("bool", "", ""),
    "text": ("text", "", ""),
    "objective": ("see meta", "", ""),
}
_GAIN_UNITS = {  # T_M = C_FB e_SRC with e_SRC in kg*m^2*rad (eq. (12)); PID: T_M = C_PID e_M
    "src": {
        "kp": ("1/s^2", "1/s²", r"s$^{-2}$"),
        "ki": ("1/s^3", "1/s³", r"s$^{-3}$"),
        "kd": ("1/s", "1/s", r"s$^{-1}$"),
    },
    "pid": {
        "kp": ("N*m/rad", "N·m/rad", r"N\,m/rad"),
        "ki": ("N*m/(rad*s)", "N·m/(rad·s)", r"N\,m/(rad\,s)"),
        "kd": ("N*m*s/rad", "N·m·s/rad", r"N\,m\,s/rad"),
    },
}


def _unit(column: _Column, controller: str) -> tuple[str, str, str]:
    if column.unit in ("kp", "ki", "kd"):
        return _GAIN_UNITS["src" if controller in _SRC_TYPES else "pid"][column.unit]
    return _UNITS[column.unit]


def _record(row: GainRow) -> dict[str, Any]:
    out = {f.name: getattr(row, f.name) for f in fields(row) if f.name != "J_L_range"}
    out["J_L_lo"], out["J_L_hi"] = row.J_L_range
    return out


def _used(table: GainTable, keys: Sequence[str]) -> list[_Column]:
    """The columns among ``keys`` that some row fills (PID tables have no α…δ)."""
    records = [_record(r) for r in table.rows]
    by_key = {c.key: c for c in _COLUMNS}
    return [by_key[k] for k in keys if any(rec[k] is not None for rec in records)]


def _coefficient_heads(table: GainTable) -> list[tuple[str, str, int]]:
    """(block, "b" or "a", length) for every block, padded to the longest row."""
    heads = []
    for name in table.rows[0].difference_equations:
        for part in ("b", "a"):
            size = max(len(getattr(r.difference_equations[name], part)) for r in table.rows)
            heads.append((name, part, size))
    return heads


# ---------------------------------------------------------------------------------------------
# Cell formatting, one function per output format


def _csv_cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # shortest text that reads back to the same double
    return str(value)


def _md_cell(value: object) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "n/a" if math.isnan(value) else f"{value:.6g}"
    return str(value).replace("|", r"\|")


_TEX_SPECIAL = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
    "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
}


def _tex_escape(text: str) -> str:
    return "".join(_TEX_SPECIAL.get(ch, ch) for ch in text)


def _tex_cell(value: object) -> str:
    if value is None:
        return "---"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return "n/a"
        if math.isinf(value):
            return r"$\infty$" if value > 0 else r"$-\infty$"
        mantissa, _, exponent = f"{value:.4g}".partition("e")
        if not exponent:
            return f"${mantissa}$"
        power = f"10^{{{int(exponent)}}}"
        return f"${power}$" if mantissa == "1" else rf"${mantissa}\times {power}$"
    return _tex_escape(str(value))


def _c_number(value: float | None) -> str:
    if value is None or math.isnan(value):
        return "NAN"
    if math.isinf(value):
        return "INFINITY" if value > 0 else "-INFINITY"
    return format(value, ".17g")  # 17 significant digits read back to the same double


def _c_string(text: str) -> str:
    out = []
    for byte in text.encode("utf-8"):
        char = chr(byte)
        if char in '"\\':
            out.append("\\" + char)
        elif 32 <= byte < 127 and char != "?":  # "?" could start a trigraph
            out.append(char)
        else:
            out.append(f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


def _c_identifier(text: str) -> str:
    name = re.sub(r"\W", "_", text, flags=re.ASCII)
    return f"b_{name}" if name[0].isdigit() else name


# ---------------------------------------------------------------------------------------------
# Writers (strings; the caller writes files)


def to_json(table: GainTable) -> str:
    """``gains.json``: sorted keys, shortest round-trip floats, non-finite as strings."""
    return dumps_json(table.as_dict())


def to_csv(table: GainTable) -> str:
    """One line per row: every scalar column (unit in the head), then the coefficients.

    Coefficients are ``<block>.b<i>`` and ``<block>.a<i>``; cells of a shorter row are empty.
    """
    columns = list(_COLUMNS)
    heads = [f"{c.key} [{_unit(c, table.controller)[0]}]" for c in columns]
    coefficient_heads = _coefficient_heads(table)
    heads += [f"{n}.{p}{i}" for n, p, size in coefficient_heads for i in range(size)]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(heads)
    for row in table.rows:
        record = _record(row)
        cells = [_csv_cell(record[c.key]) for c in columns]
        for name, part, size in coefficient_heads:
            values = getattr(row.difference_equations[name], part)
            cells += [_csv_cell(values[i]) if i < len(values) else "" for i in range(size)]
        writer.writerow(cells)
    return buffer.getvalue()


def _binding_text(row: GainRow) -> str:
    if row.binding_J_L is None:
        return row.binding
    return f"{row.binding} @ J_L = {row.binding_J_L:.4g}"


def _grouped(table: GainTable) -> list[tuple[str, list[_Column]]]:
    return [("Gains", _used(table, _GAIN_KEYS)), ("Robustness", _used(table, _ROBUST_KEYS))]


def to_markdown(table: GainTable) -> str:
    """Two pipe tables (gains; worst-case robustness), one line per row of the table."""
    ts = table.implementation.sample_time
    lines = [f"Controller `{table.controller}`, sample time {ts:g} s."]
    for title, columns in _grouped(table):
        heads = ["J_L range (kg·m²)"]
        for c in columns:
            unit = _unit(c, table.controller)[1]
            heads.append(f"{c.md} ({unit})" if unit else c.md)
        lines += ["", f"**{title}**", "", "| " + " | ".join(heads) + " |",
                  "|" + "|".join("---" for _ in heads) + "|"]
        for row in table.rows:
            record = _record(row)
            cells = [f"[{row.J_L_range[0]:.6g}, {row.J_L_range[1]:.6g}]"]
            for c in columns:
                value = _binding_text(row) if c.key == "binding" else record[c.key]
                cells.append(_md_cell(value))
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def to_latex(table: GainTable) -> str:
    """Two booktabs ``tabular`` environments (gains; robustness) to place in a table float."""
    parts = [f"% srcdob gain table: controller {table.controller}, "
             f"sample time {table.implementation.sample_time:g} s (needs \\usepackage{{booktabs}})"]
    for title, columns in _grouped(table):
        heads = [r"$J_L$ range / kg\,m$^2$"]
        for c in columns:
            unit = _unit(c, table.controller)[2]
            heads.append(f"{c.tex} / {unit}" if unit else c.tex)
        parts += [
            f"% {title}",
            r"\begin{tabular}{" + "l" + "r" * len(columns) + "}",
            r"\toprule",
            " & ".join(heads) + r" \\",
            r"\midrule",
        ]
        for row in table.rows:
            record = _record(row)
            cells = ["[" + ", ".join(_tex_cell(v) for v in row.J_L_range) + "]"]
            for c in columns:
                value = _binding_text(row) if c.key == "binding" else record[c.key]
                cells.append(_tex_cell(value))
            parts.append(" & ".join(cells) + r" \\")
        parts += [r"\bottomrule", r"\end{tabular}", ""]
    return "\n".join(parts)


def to_c_header(table: GainTable, prefix: str = "srcdob_gains") -> str:
    """A C99 header: one ``static const`` array per column, indexed by row.

    Numbers with ``%.17g`` (they read back to the same doubles); booleans as ``int``;
    ``NAN`` where a value does not exist; the binding constraint as strings; the
    difference-equation coefficients as ``[rows][length]`` arrays padded with zeros (a trailing
    zero coefficient leaves the filter unchanged).  Columns no row uses are left out.
    """
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", prefix):
        raise InputError("prefix", prefix, "must be a C identifier starting with a letter")
    macro = prefix.upper()
    count = f"{macro}_ROWS"
    records = [_record(r) for r in table.rows]
    body: list[str] = []
    for column in _used(table, [c.key for c in _COLUMNS]):
        unit = _unit(column, table.controller)[0]
        values = [rec[column.key] for rec in records]
        body.append(f"/* {column.doc} [{unit}] */")
        if column.unit == "text":
            items = ", ".join(_c_string(str(v)) for v in values)
            body.append(f"static const char *const {prefix}_{column.key}[{count}] = {{{items}}};")
        elif column.unit == "bool":
            items = ", ".join("1" if v else "0" for v in values)
            body.append(f"static const int {prefix}_{column.key}[{count}] = {{{items}}};")
        else:
            items = ", ".join(_c_number(v) for v in values)
            body.append(f"static const double {prefix}_{column.key}[{count}] = {{{items}}};")
    blocks = {name: _c_identifier(name) for name in table.rows[0].difference_equations}
    if len(set(blocks.values())) != len(blocks):
        raise InputError("difference_equations", sorted(blocks), "names collide as C identifiers")
    for name, part, size in _coefficient_heads(table):
        ident = f"{prefix}_{blocks[name]}_{part}"
        length = f"{macro}_{blocks[name].upper()}_N{part.upper()}"
        body.append(f"/* block {_c_comment(name)}: {part}[0..{size - 1}], powers of z^-1 */")
        body.append(f"#define {length} {size}")
        rows = []
        for row in table.rows:
            values = list(getattr(row.difference_equations[name], part))
            values += [0.0] * (size - len(values))
            rows.append("{" + ", ".join(_c_number(v) for v in values) + "}")
        body.append(f"static const double {ident}[{count}][{length}] = {{")
        body.append(",\n".join(f"    {r}" for r in rows))
        body.append("};")
    text = "\n".join(body)
    lo, hi = table.uncertainty.get("J_L", (table.plant.J_L, table.plant.J_L))
    head = [
        f"/* Gain table of srcdob: controller {_c_comment(table.controller)}.",
        f" * Row k covers {prefix}_J_L_lo[k] <= J_L <= {prefix}_J_L_hi[k] (kg*m^2); "
        f"the table spans [{lo!r}, {hi!r}].",
        " * Nominal plant: "
        + ", ".join(f"{k} = {v!r}" for k, v in table.plant.as_dict().items()) + ".",
        " * Generated file: regenerate with `srcdob tune` rather than editing. */",
        f"#ifndef {macro}_H",
        f"#define {macro}_H",
        "",
    ]
    if "NAN" in text or "INFINITY" in text:
        head.append("#include <math.h> /* NAN, INFINITY */")
        head.append("")
    head += [
        f"#define {count} {len(table.rows)}",
        f"#define {macro}_SAMPLE_TIME {_c_number(table.implementation.sample_time)} /* s */",
        f"#define {macro}_DELAY_SAMPLES {table.implementation.delay_samples}",
        "/* observer velocity-form gain w: d_hat = z - w*p, v = T_M + w*p; w = omega_Q, or",
        " * q_gain/SAMPLE_TIME when OBSERVER_MATCHED is 1 (srcdob Implementation.observer) */",
        f"#define {macro}_OBSERVER_MATCHED {int(table.implementation.observer == 'matched')}",
        "",
    ]
    return "\n".join([*head, text, "", f"#endif /* {macro}_H */", ""])


def _c_comment(text: str) -> str:
    return text.replace("*/", "* /").encode("ascii", "replace").decode("ascii")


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
            raise InputError(f"rows[{index}].{key}", raw.get(key), "unknown key" if unknown
                             else "missing")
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
