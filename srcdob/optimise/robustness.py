"""Robustness over an uncertainty box: stability, margins and closed-loop modes, worst cases.

Plant samples: ``J_L`` on a geometric grid (required), the corners of every other uncertain
parameter (``K``, ``B_L``, ``J_M``, ``B_M``).  Per sample, stability by the closed-loop
eigenvalues first (docs/design.md, "Margins"); then the margins at the plant input
(:mod:`srcdob.margins`: classical gain and phase margins with their frequencies, the disk
margin α with its disk gain and phase margins, Ms) and the closed-loop modes (smallest damping
ratio and decay rate).

Worst cases are refined between grid points: bounded scalar minimisation over ``ln J_L``
between the neighbours of the worst grid sample (other parameters at that sample's corner).
During the search the margins come from :func:`srcdob.margins.margins_from_response` on the
exact ``L`` at the analysis grid (controller and ZOH plant responses multiplied; the worst
damping ratio and decay rate are searched with eigenvalues alone); each reported worst
value is then recomputed by :func:`srcdob.margins.margins` (exact refinement of crossings and
peaks) at the ``J_L`` where it occurs, so a reader can re-check it with that function alone.

Modes feedback leaves in place are reported (:func:`srcdob.loops.fixed_poles`, within 1 % of a
plant pole in the s-plane, digital poles mapped by ``ln z / T_s``): SRC cancels the resonance
from its apparent plant instead of damping it (eq. (13)), so the plant's own resonance pair
stays a closed-loop mode; on a plant without damping it sits on the unit circle and the loop is
only marginally stable — the verdict is then ``"marginal"`` with a warning, never ``"stable"``;
off the nominal plant the cancellation is inexact and too little
plant damping makes the loop unstable (warning with the plant's damping ratio).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from srcdob import validate
from srcdob._threads import single_blas_thread
from srcdob.controllers import Controller
from srcdob.digital import ControllerParameters, controller_ss
from srcdob.errors import InputError
from srcdob.loops import Mode, fixed_poles, interconnect, loop_response
from srcdob.margins import Margins, analysis_grid, margins, margins_from_response
from srcdob.optimise.metrics import METRICS, worst_where
from srcdob.params import LOOPS, PLANT_KEYS, Implementation, Loop, Study, TwoInertiaParams
from srcdob.plant import StateSpace, plant_ss, resonance_damping, sampled_plant

__all__ = [
    "METRICS",
    "Box",
    "RobustnessReport",
    "Sample",
    "Worst",
    "modes_meet",
    "robustness",
    "samples_of",
]

# a pole this close to the unit circle (relative) decays slower than rounding can tell apart
_MARGINAL = 1e-9
# below this plant damping ratio an SRC loop's instability is blamed on the plant's resonance
_WEAK_DAMPING = 0.02


@dataclass(frozen=True)
class Box:
    """The nominal plant and the ranges of the true plant's parameters (``J_L`` required)."""

    nominal: TwoInertiaParams
    ranges: Mapping[str, tuple[float, float]]

    def __post_init__(self) -> None:
        if not isinstance(self.nominal, TwoInertiaParams):
            raise InputError("nominal", self.nominal, "must be TwoInertiaParams")
        ranges = dict(self.ranges)
        if "J_L" not in ranges:
            raise InputError("uncertainty.J_L", None, "a J_L range is required")
        checked: dict[str, tuple[float, float]] = {}
        for key, (lo, hi) in ranges.items():
            if key not in PLANT_KEYS or key == "n":
                raise InputError(f"uncertainty.{key}", [lo, hi], "not an uncertain parameter")
            checked[key] = validate.interval(
                f"uncertainty.{key}",
                lo,
                hi,
                sign="positive" if key == "J_L" else "nonnegative",
                reason="must satisfy 0 < low <= high",
            )
        object.__setattr__(self, "ranges", dict(sorted(checked.items())))

    @classmethod
    def from_study(cls, study: Study, J_L_range: tuple[float, float] | None = None) -> Box:
        ranges = dict(study.uncertainty)
        ranges["J_L"] = J_L_range if J_L_range is not None else study.range_of("J_L")
        return cls(study.plant, ranges)


def samples_of(box: Box, points: int) -> list[TwoInertiaParams]:
    """``J_L`` geometric (``points``), times the corners of the other ranges."""
    lo, hi = box.ranges["J_L"]
    grid = [lo] if lo == hi else list(np.geomspace(lo, hi, points))
    others = [(k, sorted({a, b})) for k, (a, b) in box.ranges.items() if k != "J_L"]
    out: list[TwoInertiaParams] = []
    for corner in itertools.product(*[values for _, values in others]):
        base = box.nominal.with_values(**{k: v for (k, _), v in zip(others, corner, strict=True)})
        out.extend(base.with_values(J_L=float(j)) for j in grid)
    return out


