"""Parameter sets: the two-inertia plant, the digital implementation and the study file.

Model convention (reconstructed from eqs. (1), (2), (5) and Table I; see README):
the elastic element (the timing belt, stiffness ``K`` in N·m/rad) sits on the *motor* side of
the gear of ratio ``n``; ``θ_M`` is the motor angle, ``θ_L`` the load (joint) angle, and the
spring torque is ``K (θ_M − n θ_L)``.  Disturbances are load torques that *oppose* the drive
(the disturbance-observer convention of Ohnishi used by eqs. (16) and (19))::

    J_M θ̈_M + B_M θ̇_M = T_M − d_M − K (θ_M − n θ_L)
    J_L θ̈_L + B_L θ̇_L = n K (θ_M − n θ_L) − d_L

All values are SI: inertia kg·m², damping N·m·s/rad, stiffness N·m/rad.
"""

from __future__ import annotations

import datetime as _dt
import difflib
import itertools
import math
import sys
import tomllib
import unicodedata
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from srcdob import validate
from srcdob.errors import InputError
from srcdob.validate import number

# the loop a study-level analysis looks at: the study's digital implementation (the default
# everywhere) or, asked for by name, the ideal continuous loop
Loop = Literal["digital", "continuous"]
LOOPS: tuple[Loop, ...] = ("digital", "continuous")

__all__ = [
    "LOOPS",
    "PLANT_KEYS",
    "Implementation",
    "Loop",
    "Study",
    "TwoInertiaParams",
    "check_name",
    "default_study",
    "knee_params",
    "load_study",
    "number",
    "parse_source",
    "parse_study",
    "plant_for",
    "plant_quantities",
    "unknown_key",
]

PLANT_KEYS = ("J_M", "B_M", "J_L", "B_L", "K", "n")
# limits of the digital implementation that the numerics need (checked before any work)
MIN_SAMPLE_TIME, MAX_SAMPLE_TIME = 1e-9, 0.1
MAX_DELAY_SAMPLES = 100
# the plant's frequencies in radians per sample (ω·T_s) that the sampled model resolves: below
# the lower limit the sampled poles e^{-ω T_s} sit within 1e-5 of 1 and margins lose their
# digits; above the upper one a mode turns more than 1600 times per sample
MIN_RAD_PER_SAMPLE, MAX_RAD_PER_SAMPLE = 1e-5, 1e4
OBSERVER_FORMS = ("velocity", "matched")
_POSITIVE = ("J_M", "J_L", "K", "n")
_NONNEGATIVE = ("B_M", "B_L")
# the scales srcdob's numerics keep their digits over (checked by a study, before any work):
# the inertias (their inverses are the plant's input gains), the gear ratio (the ratio of the
# motor's and the load's state scales) and the damping rates B/J. The knee's dynamics scaled
# to inertias of 1e-40 … 1e20 kg·m² or to gear ratios of 1e-4 … 1e20 tune to the same design;
# beyond, the tuner's tolerances and the balancing of its matrices lose their digits.
INERTIA_RANGE = (1e-20, 1e20)  # kg·m²
GEAR_RATIO_RANGE = (1e-4, 1e6)
MAX_DAMPING_RATE = 1e20  # 1/s
# a study or robot name: printed in every report, table and header (srcdob.reports.escape)
MAX_NAME_LENGTH = 200  # as srcdob fit --name


def _suggest(key: str, allowed: tuple[str, ...]) -> str | None:
    """The allowed key a misspelt ``key`` most likely meant (case and '_' ignored first)."""

    def norm(k: str) -> str:
        return k.lower().replace("_", "").replace("-", "")

    exact = [k for k in allowed if norm(k) == norm(key)]
    if exact:
        return exact[0]
    by_norm = {norm(k): k for k in allowed}
    close = difflib.get_close_matches(norm(key), list(by_norm), n=1, cutoff=0.6)
    return by_norm[close[0]] if close else None


def unknown_key(
    section: str, key: str, allowed: tuple[str, ...], value: object = None
) -> InputError:
    """The error for a key not in ``allowed`` (given ``value``), with a "did you mean" hint.

    >>> str(unknown_key("plant", "J_l", ("J_M", "J_L"), 0.1))
    "plant.J_l = 0.1: unknown key; did you mean 'J_L'?"
    """
    close = [c for c in (_suggest(key, allowed),) if c]
    hint = f"; did you mean {close[0]!r}?" if close else f"; allowed: {', '.join(allowed)}"
    name = f"{section}.{key}" if section else key
    return InputError(name, _shown(value), f"unknown key{hint}")


