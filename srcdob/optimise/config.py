"""The ``[tuning]`` table of a study: constraints, objective and search options of ``srcdob tune``.

Every key is optional; unknown keys are an error with a "did you mean" hint, and so are, in a
study, the keys ``derived`` and ``derived_notes``, which ``gains.json`` holds as a record of
the derived settings (outputs: :meth:`TuningSpec.from_mapping` reads :meth:`TuningSpec.as_dict`
back by deriving them again).  The defaults are
the industry-typical values argued in the docstring of :class:`TuningSpec` (the README quotes
them).  Example of a study file section::

    [tuning]
    controller = "src+srcdob"
    objective = "disturbance"
    max_Ms = 2.0
    min_disk_margin = 0.5
    omega_C_bounds = [31.4, 1257.0]

>>> spec = TuningSpec.from_mapping({"max_Ms": 1.6, "bins": 3})
>>> spec.max_Ms, spec.bins, spec.controller
(1.6, 3, 'src+srcdob')
>>> TuningSpec.from_mapping({"max_ms": 1.6})
Traceback (most recent call last):
...
srcdob.errors.InputError: tuning.max_ms = 1.6: unknown key; did you mean 'max_Ms'?
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any, cast

from srcdob import validate
from srcdob.errors import InputError
from srcdob.params import Implementation, Study, unknown_key

__all__ = [
    "CONSTRAINTS",
    "OBJECTIVES",
    "TUNABLE_CONTROLLERS",
    "TuningSpec",
    "geometric_bins",
    "geometric_points",
    "goal_defaults",
    "max_decay_rate",
    "plant_defaults",
    "sampling_defaults",
    "study_defaults",
]

TUNABLE_CONTROLLERS = ("src+srcdob", "pid+dob")
OBJECTIVES = ("goals", "disturbance", "bandwidth", "mix")
# the soft goals of objective "goals" (srcdob.optimise.goals)
SOFT_GOALS = ("load_step", "motor_step", "tracking", "torque_noise")
DEFAULT_ENCODER_COUNTS = 65536  # a 16-bit motor encoder, when the study gives none
NOISE_FRACTION = 0.05  # the default torque-noise limit: 5 % of the torque scale

# constraint key -> (the gain-table field holding its worst case over a range, sense); the
# names are also what a gain row's ``binding`` says, besides "omega_C_bounds.hi" etc. and "none"
CONSTRAINTS: dict[str, tuple[str, str]] = {
    "max_Ms": ("worst_Ms", "<="),
    "min_disk_margin": ("worst_disk_margin", ">="),
    "min_gain_margin_dB": ("worst_gain_margin_dB", ">="),
    "min_phase_margin_deg": ("worst_phase_margin_deg", ">="),
    "min_decay_rate": ("worst_decay_rate", ">="),
    "min_damping": ("worst_damping", ">="),
}

_SECTION = "tuning"
_RECORDS = ("derived", "derived_notes")  # TuningSpec fields that record, not configure
MAX_MULTISTART = 49  # the multi-start scan of optimise.tune has 7 × 7 points
MAX_HORIZON_SAMPLES = 1e7
# a derived horizon stops here (a user-given one may go up to MAX_HORIZON_SAMPLES)
DERIVED_HORIZON_SAMPLES = 1e6
# the fixed defaults of the plant-dependent settings (see TuningSpec and plant_defaults)
_DEFAULT_DECAY_RATE = 5.0
_DEFAULT_DAMPING = 0.02
_DEFAULT_HORIZON = 1.0
_DEFAULT_GRID_POINTS = 9
_GRID_RATIO = 1.26  # neighbouring plant samples differ by at most this factor in J_L
_TWO_PI = 2.0 * math.pi


def _bounds(name: str, value: object) -> tuple[float, float]:
    lo, hi = validate.pair(name, value, reason="must be a range [low, high] in rad/s")
    shown = list(cast("Sequence[object]", value))  # a sequence: validate.pair checked it
    return validate.interval(
        name, lo, hi, sign="positive", sign_reason="must be > 0 (rad/s)", shown=shown
    )


def sampling_defaults(sample_time: float) -> dict[str, tuple[float, float]]:
    """The frequency bounds of the search when ``[tuning]`` does not give them, from the drive's
    sampling frequency ``f_s = 1/T_s`` (the rule of :class:`TuningSpec`'s defaults, scaled down
    on slower drives; at ``f_s ≥ 10 kHz`` they are the fixed defaults):

    * ``omega_C_bounds = 2π·[min(5 Hz, f_s/2000), min(200 Hz, f_s/50)]``: the feedback at least
      50× below the sampling;
    * ``omega_Q_bounds = 2π·[min(10 Hz, f_s/1000), min(1500 Hz, 0.15 f_s)]``: the observer at
      most 0.15 f_s (below Nyquist, where the velocity estimate lags ``ω T_s/2 ≤ 27°``).

    >>> b = sampling_defaults(1e-3)  # a 1 kHz drive
    >>> [round(x / (2 * math.pi), 6) for x in (*b["omega_C_bounds"], *b["omega_Q_bounds"])]
    [0.5, 20.0, 1.0, 150.0]
    >>> sampling_defaults(1e-4) == {"omega_C_bounds": TuningSpec.omega_C_bounds,
    ...                             "omega_Q_bounds": TuningSpec.omega_Q_bounds}
    True
    """
    fs = 1.0 / validate.positive("sample_time", sample_time)
    return {
        "omega_C_bounds": (_TWO_PI * min(5.0, fs / 2000), _TWO_PI * min(200.0, fs / 50)),
        "omega_Q_bounds": (_TWO_PI * min(10.0, fs / 1000), _TWO_PI * min(1500.0, fs * 3 / 20)),
    }


def _resonance_modes(study: Study) -> list[tuple[float, float, float]]:
    """``(decay rate, damping ratio, J_L)`` of the plant's own oscillatory pole pair at the
    plant samples of the uncertainty box: ``J_L`` at 9 geometric points of its range, every
    other uncertain parameter at both ends of its range (the rest nominal)."""
    import numpy as np

    from srcdob.plant import plant_matrices

    axes: list[tuple[str, list[float]]] = []
    for key, (lo, hi) in sorted(study.uncertainty.items()):
        points = geometric_points(lo, hi, 9) if key == "J_L" else sorted({lo, hi})
        axes.append((key, points))
    modes = []
    for combo in itertools.product(*[points for _, points in axes]):
        values = {key: value for (key, _), value in zip(axes, combo, strict=True)}
        plant = study.plant.with_values(**values)
        A, _, _ = plant_matrices(plant)
        for pole in np.linalg.eigvals(A):
            if pole.imag > 0:
                modes.append((float(-pole.real), float(-pole.real / abs(pole)), plant.J_L))
    return modes


def plant_defaults(study: Study) -> tuple[dict[str, Any], dict[str, str]]:
    """The defaults of the settings that follow the plant, when ``[tuning]`` does not give them,
    and for each one that differs from its fixed default, why (the rule of
    :class:`TuningSpec`'s defaults):

    * ``min_decay_rate`` and ``min_damping``: SRC leaves the plant's own resonance where it
      is (section III-A), so a limit above what that pole pair has at some J_L of the range
      is infeasible by construction.  When the least decay rate (or damping ratio) of the
      plant's resonance over the uncertainty box is below the fixed default (5 1/s, 0.02),
      the default becomes half of it.  An undamped plant keeps the fixed defaults (zero would
      admit marginal modes): the tuner then reports it infeasible and why.
    * ``min_decay_rate`` is also at most a tenth of the upper ``omega_C_bounds`` (on a 100 Hz
      drive the feedback can be no faster than 12.6 rad/s, too slow to decay at 5 1/s).
    * ``horizon = max(1 s, 5/min_decay_rate)``: five time constants of the slowest mode the
      decay limit allows, at most 10⁶ samples.
    * ``grid_points = max(9, ⌈ln(J_L,hi/J_L,lo)/ln 1.26⌉ + 1)`` (at most 201): neighbouring
      plant samples differ by at most 26 % in J_L, as 9 points do over the knee's 6:1 range.

    >>> from srcdob.params import default_study
    >>> plant_defaults(default_study())[1]  # the knee keeps every fixed default
    {}
    """
    values: dict[str, Any] = {}
    why: dict[str, str] = {}
    modes = _resonance_modes(study)
    given = study.tuning
    if modes:
        slowest = min(modes)
        least = min(modes, key=lambda m: m[1])
        for key, fixed, (found, at), what in (
            ("min_decay_rate", _DEFAULT_DECAY_RATE, (slowest[0], slowest[2]), "decay rate"),
            ("min_damping", _DEFAULT_DAMPING, (least[1], least[2]), "damping ratio"),
        ):
            if key not in given and 0.0 < found < fixed:
                values[key] = found / 2
                why[key] = (
                    f"half the least {what} of the plant's own resonance, {found:.4g} at "
                    f"J_L = {at:.4g}; SRC keeps that mode, so the fixed default {fixed:g} "
                    "could not be met"
                )
    ts = study.implementation.sample_time
    bounds = given.get("omega_C_bounds", sampling_defaults(ts)["omega_C_bounds"])
    fastest = _upper(bounds)
    if "min_decay_rate" not in given and fastest is not None:
        limit = fastest / 10
        if limit < values.get("min_decay_rate", _DEFAULT_DECAY_RATE):
            values["min_decay_rate"] = limit
            why["min_decay_rate"] = (
                f"a tenth of the fastest feedback the search allows (omega_C_bounds up to "
                f"{fastest:.4g} rad/s); a loop that slow cannot decay at the fixed default "
                f"{_DEFAULT_DECAY_RATE:g} 1/s"
            )
    decay = given.get("min_decay_rate", values.get("min_decay_rate", _DEFAULT_DECAY_RATE))
    usable = isinstance(decay, int | float) and not isinstance(decay, bool)  # else: an error later
    if "horizon" not in given and usable and math.isfinite(decay) and decay > 0:
        horizon = min(max(_DEFAULT_HORIZON, 5.0 / decay), DERIVED_HORIZON_SAMPLES * ts)
        if horizon != _DEFAULT_HORIZON:
            values["horizon"] = horizon
            why["horizon"] = (
                f"five time constants of the slowest mode min_decay_rate = {decay:.4g} 1/s "
                f"allows (5/min_decay_rate, at most {DERIVED_HORIZON_SAMPLES:g} samples)"
            )
    lo, hi = study.range_of("J_L")
    if "grid_points" not in given and hi > lo:
        needed = math.ceil(math.log(hi / lo) / math.log(_GRID_RATIO)) + 1
        points = min(201, max(_DEFAULT_GRID_POINTS, needed))
        if points != _DEFAULT_GRID_POINTS:
            values["grid_points"] = points
            why["grid_points"] = (
                f"the J_L range spans a factor {hi / lo:.4g}: {points} geometric samples keep "
                f"neighbours within a factor {_GRID_RATIO:g}"
            )
    return values, why


def _upper(bounds: object) -> float | None:
    """The upper end of a ``[low, high]`` pair of numbers, or ``None`` (an error later)."""
    if isinstance(bounds, list | tuple) and len(bounds) == 2:
        hi = bounds[1]
        if isinstance(hi, int | float) and not isinstance(hi, bool) and math.isfinite(hi):
            return float(hi) if hi > 0 else None
    return None


def study_defaults(study: Study) -> tuple[dict[str, Any], dict[str, str]]:
    """Every default derived from the study, :func:`sampling_defaults` and
    :func:`plant_defaults`, and why, for those a plant rule changed from the fixed value (the
    sampling rule is the same for every study and is not repeated)."""
    plant_values, why = plant_defaults(study)
    goal_values, goal_why = goal_defaults(study)
    values = sampling_defaults(study.implementation.sample_time) | plant_values | goal_values
    return values, why | goal_why


def goal_defaults(study: Study) -> tuple[dict[str, Any], dict[str, str]]:
    """The defaults of the design goals that follow the study, when ``[tuning]`` does not
    give them, and why (every one is listed in ``tune``'s output):

    * ``encoder_counts``: the study's ``implementation.motor_encoder_counts``, else 65,536
      (a 16-bit encoder);
    * ``max_torque_noise``: 5 % of the torque scale, the study's ``torque_limit`` or else the
      motor torque of the load step (``load_step_torque/n``, 1 N·m by default): quantisation
      ripple above that is felt and heard;
    * ``max_peak_torque``: the study's ``torque_limit`` (none without one).

    >>> from srcdob.params import default_study
    >>> goal_defaults(default_study())[0]
    {'encoder_counts': 65536, 'max_torque_noise': 0.05}
    """
    impl, given = study.implementation, study.tuning
    values: dict[str, Any] = {}
    why: dict[str, str] = {}
    if "encoder_counts" not in given:
        counts = impl.motor_encoder_counts
        values["encoder_counts"] = counts or DEFAULT_ENCODER_COUNTS
        why["encoder_counts"] = (
            "the study's implementation.motor_encoder_counts"
            if counts
            else "a 16-bit motor encoder (the study gives no implementation.motor_encoder_counts)"
        )
    step = given.get("load_step_torque", study.plant.n)
    usable = isinstance(step, int | float) and not isinstance(step, bool) and step > 0
    if "max_torque_noise" not in given and usable:
        if impl.torque_limit is not None:
            scale, what = impl.torque_limit, "the torque limit"
        else:
            scale = float(step) / study.plant.n
            what = f"the motor torque of the load step ({scale:.4g} N·m)"
        values["max_torque_noise"] = NOISE_FRACTION * scale
        why["max_torque_noise"] = f"{NOISE_FRACTION:.0%} of {what}: ripple above that is felt"
    if "max_peak_torque" not in given and impl.torque_limit is not None:
        values["max_peak_torque"] = impl.torque_limit
        why["max_peak_torque"] = "the study's implementation.torque_limit"
    return values, why


def max_decay_rate(sample_time: float, delay_samples: int) -> float:
    """Largest closed-loop decay rate (1/s) a sampled loop with this timing can be asked for.

    A discrete pole ``z`` decays at ``σ = −ln|z| / T_s``.  With ``d ≥ 1`` samples of
    computation delay the dominant (rigid-body) mode is that of a gain ``g`` acting through the
    delay on an integrating plant, ``z^d (z − 1) + g = 0``; its spectral radius is smallest,
    ``d/(d + 1)``, at the double root reached for ``g = d^d/(d + 1)^(d+1)`` — so no such gain
    makes that mode decay faster than ``ln(1 + 1/d)/T_s`` (6931 1/s at 10 kHz with one sample of
    delay).  Without delay the bound is the Nyquist rate ``π/T_s`` (a pole radius of
    ``e^{−π} ≈ 0.04``: the mode is gone within one sample, faster than the sampler can show).
    This is a necessary condition only; the tuner reports a value below it that the
    constraints cannot meet as infeasible.

    >>> round(max_decay_rate(1e-4, 1), 3)
    6931.472
    >>> round(max_decay_rate(1e-4, 0), 3)
    31415.927
    """
    if delay_samples <= 0:
        return math.pi / sample_time
    return min(math.pi, math.log1p(1.0 / delay_samples)) / sample_time


def geometric_points(lo: float, hi: float, count: int) -> list[float]:
    """``count`` points spaced geometrically from ``lo`` to ``hi`` (both ends exact).

    >>> geometric_points(1.0, 4.0, 3)
    [1.0, 2.0, 4.0]
    """
    _check_geometric(lo, hi, count, minimum=1)
    if lo == hi:
        return [float(lo)] * count
    if count == 1:  # the geometric centre stands for the whole range
        return [math.sqrt(lo * hi)]
    ratio = math.log(hi / lo)
    inner = [lo * math.exp(ratio * k / (count - 1)) for k in range(1, count - 1)]
    return [float(lo), *inner, float(hi)]


def geometric_bins(lo: float, hi: float, count: int) -> list[tuple[float, float]]:
    """Split ``[lo, hi]`` into ``count`` adjacent bins of equal ratio ``hi_k/lo_k``.

    Geometric bins because the plant's resonance moves with ``1/√J_L``: equal ratios give
    bins of similar difficulty.  Neighbouring bins share their edge exactly.

    >>> [(round(a, 6), round(b, 6)) for a, b in geometric_bins(0.05, 0.2, 2)]
    [(0.05, 0.1), (0.1, 0.2)]
    """
    _check_geometric(lo, hi, count, minimum=1)
    ratio = math.log(hi / lo)
    edges = [lo * math.exp(ratio * k / count) for k in range(count + 1)]
    edges[0], edges[-1] = float(lo), float(hi)
    return list(itertools.pairwise(edges))


def _check_geometric(lo: float, hi: float, count: int, minimum: int) -> None:
    lo = validate.number("low", lo)
    hi = validate.number("high", hi)
    validate.positive("low", lo, reason="must be > 0 for geometric spacing")
    validate.interval("range", lo, hi)
    validate.integer("count", count, minimum=minimum)


@dataclass(frozen=True)
class TuningSpec:
    """Validated ``[tuning]`` options (every value SI; angles of margins in degrees).

    Defaults and why (Åström & Hägglund, *Advanced PID Control*, 2006, ch. 4 and 7, for the
    robustness numbers; the knee of Table I for the plant-dependent ones):

    * ``controller = "src+srcdob"``: the paper's method; ``"pid+dob"`` tunes the baseline.
    * ``objective = "disturbance"`` (MIGO spirit: best load-disturbance rejection the
      robustness constraints allow): the worst case over the range of
      ``∫₀^horizon θ_L(t)² dt`` after a unit step of the load-side torque ``d_L``, plus
      ``motor_weight`` times the same for a unit step of the motor-side torque ``d_M``.
      ``"bandwidth"``: maximise ``½(ln ω_C + ln ω_Q)`` (the largest gains the constraints
      allow).  ``"mix"``: minimise ``(1 − w)·ln J_disturbance − w·½(ln ω_C + ln ω_Q)`` with
      ``w = mix_weight``; logarithms make the mix free of units and reference values.
    * ``motor_weight = None`` means ``1/n²``: a motor-side torque acts on the load like ``n``
      times a load-side one (nominally ``d̂ = Q(d_M + d_L/n)``), so its squared error is about
      ``n²`` larger; ``1/n²`` counts both disturbances in the same load-referred units.
    * ``mix_weight = 0.5``: an even split, in ``[0, 1]``.
    * ``horizon = 1.0`` s: five time constants of the slowest mode the decay constraint
      allows (``5/min_decay_rate``), so transients are inside the window.  A finite horizon is
      needed because PID+DOB feeds back only ``θ_M`` and keeps a steady-state load error under
      a load step: its infinite-horizon integral diverges, the finite one stays comparable.
    * ``max_Ms = 2.0``: the upper end of the usual 1.2–2.0 range; it guarantees an upper gain
      margin ``≥ Ms/(Ms − 1) = 6 dB``, a lower one ``≤ Ms/(Ms + 1) = −3.5 dB`` only, and phase
      margin ``≥ 2 arcsin(1/(2 Ms)) ≈ 29°``.
    * ``min_disk_margin = 0.5`` (symmetric disk margin α = 1/‖S − ½‖∞): tolerates
      simultaneous gain changes in ``[0.6, 1.67]`` (±4.4 dB) and phase changes of ±28°;
      ``Ms ≤ 2`` alone only implies α ≥ 0.4.
    * ``min_gain_margin_dB = 6``, ``min_phase_margin_deg = 30``: the classical textbook minima
      (one-at-a-time margins; ``Ms ≤ 2`` implies the upper 6 dB, not the lower).  The gain
      margin counts in both directions: the upper (gain-increase) margin must be ``≥ +6 dB``
      and the lower (gain-reduction) margin, which loops with integrators have at a
      low-frequency phase crossover (PID+DOB on the knee: −13 dB), ``≤ −6 dB``.
      ``worst_gain_margin_dB`` is therefore ``min(upper, −lower)``
      (:attr:`srcdob.margins.Margins.gain_margin_abs_dB`, ``= |gain_margin_dB|`` of the
      margin closest to 0 dB) and is compared with the limit.
    * ``min_decay_rate = 5`` 1/s: every closed-loop mode's envelope falls by ``e`` within
      0.2 s; rules out marginal modes that stability alone would pass.  SRC cancels the
      resonance from its apparent plant instead of damping it, so the plant's own resonance
      stays a closed-loop mode: on the knee it decays at 42.6 1/s at ``J_Ln`` and 11.0 1/s at
      ``3 J_Ln``; 5 1/s keeps the default study feasible while flagging an undamped plant.
      Must be below :func:`max_decay_rate` of the study's implementation.
    * ``min_damping = 0.02``: the smallest closed-loop damping ratio.  The knee's own
      resonance has ζ = 0.101 at ``J_Ln`` but 0.040 at ``3 J_Ln``, and SRC keeps that pair, so
      the common 0.05–0.1 requirement would make the default study infeasible by
      construction; 0.02 (about 8 cycles of ringing per factor ``e``) still flags modes that
      are practically undamped.
    * ``omega_C_bounds = [2π·5, 2π·200]`` rad/s: 200 Hz keeps the feedback 50× below the
      10 kHz sampling (the 20–40× rule of thumb for sampled loops, with margin for the one
      sample of delay); 5 Hz is slower than any useful joint servo.  Contains the paper's
      50π, 100π (SRC) and 60π (PID) rad/s.
    * ``omega_Q_bounds = [2π·10, 2π·1500]`` rad/s: at 1.5 kHz the backward-difference
      velocity already lags by ``ω T_s/2 = 27°`` and the Q pole is ``exp(−ω_Q T_s) = 0.39``;
      beyond that the observer acts mostly on sampling artefacts.  Contains the paper's
      600·2π (SRCDOB) and 25·2π (DOB) rad/s.  Both bounds must lie below the Nyquist
      frequency ``π/T_s``.
    * ``bins = 4``: the schedule's geometric J_L bins (the issue's default).
    * ``grid_points = 9``: plant samples over each range, geometric; over the knee's 6:1
      range neighbours differ by 25 % in J_L (the worst case is refined between them).
    * ``multistart = 6``: starting points of the NLP, against local optima.
    * ``b_mn_zero = True``: design with ``B_Mn = 0`` (section III-C), i.e. ``β = 0``.
    """

    controller: str = "src+srcdob"
    objective: str = "goals"
    motor_weight: float | None = None
    mix_weight: float = 0.5
    horizon: float = 1.0
    max_Ms: float = 2.0
    min_disk_margin: float = 0.5
    min_gain_margin_dB: float = 6.0
    min_phase_margin_deg: float = 30.0
    min_decay_rate: float = 5.0
    min_damping: float = 0.02
    omega_C_bounds: tuple[float, float] = (_TWO_PI * 5.0, _TWO_PI * 200.0)
    omega_Q_bounds: tuple[float, float] = (_TWO_PI * 10.0, _TWO_PI * 1500.0)
    bins: int = 4
    grid_points: int = 9
    multistart: int = 6
    b_mn_zero: bool = True
    # design goals (objective "goals"; srcdob.optimise.goals): the soft goals traded off, their
    # weights and targets (in the goal's unit; absent: the reference design's value), the
    # scenarios' step heights (N·m; load None: n N·m), the motor encoder's counts per turn
    # for the torque noise, and the hard limits on the torque noise (N·m RMS) and peak torque
    goals: tuple[str, ...] = SOFT_GOALS
    goal_weights: tuple[tuple[str, float], ...] = ()
    goal_targets: tuple[tuple[str, float], ...] = ()
    load_step_torque: float | None = None
    motor_step_torque: float = 1.0
    encoder_counts: int = DEFAULT_ENCODER_COUNTS
    max_torque_noise: float = math.inf
    max_peak_torque: float = math.inf
    pareto_points: int = 7
    # schedule bins and anchors: the fraction of the largest normalised goal a bin may give
    # up to stay nearest the robust design (0: each bin at its own optimum)
    schedule_slack: float = 0.02
    # the settings the user did not give that were derived from the study (not a [tuning] key)
    derived: tuple[str, ...] = field(default=(), compare=False)
    # (key, why) for the derived settings whose rule changed the fixed default
    derived_notes: tuple[tuple[str, str], ...] = field(default=(), compare=False)

    def __post_init__(self) -> None:
        self._check_names()
        self._check_numbers()
        for name in ("omega_C_bounds", "omega_Q_bounds"):
            object.__setattr__(self, name, _bounds(name, getattr(self, name)))
        for name, minimum, maximum, why in (
            ("bins", 1, 64, "schedule bins"),
            ("grid_points", 2, 201, "plant samples per range"),
            ("multistart", 1, MAX_MULTISTART, f"starts; the scan has {MAX_MULTISTART} points"),
        ):
            value = validate.integer(name, getattr(self, name), minimum=minimum)
            validate.integer(
                name, value, maximum=maximum, reason=f"must be at most {maximum} ({why})"
            )
            object.__setattr__(self, name, value)
        validate.boolean("b_mn_zero", self.b_mn_zero)
        self._check_goals()

    def _check_goals(self) -> None:
        raw: object = self.goals
        if isinstance(raw, str) or not isinstance(raw, Sequence) or not raw:
            raise InputError("goals", raw, f"must be a non-empty list of {', '.join(SOFT_GOALS)}")
        for name in raw:
            validate.choice("goals", name, SOFT_GOALS)
        if len(set(raw)) != len(raw):
            raise InputError("goals", list(raw), "a goal is listed twice")
        object.__setattr__(self, "goals", tuple(raw))
        for table in ("goal_weights", "goal_targets"):
            raw_table = getattr(self, table)
            pairs = raw_table.items() if isinstance(raw_table, Mapping) else raw_table
            try:
                items = [(str(k), v) for k, v in pairs]
            except (TypeError, ValueError):
                raise InputError(table, raw_table, "must be a table of goal = number") from None
            checked = []
            for key, value in items:
                validate.choice(f"{table}.{key}", key, SOFT_GOALS)
                number = validate.positive(
                    f"{table}.{key}", value, reason="must be a finite number > 0"
                )
                checked.append((key, number))
            object.__setattr__(self, table, tuple(sorted(checked)))
        if self.load_step_torque is not None:
            value = validate.positive("load_step_torque", self.load_step_torque)
            object.__setattr__(self, "load_step_torque", value)
        object.__setattr__(
            self,
            "motor_step_torque",
            validate.positive("motor_step_torque", self.motor_step_torque),
        )
        counts = validate.integer("encoder_counts", self.encoder_counts, minimum=2)
        validate.integer("encoder_counts", counts, maximum=1 << 40, reason="must be at most 2^40")
        object.__setattr__(self, "encoder_counts", counts)
        for name in ("max_torque_noise", "max_peak_torque"):
            value = getattr(self, name)
            if isinstance(value, int | float) and not isinstance(value, bool) and value == math.inf:
                continue
            object.__setattr__(self, name, validate.positive(name, value))
        points = validate.integer("pareto_points", self.pareto_points, minimum=0)
        validate.integer("pareto_points", points, maximum=25, reason="must be at most 25")
        object.__setattr__(self, "pareto_points", points)

    def weight(self, goal: str) -> float:
        """The weight of a soft goal in the design rule (1 unless ``goal_weights`` says)."""
        return dict(self.goal_weights).get(goal, 1.0)

    def target(self, goal: str) -> float | None:
        """The target of a soft goal in its unit, ``None`` when not set (the reference
        design's value is then used)."""
        return dict(self.goal_targets).get(goal)

    def load_step_height(self, n: float) -> float:
        """The load-side step of the goals, N·m (default ``n``: 1 N·m at the motor)."""
        return float(n) if self.load_step_torque is None else self.load_step_torque

    def _check_names(self) -> None:
        for name, allowed in (("controller", TUNABLE_CONTROLLERS), ("objective", OBJECTIVES)):
            validate.choice(name, getattr(self, name), allowed)

    def _check_numbers(self) -> None:
        # (name, lowest allowed, lowest is allowed?, highest, highest is allowed?, why)
        limits: tuple[tuple[str, float, bool, float, bool, str], ...] = (
            ("mix_weight", 0.0, True, 1.0, True, "a weight in [0, 1]"),
            ("horizon", 0.0, False, math.inf, False, "a duration > 0 s"),
            # ‖S‖∞ ≥ 1 whenever L is strictly proper (S(∞) = 1), and = 1 only for L ≡ 0
            ("max_Ms", 1.0, False, math.inf, False, "> 1 (Ms = ‖S‖∞ ≥ 1 always)"),
            # S(∞) = 1 gives ‖S − ½‖∞ ≥ ½, so α ≤ 2
            ("min_disk_margin", 0.0, True, 2.0, False, "in [0, 2) (α ≤ 2 always)"),
            ("min_gain_margin_dB", 0.0, True, math.inf, False, ">= 0 dB"),
            ("min_phase_margin_deg", 0.0, True, 180.0, False, "in [0, 180) degrees"),
            # zero would admit marginally stable modes, which the tool must never certify
            ("min_decay_rate", 0.0, False, math.inf, False, "> 0 1/s"),
            ("min_damping", 0.0, True, 1.0, False, "a damping ratio in [0, 1)"),
            ("schedule_slack", 0.0, True, 0.5, True, "a fraction in [0, 0.5]"),
        )
        for name, lo, lo_ok, hi, hi_ok, why in limits:
            raw = getattr(self, name)
            validate.number(name, raw)  # "must be finite" before the range's own message
            value = validate.within(
                name, raw, lo, hi, low_open=not lo_ok, high_open=not hi_ok, reason=f"must be {why}"
            )
            object.__setattr__(self, name, value)
        if self.motor_weight is not None:
            weight = validate.nonnegative("motor_weight", self.motor_weight)
            object.__setattr__(self, "motor_weight", weight)

    @classmethod
    def from_mapping(
        cls,
        mapping: Mapping[str, Any],
        implementation: Implementation | None = None,
        *,
        defaults: Mapping[str, Any] | None = None,
        reasons: Mapping[str, str] | None = None,
    ) -> TuningSpec:
        """Validate a raw ``[tuning]`` table; with ``implementation``, also against its timing.

        ``defaults`` replace the fixed defaults of the keys the table does not give (default,
        with ``implementation``: :func:`sampling_defaults`); ``reasons[key]`` says why
        (``derived_notes``).  Errors name ``tuning.<key>`` and the value.
        """
        allowed = tuple(f.name for f in fields(cls) if f.name not in _RECORDS)
        # "derived", "derived_notes" (as_dict's record of what was derived) are recomputed
        values = {k: v for k, v in mapping.items() if k not in _RECORDS}
        for key, value in values.items():
            if key not in allowed:
                raise unknown_key(_SECTION, key, allowed, value)
        if defaults is None and implementation is not None:
            defaults = sampling_defaults(implementation.sample_time)
        if defaults is not None:
            missing = tuple(k for k in defaults if k not in values)
            values |= {k: defaults[k] for k in missing}
            values["derived"] = missing
            notes = reasons or {}
            values["derived_notes"] = tuple((k, notes[k]) for k in missing if k in notes)
        try:
            spec = cls(**values)
            if implementation is not None:
                spec._check_timing(implementation)
        except InputError as err:
            raise InputError(f"{_SECTION}.{err.field}", err.value, err.problem) from None
        return spec

    @classmethod
    def from_study(cls, study: Study, controller: str | None = None) -> TuningSpec:
        """The study's ``[tuning]`` table (``controller`` overriding its own), with the defaults
        derived from the study (:func:`study_defaults`), checked against its implementation."""
        tuning = dict(study.tuning)
        for key in _RECORDS:  # as_dict's record of what was derived: an output, not a setting
            if key in tuning:
                raise InputError(
                    f"{_SECTION}.{key}",
                    tuning[key],
                    "is what srcdob tune records in gains.json (meta.tuning), not a [tuning] "
                    "setting; remove it (the settings a study does not give are derived again)",
                )
        if controller is not None:
            tuning["controller"] = controller
        cls.from_mapping(tuning, study.implementation)  # the user's values first, on their own
        defaults, reasons = study_defaults(study)
        return cls.from_mapping(tuning, study.implementation, defaults=defaults, reasons=reasons)

    def _check_timing(self, implementation: Implementation) -> None:
        ts = implementation.sample_time
        limit = max_decay_rate(ts, implementation.delay_samples)
        if self.min_decay_rate >= limit:
            raise InputError(
                "min_decay_rate",
                self.min_decay_rate,
                f"must be < {limit:.6g} 1/s, the fastest decay a loop sampled every {ts:g} s "
                f"with {implementation.delay_samples} sample(s) of delay permits",
            )
        if self.horizon < 10 * ts:  # an integral over fewer samples says nothing about a mode
            raise InputError("horizon", self.horizon, f"must be >= 10 sample times ({10 * ts:g} s)")
        if self.horizon > MAX_HORIZON_SAMPLES * ts:  # each sample is simulated exactly
            raise InputError(
                "horizon",
                self.horizon,
                f"must be at most {MAX_HORIZON_SAMPLES:g} sample times "
                f"({MAX_HORIZON_SAMPLES * ts:g} s at this sampling)",
            )
        nyquist = math.pi / ts
        for name in ("omega_C_bounds", "omega_Q_bounds"):
            lo, hi = getattr(self, name)
            if hi >= nyquist:
                raise InputError(
                    name,
                    [lo, hi],
                    f"must stay below the Nyquist frequency π/T_s = {nyquist:.6g} rad/s",
                )

    def effective_motor_weight(self, n: float) -> float:
        """``motor_weight``, or ``1/n²`` (load-referred units) when it is not given."""
        return 1.0 / n**2 if self.motor_weight is None else self.motor_weight

    def violated(self, worst: Mapping[str, Any], rtol: float = 1e-9) -> list[str]:
        """The constraints that worst-case values break (keys as in :data:`CONSTRAINTS`).

        ``worst`` maps the gain-table fields (``worst_Ms`` …) to values; a missing or nan
        value counts as broken, since nothing then shows the constraint holds.  ``rtol``
        forgives rounding at an active constraint.

        >>> TuningSpec().violated({"worst_Ms": 2.1, "worst_disk_margin": 0.6,
        ...     "worst_gain_margin_dB": float("inf"), "worst_phase_margin_deg": 40.0,
        ...     "worst_decay_rate": 11.0, "worst_damping": 0.04})
        ['max_Ms']
        """
        broken = []
        for name, (key, sense) in CONSTRAINTS.items():
            limit = getattr(self, name)
            value = worst.get(key)
            missing = not isinstance(value, int | float) or math.isnan(value)
            if missing or (
                value > limit * (1 + rtol) if sense == "<=" else value < limit - rtol * abs(limit)
            ):
                broken.append(name)
        return broken

    def as_dict(self) -> dict[str, Any]:
        """Plain values for output files (bounds as lists, ``None`` kept)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("goal_weights", "goal_targets"):
                out[f.name] = dict(value)
                continue
            if f.name == "derived_notes":
                if value:  # only where a plant rule applied
                    out[f.name] = dict(value)
                continue
            out[f.name] = list(value) if isinstance(value, tuple) else value
        return out