@dataclass(frozen=True)
class Sample:
    """One plant sample: stability, margins and modes (``margins`` is ``None`` if unstable)."""

    plant: TwoInertiaParams
    stable: bool
    marginal: bool
    margins: Margins | None
    damping: float
    decay_rate: float
    fixed_modes: tuple[tuple[complex, float, float], ...]  # (s-plane pole, ζ, decay rate)

    @property
    def Ms(self) -> float:
        return self.margins.Ms if self.margins is not None else math.inf

    @property
    def disk_margin(self) -> float:
        return self.margins.disk_margin if self.margins is not None else 0.0

    @property
    def gain_margin_dB(self) -> float:
        """Gain margin in either direction, ``min(upper, −lower)`` in dB
        (:attr:`srcdob.margins.Margins.gain_margin_abs_dB`); 0 when unstable."""
        return self.margins.gain_margin_abs_dB if self.margins is not None else 0.0

    @property
    def phase_margin_deg(self) -> float:
        return abs(self.margins.phase_margin_deg) if self.margins is not None else 0.0


@dataclass(frozen=True)
class Worst:
    """A worst case over the box: its ``value`` and the plant where it occurs."""

    value: float
    plant: TwoInertiaParams

    @property
    def J_L(self) -> float:
        return self.plant.J_L


@dataclass(frozen=True)
class RobustnessReport:
    """Robustness of one controller over a box (see the module docstring).

    ``verdict``: ``"stable"`` (every sample asymptotically stable), ``"marginal"`` (a mode on
    the stability boundary up to rounding, e.g. an undamped resonance that SRC leaves in place)
    or ``"unstable"``.  ``worst`` maps the gain-table fields of :data:`METRICS` to
    :class:`Worst`; ``worst_gain_margin_dB`` is the smallest gain margin in either direction,
    ``min(upper, −lower)`` in dB (:attr:`srcdob.margins.Margins.gain_margin_abs_dB`): a
    gain-reduction margin of −13 dB counts as 13 dB, so "≥ 6 dB" means the loop tolerates a gain
    change by a factor 2 both up and down.  ``warnings``: plain sentences for the user.
    """

    controller: str
    impl: Implementation | None
    box: Box
    samples: tuple[Sample, ...]
    verdict: str
    worst: Mapping[str, Worst]
    warnings: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.verdict not in ("stable", "marginal", "unstable"):
            raise InputError("verdict", self.verdict, "must be stable, marginal or unstable")

    @property
    def stable(self) -> bool:
        return self.verdict == "stable"

    def worst_fields(self) -> dict[str, Any]:
        """The ``worst_*`` values and their ``*_J_L`` as :class:`optimise.tables.GainRow`
        fields (nan for an unstable design)."""
        out: dict[str, Any] = {}
        for key, worst in self.worst.items():
            where = worst_where(key)
            finite = self.stable or key in ("worst_decay_rate", "worst_damping")
            out[key] = worst.value if finite else math.nan
            out[where] = worst.J_L if finite else math.nan
        return out


class _Loops:
    """The controller's pieces, built once per robustness analysis and reused for every plant
    sample (the ZOH plants are cached by :func:`srcdob.plant.sampled_plant`)."""

    def __init__(self, ctrl: Controller, impl: Implementation | None) -> None:
        self.ctrl, self.impl = ctrl, impl
        self.delay = impl.delay_samples if impl is not None else 0
        self.closed_ctrl = controller_ss(ctrl, impl, extra_outputs=True)
        self.params = ControllerParameters.of(ctrl, impl)

    def plant(self, p: TwoInertiaParams) -> StateSpace:
        impl = self.impl
        return plant_ss(p) if impl is None else sampled_plant(p, impl.sample_time)

    def closed(self, p: TwoInertiaParams) -> StateSpace:
        return interconnect(self.plant(p), self.closed_ctrl, p, self.delay, True)

    def loop(self, p: TwoInertiaParams, w: NDArray[np.float64]) -> NDArray[np.complex128]:
        """``L`` at the plant input on the grid ``w`` (r = 0, d = 0):
        :func:`srcdob.loops.loop_response` (the controller's frequency model times the plant's
        response)."""
        return np.asarray(loop_response(self.params, [p], w, self.impl)[0])