def _shown(value: object) -> object:
    """A value as an error message shows it: a table, or anything long, abridged.

    >>> _shown({"a": 1}), _shown([{"name": "knee"}] * 9), _shown(0.1)
    ('{…}', '[…] (9 entries)', 0.1)
    """
    if isinstance(value, Mapping):
        return "{…}"  # a whole table is not worth printing
    if isinstance(value, list) and len(repr(value)) > 80:
        return f"[…] ({len(value)} entries)"
    if isinstance(value, str) and len(value) > 80:
        return value[:77] + "…"
    return value


def check_name(field: str, value: object) -> str:
    """A study's or robot's ``name``: a non-empty string of at most :data:`MAX_NAME_LENGTH`
    characters with no control or format character (a line break, tab, DEL, the C0 and C1
    controls, bidirectional overrides …) and no backslash. Every writer escapes names for its
    format anyway (:mod:`srcdob.reports.escape`); these are the characters no format can show
    as they are.

    >>> check_name("name", "knee <left> \\"θ\\" */ | $x$")
    'knee <left> "θ" */ | $x$'
    >>> check_name("name", "knee\\n#error")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: name = 'knee\\n#error': must not contain control characters (U+000A)
    """
    if not isinstance(value, str) or not value.strip():
        raise InputError(field, value, "must be a non-empty string")
    if len(value) > MAX_NAME_LENGTH:
        raise InputError(
            field, _shown(value), f"must be at most {MAX_NAME_LENGTH} characters ({len(value)})"
        )
    for char in value:
        if unicodedata.category(char) in ("Cc", "Cf", "Cs", "Zl", "Zp"):
            raise InputError(
                field, value, f"must not contain control characters (U+{ord(char):04X})"
            )
    if "\\" in value:
        raise InputError(field, value, "must not contain a backslash")
    return value


@dataclass(frozen=True)
class TwoInertiaParams:
    """Physical parameters of a two-inertia joint (SI units), validated at construction.

    ``J_M``, ``B_M``: motor inertia and viscous damping; ``J_L``, ``B_L``: load inertia and
    damping; ``K``: motor-side stiffness of the elastic element; ``n``: gear ratio.

    >>> p = TwoInertiaParams(J_M=4e-5, B_M=1e-5, J_L=0.1, B_L=10.0, K=1.05, n=120.0)
    >>> round(p.rigid_inertia, 9)
    4.6944e-05
    >>> TwoInertiaParams(J_M=0.0, B_M=0.0, J_L=1.0, B_L=0.0, K=1.0, n=1.0)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: J_M = 0.0: must be > 0
    """

    J_M: float
    B_M: float
    J_L: float
    B_L: float
    K: float
    n: float

    def __post_init__(self) -> None:
        for name in PLANT_KEYS:
            check = validate.positive if name in _POSITIVE else validate.nonnegative
            object.__setattr__(self, name, check(name, getattr(self, name)))

    @classmethod
    def from_mapping(cls, values: Mapping[str, object], section: str = "plant") -> TwoInertiaParams:
        """Build from a mapping with exactly the keys of :data:`PLANT_KEYS`."""
        for key in values:
            if key not in PLANT_KEYS:
                raise unknown_key(section, key, PLANT_KEYS, values[key])
        missing = [k for k in PLANT_KEYS if k not in values]
        if missing:
            raise InputError(f"{section}.{missing[0]}", None, "missing")
        try:
            return cls(**{k: values[k] for k in PLANT_KEYS})  # type: ignore[arg-type]
        except InputError as err:
            raise InputError(f"{section}.{err.field}", err.value, err.problem) from None

    def as_dict(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in PLANT_KEYS}

    def with_values(self, **values: float) -> TwoInertiaParams:
        """A copy with some parameters changed (validated)."""
        return replace(self, **values)

    @property
    def rigid_inertia(self) -> float:
        """Inertia of the rigid body seen from the motor, J_M + J_L/n² (kg·m²)."""
        return self.J_M + self.J_L / self.n**2

    @property
    def rigid_damping(self) -> float:
        """Damping of the rigid body seen from the motor, B_M + B_L/n² (N·m·s/rad)."""
        return self.B_M + self.B_L / self.n**2