def _modes(
    loops: _Loops, plant: TwoInertiaParams
) -> tuple[bool, bool, float, float, tuple[tuple[complex, float, float], ...]]:
    system = loops.closed(plant)
    poles = system.poles()
    dt = system.dt
    modes = [Mode.from_pole(p, dt) for p in poles]
    modes = [m for m in modes if math.isfinite(m.decay_rate)]
    if dt is None:
        marginal = bool(np.any(np.abs(poles.real) <= _MARGINAL * np.abs(poles)))
    else:
        marginal = bool(np.any(np.abs(np.abs(poles) - 1) <= _MARGINAL))
    # modes the feedback leaves (almost) where the plant has them (1 % in the s-plane; the
    # digital loop moves the pair SRC cancels by ~5e-4 only)
    fixed = tuple(
        (m.pole, m.damping, m.decay_rate)
        for m in (Mode.from_pole(p, dt) for p in fixed_poles(poles, plant, dt))
        if abs(m.pole.imag) > 0
    )
    damping = min((m.damping for m in modes), default=1.0)
    decay = min((m.decay_rate for m in modes), default=math.inf)
    stable = system.is_stable(poles=poles)
    return stable and not marginal, marginal, damping, decay, fixed


def _fast_sample(loops: _Loops, plant: TwoInertiaParams, with_margins: bool = True) -> Sample:
    """Modes and (with ``with_margins``) margins interpolated on the analysis grid."""
    stable, marginal, damping, decay, fixed = _modes(loops, plant)
    m = None
    if stable and with_margins:
        impl = loops.impl
        w = analysis_grid(loops.ctrl, plant, impl)
        nyquist = math.pi / impl.sample_time if impl is not None else None
        m = margins_from_response(w, loops.loop(plant, w), True, None, nyquist)
    return Sample(plant, stable, marginal, m, damping, decay, fixed)


def _exact_sample(loops: _Loops, plant: TwoInertiaParams) -> Sample:
    fast = _fast_sample(loops, plant, with_margins=False)
    if not fast.stable:
        return fast
    return Sample(
        plant,
        True,
        False,
        margins(loops.ctrl, plant, loops.impl),
        fast.damping,
        fast.decay_rate,
        fast.fixed_modes,
    )


def modes_meet(
    ctrl: Controller,
    plants: Sequence[TwoInertiaParams],
    impl: Implementation | None,
    min_damping: float,
    min_decay_rate: float,
) -> bool:
    """Whether the closed loop is asymptotically stable on every plant with every mode's
    damping ratio ``≥ min_damping`` and decay rate ``≥ min_decay_rate`` (eigenvalues only)."""
    loops = _Loops(ctrl, impl)
    for p in plants:
        stable, _, damping, decay, _ = _modes(loops, p)
        if not stable or damping < min_damping or decay < min_decay_rate:
            return False
    return True


def _badness(sample: Sample, attribute: str, larger_is_worse: bool) -> float:
    value = float(getattr(sample, attribute))
    return value if larger_is_worse else -value


def _refine(
    loops: _Loops,
    grid: list[Sample],
    index: int,
    attribute: str,
    *,
    larger_is_worse: bool,
    cache: dict[tuple[float, bool], Sample],
) -> Sample:
    """The worst sample between the neighbours of ``grid[index]`` (same corner); ``cache``
    is shared by the metrics of one corner (their searches often visit the same points)."""
    J = [s.plant.J_L for s in grid]
    lo, hi = J[max(index - 1, 0)], J[min(index + 1, len(J) - 1)]
    base = grid[index].plant
    if lo == hi:
        return grid[index]

    # the mode metrics need eigenvalues only
    with_margins = attribute not in ("decay_rate", "damping")

    def sample_at(u: float) -> Sample:
        key = (round(u, 12), with_margins)
        if key not in cache and (round(u, 12), True) in cache:
            return cache[round(u, 12), True]
        if key not in cache:
            cache[key] = _fast_sample(loops, base.with_values(J_L=math.exp(u)), with_margins)
        return cache[key]

    res = scipy.optimize.minimize_scalar(
        lambda u: -_badness(sample_at(u), attribute, larger_is_worse),
        bounds=(math.log(lo), math.log(hi)),
        method="bounded",
        options={"xatol": 1e-3 * math.log(hi / lo), "maxiter": 8},
    )
    found = sample_at(float(res.x))
    worse = _badness(found, attribute, larger_is_worse) > _badness(
        grid[index], attribute, larger_is_worse
    )
    return found if worse else grid[index]