# the quantities the plant's matrices are made of (srcdob.plant.plant_matrices: A holds the
# first six, B holds 1/J_M and 1/J_L), each with the parameters it is computed from
_QUANTITIES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("K/J_M", ("K", "J_M")),
    ("n*K/J_M", ("n", "K", "J_M")),
    ("n*K/J_L", ("n", "K", "J_L")),
    ("n^2*K/J_L", ("n", "K", "J_L")),
    ("B_M/J_M", ("B_M", "J_M")),
    ("B_L/J_L", ("B_L", "J_L")),
    ("J_L/(n^2*J_M)", ("J_L", "n", "J_M")),
)


def plant_quantities(p: TwoInertiaParams) -> dict[str, float]:
    """The derived quantities the plant's model is built from, computed as the model computes
    them (a product may overflow to ``inf`` or underflow to 0 where the parameters are finite).

    >>> q = plant_quantities(knee_params())
    >>> round(q["K/J_M"]), round(q["n^2*K/J_L"]), q["B_L/J_L"]
    (26250, 151200, 100.0)
    """
    n2 = p.n * p.n  # a product, not n**2, which raises OverflowError instead of giving inf
    return {
        "K/J_M": p.K / p.J_M,
        "n*K/J_M": p.n * p.K / p.J_M,
        "n*K/J_L": p.n * p.K / p.J_L,
        "n^2*K/J_L": n2 * p.K / p.J_L,
        "B_M/J_M": p.B_M / p.J_M,
        "B_L/J_L": p.B_L / p.J_L,
        "J_L/(n^2*J_M)": p.J_L / (n2 * p.J_M),
    }


def _check_computable(p: TwoInertiaParams) -> None:
    """The plant's scales (:data:`INERTIA_RANGE`, :data:`GEAR_RATIO_RANGE`) and every derived
    quantity of :func:`plant_quantities` a finite number (a normal one, neither zero nor
    subnormal, where the parameters are positive; damping rates at most
    :data:`MAX_DAMPING_RATE`); errors name the parameter furthest from 1 among those a quantity
    is made of, and the others."""
    for name, (lo, hi), unit in (
        ("J_M", INERTIA_RANGE, " kg·m²"),
        ("J_L", INERTIA_RANGE, " kg·m²"),
        ("n", GEAR_RATIO_RANGE, ""),
    ):
        validate.within(
            name, getattr(p, name), lo, hi,
            reason=f"must be in [{lo:g}, {hi:g}]{unit}, the scales srcdob's numerics keep "
            "their digits over (srcdob.params." + ("GEAR_RATIO_RANGE)" if name == "n" else
                                                   "INERTIA_RANGE)"),
        )  # fmt: skip
    values = p.as_dict()
    quantities = plant_quantities(p)
    for quantity, keys in _QUANTITIES:
        value = quantities[quantity]
        damping = quantity.startswith("B_")
        if not math.isfinite(value) or (value < sys.float_info.min and not damping):
            problem = (
                f"gives {quantity} = {value:.3g}: the model is not computable in floating point"
            )
        elif damping and value > MAX_DAMPING_RATE:
            problem = (
                f"gives {quantity} = {value:.3g} 1/s, above {MAX_DAMPING_RATE:g} 1/s (srcdob."
                "params.MAX_DAMPING_RATE)"
            )
        else:
            continue
        nonzero = [k for k in keys if values[k] != 0]
        worst = max(nonzero, key=lambda k: abs(math.log10(values[k])))
        others = " and ".join(f"{k} = {values[k]:g}" for k in keys if k != worst)
        raise InputError(worst, values[worst], f"with {others} {problem}" if others else problem)


def knee_params() -> TwoInertiaParams:
    """The knee joint of Table I (the numbers of the table read as SI values)."""
    return TwoInertiaParams(J_M=4e-5, B_M=1e-5, J_L=0.1, B_L=10.0, K=1.05, n=120.0)


@dataclass(frozen=True)
class Implementation:
    """How the controller runs on the drive (docs/design.md, "The digital implementation").

    ``sample_time`` T_s in s; ``delay_samples``: samples between measuring and applying the
    torque; ``torque_limit``: motor torque saturation in N·m (``None``: none);
    ``motor_encoder_counts`` / ``load_encoder_counts``: counts per revolution for encoder
    quantisation in simulations (``None``: ideal).

    ``observer``: the digital observer's velocity form. ``"velocity"`` (the default of
    docs/design.md) is d̂ = Q(T_M + ω_Q p) − ω_Q p with Q exact for a held input; its nominalised
    plant is (1 − e^(−ω_Q T_s))/(ω_Q T_s)·(1/s²) at low frequency (0.83 at ω_Q = 600·2π rad/s
    and 10 kHz). ``"matched"`` uses the gain w = (1 − e^(−ω_Q T_s))/T_s in place of ω_Q, so that
    d̂ = Q(T_M − Δp/T_s) compares the torque with the momentum change over the sample (exact
    for a rigid body under a held torque) and the nominalised plant is 1/s² at low frequency.
    """

    sample_time: float = 1e-4
    delay_samples: int = 1
    torque_limit: float | None = None
    motor_encoder_counts: int | None = None
    load_encoder_counts: int | None = None
    observer: str = "velocity"

    def __post_init__(self) -> None:
        ts = validate.positive("sample_time", self.sample_time)
        validate.within(
            "sample_time", ts, MIN_SAMPLE_TIME, MAX_SAMPLE_TIME,
            reason=f"must be in [{MIN_SAMPLE_TIME:g}, {MAX_SAMPLE_TIME:g}] s "
            "(sampling from 10 Hz to 1 GHz)",
        )  # fmt: skip
        object.__setattr__(self, "sample_time", ts)
        delay = validate.integer("delay_samples", self.delay_samples, minimum=0)
        validate.integer(
            "delay_samples", delay, maximum=MAX_DELAY_SAMPLES,
            reason=f"must be at most {MAX_DELAY_SAMPLES} (each sample of delay is a state of "
            "every loop model)",
        )  # fmt: skip
        object.__setattr__(self, "delay_samples", delay)
        if self.torque_limit is not None:
            limit = validate.positive("torque_limit", self.torque_limit)
            object.__setattr__(self, "torque_limit", limit)
        for name in ("motor_encoder_counts", "load_encoder_counts"):
            if getattr(self, name) is not None:
                counts = validate.integer(name, getattr(self, name), minimum=1)
                object.__setattr__(self, name, counts)
        validate.choice("observer", self.observer, OBSERVER_FORMS)

    def observer_gain(self, omega_Q: float) -> float:
        """The gain of the observer's velocity form (ω_Q, or (1 − e^(−ω_Q T_s))/T_s)."""
        if self.observer == "matched":
            return -math.expm1(-omega_Q * self.sample_time) / self.sample_time
        return omega_Q

    @classmethod
    def from_mapping(cls, values: Mapping[str, object]) -> Implementation:
        allowed = tuple(f.name for f in fields(cls))
        for key in values:
            if key not in allowed:
                raise unknown_key("implementation", key, allowed, values[key])
        try:
            return cls(**values)  # type: ignore[arg-type]
        except InputError as err:
            raise InputError(f"implementation.{err.field}", err.value, err.problem) from None

    def as_dict(self) -> dict[str, object]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class Study:
    """A design study: nominal plant, uncertainty box, implementation and tuning options.

    ``uncertainty`` maps plant keys to ``(low, high)`` ranges of the *true* plant;
    ``tuning`` holds the raw ``[tuning]`` table, validated by :mod:`srcdob.optimise`;
    ``warnings`` lists non-fatal remarks found while loading (e.g. a range that excludes the
    nominal value); ``source``: where the plant values come from (the ``[source]`` table that
    ``srcdob fit`` writes, checked by :func:`parse_source`; empty: not stated); ``text``: the
    file as it was read (``None`` for a study made in code).
    """

    name: str
    plant: TwoInertiaParams
    uncertainty: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    implementation: Implementation = field(default_factory=Implementation)
    tuning: Mapping[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    source: Mapping[str, Any] = field(default_factory=dict)
    # the study file as it was read, once, at the start (None: built in code); the report
    # shows this text and its SHA-256, whatever happens to the file later
    text: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise InputError("name", self.name, "must be a non-empty string")
        notes = list(self.warnings)
        for key, bounds in self.uncertainty.items():
            if key not in PLANT_KEYS:
                raise unknown_key("uncertainty", key, PLANT_KEYS, bounds)
            lo, hi = bounds
            validate.interval(f"uncertainty.{key}", lo, hi)
            for end in (lo, hi):  # each end must itself be a physical plant
                try:
                    self.plant.with_values(**{key: end})
                except InputError as err:
                    raise InputError(f"uncertainty.{key}", [lo, hi], err.problem) from None
            nominal = getattr(self.plant, key)
            if not lo <= nominal <= hi:
                notes.append(
                    f"uncertainty.{key} = [{lo:g}, {hi:g}] excludes the nominal value {nominal:g}"
                )
        object.__setattr__(self, "warnings", tuple(dict.fromkeys(notes)))
        self._check_plants()

    def _corners(self) -> list[tuple[dict[str, float], TwoInertiaParams]]:
        """The plants at the corners of the uncertainty box (the nominal one if it has none)."""
        ends = [sorted({lo, hi}) for lo, hi in self.uncertainty.values()]
        out = []
        for values in itertools.product(*ends):
            corner = dict(zip(self.uncertainty, values, strict=True))
            try:
                out.append((corner, self.plant.with_values(**corner)))
            except InputError as err:  # each end alone was a plant; a corner is one too
                raise self._corner_error(err, corner) from None
        return out

    def _corner_error(self, err: InputError, corner: Mapping[str, float]) -> InputError:
        if not corner:
            return InputError(f"plant.{err.field}", err.value, err.problem)
        where = ", ".join(f"{k} = {v:g}" for k, v in corner.items())
        if err.field in corner:
            return InputError(
                f"uncertainty.{err.field}",
                list(self.uncertainty[err.field]),
                f"at the corner {where} of the box: {err.problem}",
            )
        return InputError(
            f"plant.{err.field}",
            err.value,
            f"at the corner {where} of the uncertainty box: {err.problem}",
        )

    def _check_plants(self) -> None:
        """Every plant of the uncertainty box computable (:func:`plant_quantities`: the
        nominal one and every corner, before any work), then resolved by the sampling."""
        corners = self._corners()
        try:
            _check_computable(self.plant)
        except InputError as err:
            raise InputError(f"plant.{err.field}", err.value, err.problem) from None
        for corner, plant in corners:
            try:
                _check_computable(plant)
            except InputError as err:
                raise self._corner_error(err, corner) from None
        self._check_sampling([plant for _, plant in corners])

    def _check_sampling(self, plants: list[TwoInertiaParams]) -> None:
        """The sample time against the plant's frequencies: the anti-resonance and resonance
        of the undamped plant at every corner of the uncertainty box must lie within
        ``[MIN_RAD_PER_SAMPLE, MAX_RAD_PER_SAMPLE]`` radians per sample."""
        ts = self.implementation.sample_time
        low: tuple[float, str] = (math.inf, "")
        high: tuple[float, str] = (0.0, "")
        for p in plants:
            w_a = p.n * math.sqrt(p.K / p.J_L)  # n·√(K/J_L): no n² to overflow
            w_r = w_a * math.sqrt(1.0 + p.J_L / p.J_M / p.n / p.n)
            low = min(low, (w_a, "anti-resonance"))
            high = max(high, (w_r, "resonance"))
        for (w, what), bad, limit, sense in (
            (low, low[0] * ts < MIN_RAD_PER_SAMPLE, MIN_RAD_PER_SAMPLE, "below"),
            (high, high[0] * ts > MAX_RAD_PER_SAMPLE, MAX_RAD_PER_SAMPLE, "above"),
        ):
            if bad:
                raise InputError(
                    "implementation.sample_time",
                    ts,
                    f"the plant's {what} {w:.4g} rad/s moves {w * ts:.3g} rad per sample, "
                    f"{sense} the {limit:g} the sampled model resolves (srcdob.params."
                    "MIN_RAD_PER_SAMPLE, MAX_RAD_PER_SAMPLE); check the plant's units or the "
                    "sample time",
                )

    def range_of(self, key: str) -> tuple[float, float]:
        """The range of a plant parameter: its uncertainty interval, or the nominal point."""
        if key in self.uncertainty:
            return self.uncertainty[key]
        value = float(getattr(self.plant, key))
        return (value, value)

    def implementation_for(self, loop: Loop) -> Implementation | None:
        """The implementation that ``loop`` analyses: the study's own for ``"digital"``,
        ``None`` (the ideal continuous loop) for ``"continuous"``.

        >>> default_study().implementation_for("continuous") is None
        True
        """
        validate.choice("loop", loop, LOOPS, reason="must be digital or continuous")
        return self.implementation if loop == "digital" else None


_TOP_KEYS = ("name", "plant", "uncertainty", "implementation", "tuning", "source")
SOURCE_KEYS = (
    "kind", "data", "fit", "points", "band_Hz", "rms_mag_dB", "rms_phase_deg",
    "relative_standard_error", "warnings",
)  # fmt: skip


def parse_source(values: Mapping[str, Any]) -> dict[str, Any]:
    """The ``[source]`` table of a study written by ``srcdob fit``, checked.

    >>> parse_source({"kind": "fit", "data": "knee.csv", "points": 500})
    {'kind': 'fit', 'data': 'knee.csv', 'points': 500}
    >>> parse_source({"kind": "guess"})
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: source.kind = 'guess': must be fit
    """
    out: dict[str, Any] = {}
    for key, value in values.items():
        name = f"source.{key}"
        if key not in SOURCE_KEYS:
            raise unknown_key("source", key, SOURCE_KEYS, value)
        if key == "kind":
            out[key] = validate.choice(name, value, ("fit",), reason="must be fit")
        elif key in ("data", "fit"):
            if not isinstance(value, str):
                raise InputError(name, value, "must be a string")
            out[key] = value
        elif key == "points":
            out[key] = validate.integer(name, value, minimum=1)
        elif key == "band_Hz":
            out[key] = list(validate.interval(name, *validate.pair(name, value), sign="positive"))
        elif key in ("rms_mag_dB", "rms_phase_deg"):
            out[key] = validate.nonnegative(name, value)
        elif key == "relative_standard_error":
            if not isinstance(value, Mapping):
                raise InputError(name, value, "must be a table")
            errors = {}
            for k, v in value.items():
                if k not in PLANT_KEYS:
                    raise unknown_key(name, k, PLANT_KEYS, v)
                errors[k] = validate.nonnegative(f"{name}.{k}", v)
            out[key] = errors
        else:  # warnings
            if not isinstance(value, list) or not all(isinstance(w, str) for w in value):
                raise InputError(name, value, "must be a list of strings")
            out[key] = list(value)
    return out


# what a single-study command says of a robot file
ROBOT_FILE = (
    "a robot file ([[joint]] entries): verify, derive, analyse, simulate, certify, synth and "
    "sweep take a single study; run, tune and report take robot files"
)


# [tuning] settings that are tables (goal = number)
_TABLE_SETTINGS = ("goal_weights", "goal_targets")


def _tuning_values(values: Mapping[str, Any]) -> None:
    """The ``[tuning]`` table holds settings (numbers, strings, booleans, lists of them),
    never a TOML date or time (srcdob.optimise.config.TuningSpec checks each key's own type)."""
    kinds = (
        "a [tuning] setting is a number, a string, a boolean, a list of numbers or (goal_weights,"
        " goal_targets) a table of goal = number"
    )
    for key, value in values.items():
        # goal = number tables: TuningSpec checks their names and values
        table = key in _TABLE_SETTINGS and isinstance(value, Mapping)
        entries = list(value.values()) if table else value
        for item in entries if isinstance(entries, list) else [entries]:
            if isinstance(item, _dt.date | _dt.time):  # datetime is a date
                raise InputError(
                    f"tuning.{key}", item.isoformat(), f"is a TOML date or time; {kinds}"
                )
            if isinstance(item, Mapping | list):
                raise InputError(
                    f"tuning.{key}", _shown(value), f"is a table or nested list; {kinds}"
                )


def parse_study(data: Mapping[str, Any]) -> Study:
    """Validate a study given as a mapping (the parsed TOML)."""
    if "joint" in data:  # the robot loader parses each joint's merged tables, never this
        entries = data["joint"]
        count = "{…}"
        if isinstance(entries, list):
            count = f"{len(entries)} {'entry' if len(entries) == 1 else 'entries'}"
        raise InputError("joint", count, ROBOT_FILE)
    for key in data:
        if key not in _TOP_KEYS:
            raise unknown_key("", key, _TOP_KEYS, data[key])
    for section in ("plant", "uncertainty", "implementation", "tuning", "source"):
        if section in data and not isinstance(data[section], Mapping):
            raise InputError(section, data[section], "must be a table")
    if "plant" not in data:
        raise InputError("plant", None, "missing")
    plant = TwoInertiaParams.from_mapping(data["plant"])
    uncertainty: dict[str, tuple[float, float]] = {}
    for key, value in data.get("uncertainty", {}).items():
        if key not in PLANT_KEYS:
            raise unknown_key("uncertainty", key, PLANT_KEYS, value)
        uncertainty[key] = validate.pair(f"uncertainty.{key}", value)
    _tuning_values(data.get("tuning", {}))
    return Study(
        name=check_name("name", data.get("name", "study")),
        plant=plant,
        uncertainty=uncertainty,
        implementation=Implementation.from_mapping(data.get("implementation", {})),
        tuning=dict(data.get("tuning", {})),
        source=parse_source(data.get("source", {})),
    )


def plant_for(study: Study, field: str, given: object, **values: float) -> TwoInertiaParams:
    """The study's nominal plant with ``values`` changed (a true plant to analyse, say),
    checked as a study checks its own (:func:`plant_quantities`, the sampling); errors name
    ``field`` and the value ``given`` there (the command line passes its flag).

    >>> plant_for(default_study(), "J_L_factor", 2.0, J_L=0.2).J_L
    0.2
    >>> plant_for(default_study(), "J_L_factor", 1e31, J_L=1e30)
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: J_L_factor = 1e+31: gives J_L = 1e+30, which must be in [1e-20, \
1e+20] kg·m², the scales srcdob's numerics keep their digits over (srcdob.params.INERTIA_RANGE)
    """
    try:
        plant = study.plant.with_values(**values)
        Study(study.name, plant, implementation=study.implementation)
    except InputError as err:
        shown = ", ".join(f"{k} = {v:g}" for k, v in values.items())
        what = err.field.removeprefix("plant.")
        if not err.field.startswith("plant."):  # the sampling: the plant's frequencies
            problem = f"gives {shown}, where {err.problem}"
        elif what in values:
            problem = f"gives {shown}, which {err.problem}"
        else:
            problem = f"gives {shown}: {what} = {err.value!r} {err.problem}"
        raise InputError(field, given, problem) from None
    return plant


def load_study(path: str | Path | None = None, *, field: str = "path") -> Study:
    """Load a TOML study file; ``None`` gives the built-in knee study (Table I). Errors about
    the file name ``field`` (the command line passes ``--config``)."""
    if path is None:
        text = resources.files("srcdob").joinpath("data/knee.toml").read_text(encoding="utf-8")
        source = "built-in knee study"
    else:
        from srcdob.io import STUDY_FILE_LIMIT, read_text_file

        text = read_text_file(path, field, STUDY_FILE_LIMIT, "study")
        source = str(path)
    return replace(parse_study(loads_toml(text, field, source)), text=text)


MAX_TOML_KEYS = 10_000  # a study needs a few dozen, a robot of 64 joints a few thousand


def loads_toml(text: str, field: str, source: str) -> dict[str, Any]:
    """A study or robot file's TOML, or an :class:`InputError` naming ``field``: not valid,
    nested too deeply, or with more than :data:`MAX_TOML_KEYS` keys (counted before parsing,
    so that no document can keep the parser or the checks busy for long)."""
    if text.count("=") > MAX_TOML_KEYS:
        raise InputError(
            field, source, f"more than {MAX_TOML_KEYS} keys: not a study or robot file"
        )
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(field, source, f"not valid TOML ({err})") from None
    except RecursionError:
        raise InputError(field, source, "not valid TOML (nested too deeply)") from None


def default_study() -> Study:
    """The built-in default study: the knee of Table I, J_L in [0.5, 3]·J_Ln, 10 kHz, 1 delay."""
    return load_study(None)