@single_blas_thread
def robustness(
    ctrl: Controller,
    study_or_box: Study | Box,
    impl: Implementation | None = None,
    points: int = 9,
    refine: bool = True,
    *,
    loop: Loop = "digital",
) -> RobustnessReport:
    """Robustness of ``ctrl`` over a study's uncertainty box or a :class:`Box` (see the module
    docstring).

    The digital loop by default: a :class:`Study`'s own implementation (or ``impl``, to try
    another); a :class:`Box` has none, so it needs ``impl``. ``loop="continuous"`` analyses
    the ideal continuous loop (then ``impl`` must be ``None``)."""
    validate.choice("loop", loop, LOOPS, reason="must be digital or continuous")
    if isinstance(study_or_box, Study):
        box = Box.from_study(study_or_box)
        own = study_or_box.implementation_for(loop)
    elif isinstance(study_or_box, Box):
        box, own = study_or_box, None
    else:
        raise InputError("study_or_box", study_or_box, "must be a Study or a Box")
    if loop == "continuous" and impl is not None:
        raise InputError("impl", impl, "the continuous loop has no implementation")
    impl = impl if impl is not None else own
    if loop == "digital" and impl is None:
        raise InputError("impl", None, "a Box has no implementation: give impl, or loop=continuous")
    validate.integer("points", points, minimum=2, reason="must be an integer >= 2")
    plants = samples_of(box, points)
    loops = _Loops(ctrl, impl)
    samples = [_fast_sample(loops, p) for p in plants]
    per_corner = max(len({p.J_L for p in plants}), 1)
    worst: dict[str, Worst] = {}
    exact: dict[TwoInertiaParams, Sample] = {}
    caches: dict[int, dict[tuple[float, bool], Sample]] = {}
    refined: list[Sample] = []  # worst cases found between grid points: they count too
    for key, (attribute, larger) in METRICS.items():
        index = int(np.argmax([_badness(s, attribute, larger) for s in samples]))
        best = samples[index]
        if refine and best.stable:
            start = index - index % per_corner
            corner = samples[start : start + per_corner]
            best = _refine(
                loops,
                corner,
                index - start,
                attribute,
                larger_is_worse=larger,
                cache=caches.setdefault(start, {}),
            )
            refined.append(best)
        if best.stable and attribute in ("Ms", "disk_margin", "gain_margin_dB", "phase_margin_deg"):
            if best.plant not in exact:
                exact[best.plant] = _exact_sample(loops, best.plant)
            best = exact[best.plant]
        worst[key] = Worst(float(getattr(best, attribute)), best.plant)
    seen = [*samples, *refined]
    verdict = (
        "unstable"
        if any(not s.stable and not s.marginal for s in seen)
        else "marginal"
        if any(s.marginal for s in seen)
        else "stable"
    )
    return RobustnessReport(
        ctrl.name, impl, box, tuple(samples), verdict, worst, tuple(_warnings(ctrl, samples))
    )


def _warnings(ctrl: Controller, samples: Sequence[Sample]) -> list[str]:
    notes = []
    marginal = [s for s in samples if s.marginal]
    if marginal:
        s = marginal[0]
        kept = (
            ", ".join(
                f"{abs(p.imag) / (2 * math.pi):.1f} Hz (ζ = {z:.3g})"
                for p, z, _ in s.fixed_modes
                if p.imag > 0
            )
            or "none identified"
        )
        notes.append(
            f"{ctrl.name}: only marginally stable at J_L = {s.plant.J_L:g} (a closed-loop pole on "
            f"the stability boundary); modes the feedback leaves in place: {kept}. SRC cancels "
            "the resonance from its apparent plant instead of damping it, so a plant without "
            "damping keeps an undamped mode: no stable design exists for it"
        )
    unstable = [s for s in samples if not s.stable and not s.marginal]
    if unstable:
        left = [
            f"{abs(p.imag) / (2 * math.pi):.1f} Hz (decay {rate:.3g} 1/s)"
            for s in unstable
            for p, _, rate in s.fixed_modes
            if p.imag > 0
        ]
        zeta = min(resonance_damping(s.plant) for s in unstable)
        weak = zeta < _WEAK_DAMPING and ctrl.alpha is not None
        notes.append(
            f"{ctrl.name}: unstable at J_L = "
            + ", ".join(f"{s.plant.J_L:g}" for s in unstable[:4])
            + f" (fastest growth {max(-s.decay_rate for s in unstable):.3g} 1/s)"
            + (f"; modes left near the plant's own: {', '.join(left[:2])}" if left else "")
            + (
                f"; the plant's own resonance has damping ratio {zeta:.3g} — SRC cancels the "
                "resonance from its apparent plant instead of damping it, so too little plant "
                "damping leaves the loop (marginally) unstable"
                if weak
                else ""
            )
        )
    fixed = [s for s in samples if s.stable and s.fixed_modes]
    if fixed:
        s = min(fixed, key=lambda x: min(z for _, z, _ in x.fixed_modes))
        p, z, rate = min(s.fixed_modes, key=lambda m: m[1])
        notes.append(
            f"{ctrl.name}: the plant mode at {abs(p.imag) / (2 * math.pi):.1f} Hz is not moved by "
            f"the feedback (ζ = {z:.3g}, decay {rate:.3g} 1/s at J_L = {s.plant.J_L:g})"
        )
    return notes
