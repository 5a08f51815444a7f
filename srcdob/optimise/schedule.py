"""A gain schedule that interpolates: ω_C and ω_Q as smooth functions of J_L.

The binned schedule of :func:`srcdob.pipeline.tune_study` tunes each J_L bin on its own, and
neighbouring bins can land on unrelated optima (on the knee ω_C = 717 rad/s in one bin and 57 in
the next), which no drive can switch between smoothly. The scheduled design here is

    ln ω_C(J_L) = Σ_i a_i x^i,   ln ω_Q(J_L) = Σ_i b_i x^i,   x = ln(J_L/J_c) / ln √(J_hi/J_lo)

with ``J_c = √(J_lo J_hi)`` (so ``x ∈ [−1, 1]`` over the range) and polynomials of degree at
most 2. At each ``J_L`` the controller is designed with the nominal ``J_Ln = J_L`` (the drive
knows its posture, hence its load inertia), and ω_C, ω_Q are clipped to the search bounds.

Method:

1. **Anchors**: at ``K = max(5, bins + 1)`` geometric J_L points across the range (both ends
   included) the best fixed design for a narrow bin ``[J/1.02, 1.02 J]`` (clipped to the range;
   three plant samples) is tuned with :func:`optimise.tune.tune_range` under the study's
   constraints.
2. **Fit**: least squares of ``ln ω`` on ``x`` through the anchors, of the lowest degree
   (0, 1, 2) that passes every anchor within 5 % in ω_C and ω_Q and meets the constraints at
   every check point (the smoothest schedule that does the job).
3. **Check at frozen J_L**: at ``check_points`` geometric J_L values (default 64; the tests use
   200) the scheduled controller is evaluated exactly on the plant at that J_L
   (:func:`optimise.tune.evaluate`: eigenvalues, every margin, the exact disturbance
   objective). A degree whose design breaks a constraint anywhere is rejected; when every
   degree breaks one, the least violating is kept and its violations are listed (``violations``)
   — the output says so instead of claiming the schedule meets the constraints.

The objective at a frozen J_L is compared with the anchors' narrow-bin designs, interpolated
geometrically between neighbouring anchors (``ratio``); at the anchors themselves that is the
best fixed design tuned for a narrow bin there.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from srcdob.controllers import Controller, controller_gains, make_controller
from srcdob.errors import CheckFailed
from srcdob.optimise.config import TuningSpec, geometric_points
from srcdob.optimise.tune import evaluate, tune_range, with_spec
from srcdob.params import Study

__all__ = ["MAX_DEGREE", "ScheduledDesign", "neighbour_jumps", "tune_schedule"]

MAX_DEGREE = 2
_NARROW = 1.02  # the anchors' narrow bins: [J/1.02, 1.02 J]
_FIT_TOLERANCE = math.log(1.05)  # a degree fits when it passes every anchor within 5 % in ω
JUMP_FACTOR = 3.0  # neighbouring binned rows whose ω differ by more than this are flagged


@dataclass(frozen=True)
class ScheduledDesign:
    """ω_C(J_L), ω_Q(J_L) as polynomials in ``x = ln(J_L/J_c)/half_span`` (see the module
    docstring), the anchors they were fitted to, and the check at frozen J_L values."""

    controller: str
    J_L_range: tuple[float, float]
    center: float
    half_span: float
    omega_C_coefficients: tuple[float, ...]
    omega_Q_coefficients: tuple[float, ...]
    bounds: tuple[tuple[float, float], tuple[float, float]]
    b_mn_zero: bool
    anchors: tuple[dict[str, float], ...]
    checks: tuple[dict[str, Any], ...]
    violations: tuple[str, ...]

    def x(self, J_L: float) -> float:
        return math.log(J_L / self.center) / self.half_span if self.half_span > 0 else 0.0

    def omega(self, J_L: float) -> tuple[float, float]:
        """``(ω_C, ω_Q)`` at ``J_L`` (clipped to the search bounds)."""
        x = self.x(J_L)
        out = []
        for coefficients, (lo, hi) in zip(
            (self.omega_C_coefficients, self.omega_Q_coefficients), self.bounds, strict=True
        ):
            value = math.exp(sum(c * x**i for i, c in enumerate(coefficients)))
            out.append(min(max(value, lo), hi))
        return out[0], out[1]

    def controller_at(self, study: Study, J_L: float) -> Controller:
        """The controller the schedule runs at ``J_L``: designed with ``J_Ln = J_L``."""
        wC, wQ = self.omega(J_L)
        nominal = study.plant.with_values(J_L=J_L)
        return make_controller(self.controller, nominal, wC, wQ, b_mn_zero=self.b_mn_zero)

    @property
    def degree(self) -> int:
        return len(self.omega_C_coefficients) - 1

    @property
    def meets_constraints(self) -> bool:
        return not self.violations

    def as_dict(self) -> dict[str, Any]:
        """The JSON data of ``gains.json`` ``meta.scheduled``."""
        return {
            "controller": self.controller,
            "form": "ln omega = sum_i c[i] * x**i, x = ln(J_L / center) / half_span, "
            "omega clipped to bounds; designed with nominal J_L = J_L",
            "J_L_range": list(self.J_L_range),
            "center": self.center,
            "half_span": self.half_span,
            "degree": self.degree,
            "omega_C_coefficients": list(self.omega_C_coefficients),
            "omega_Q_coefficients": list(self.omega_Q_coefficients),
            "omega_C_bounds": list(self.bounds[0]),
            "omega_Q_bounds": list(self.bounds[1]),
            "b_mn_zero": self.b_mn_zero,
            "meets_constraints": self.meets_constraints,
            "violations": list(self.violations),
            "anchors": [dict(a) for a in self.anchors],
            "table": [dict(c) for c in self.checks],
        }


def _fit(x: Sequence[float], y: Sequence[float], degree: int) -> tuple[float, ...]:
    coefficients = np.polynomial.polynomial.polyfit(np.asarray(x), np.asarray(y), degree)
    return tuple(float(c) for c in coefficients)


def _reference(anchors: Sequence[dict[str, float]], J_L: float) -> float:
    """The anchors' narrow-bin objective at ``J_L``, geometric between neighbours."""
    Js = [a["J_L"] for a in anchors]
    values = [a["objective"] for a in anchors]
    if Js[0] >= J_L:
        return values[0]
    for (J0, v0), (J1, v1) in itertools.pairwise(zip(Js, values, strict=True)):
        if J_L <= J1:
            t = math.log(J_L / J0) / math.log(J1 / J0)
            if v0 > 0 and v1 > 0:
                return math.exp((1 - t) * math.log(v0) + t * math.log(v1))
            return (1 - t) * v0 + t * v1
    return values[-1]


def _check(
    design: ScheduledDesign,
    study: Study,
    spec: TuningSpec,
    points: Sequence[float],
    first_only: bool = False,
) -> tuple[list[dict[str, Any]], list[str]]:
    """The design at each frozen J_L of ``points``: its table rows and the constraints it
    breaks (``first_only``: stop at the first break, when only whether it breaks matters)."""
    frozen = with_spec(spec, grid_points=2)  # one plant: the range is a point
    rows: list[dict[str, Any]] = []
    violations: list[str] = []
    for J in points:
        if first_only and violations:
            break
        ctrl = design.controller_at(study, J)
        ev = evaluate(ctrl, study, frozen, (J, J), refine=False)  # one plant: nothing between
        reference = _reference(design.anchors, J)
        positive = spec.objective in ("disturbance", "goals")  # a ratio of positive numbers
        ratio = ev.objective / reference if positive else math.nan
        worst = ev.report.worst_fields()
        rows.append(
            {
                "J_L": J,
                **{k: v for k, v in controller_gains(ctrl).items() if k != "controller"},
                "objective": ev.objective,
                "objective_ratio": ratio,
                "stable": ev.report.stable,
                **{k: worst[k] for k in worst if k.startswith("worst_")},
                **(ev.goals.columns() if ev.goals is not None else {}),
                "violated": list(ev.violated),
            }
        )
        for name in ev.violated:
            violations.append(f"{name} at J_L = {J:.6g}")
    return rows, violations


def tune_schedule(
    study: Study,
    spec: TuningSpec,
    *,
    anchors: int | None = None,
    check_points: int = 64,
    progress: Callable[[str], None] | None = None,
    anchor: tuple[float, float] | None = None,
) -> ScheduledDesign:
    """The interpolating schedule of ``spec.controller`` over the study's J_L range (see the
    module docstring). Raises :class:`srcdob.errors.CheckFailed` when an anchor's narrow bin
    is itself infeasible (then no schedule through it can meet the constraints). ``anchor``
    (objective ``"goals"``: the robust design's ``(ω_C, ω_Q)``): each anchor is moved towards
    it within ``spec.schedule_slack`` (see :func:`optimise.tune.tune_range`), so that flat
    goals do not scatter the anchors across the box."""
    lo, hi = study.range_of("J_L")
    count = anchors if anchors is not None else max(5, spec.bins + 1)
    Js = geometric_points(lo, hi, count) if hi > lo else [lo]
    center = math.sqrt(lo * hi)
    half_span = 0.5 * math.log(hi / lo) if hi > lo else 0.0
    anchor_rows: list[dict[str, float]] = []
    narrow = with_spec(spec, grid_points=3)  # a bin of ±2 %: three plant samples span it
    for J in Js:
        bin_ = (max(lo, J / _NARROW), min(hi, J * _NARROW))
        try:
            result = tune_range(
                study, narrow, bin_, J, progress, anchor=anchor, starts=[anchor] if anchor else []
            )
        except CheckFailed as err:
            first = str(err).splitlines()[0]
            raise CheckFailed(f"no interpolating schedule: at J_L = {J:.6g}, {first}") from None
        ctrl = result.evaluation.controller
        anchor_rows.append(
            {
                "J_L": J,
                "omega_C": ctrl.omega_C,
                "omega_Q": float(ctrl.omega_Q or 0.0),
                "objective": result.evaluation.objective,
            }
        )
    x = [math.log(J / center) / half_span if half_span > 0 else 0.0 for J in Js]
    lnC = [math.log(a["omega_C"]) for a in anchor_rows]
    lnQ = [math.log(a["omega_Q"]) for a in anchor_rows]
    points = geometric_points(lo, hi, check_points) if hi > lo else [lo]
    candidates: list[tuple[int, ScheduledDesign]] = []
    for degree in range(min(MAX_DEGREE, len(Js) - 1) + 1):
        a, b = _fit(x, lnC, degree), _fit(x, lnQ, degree)
        miss = max(
            abs(sum(c * xi**i for i, c in enumerate(coef)) - y)
            for coef, ys in ((a, lnC), (b, lnQ))
            for xi, y in zip(x, ys, strict=True)
        )
        if miss > _FIT_TOLERANCE and degree < min(MAX_DEGREE, len(Js) - 1):
            continue  # does not pass through the anchors: a higher degree is needed
        design = ScheduledDesign(
            spec.controller,
            (float(lo), float(hi)),
            center,
            half_span,
            a,
            b,
            (spec.omega_C_bounds, spec.omega_Q_bounds),
            spec.b_mn_zero,
            tuple(anchor_rows),
            (),
            (),
        )
        # the ends first (where a polynomial through the anchors strays most), then inwards
        order = sorted(points, key=lambda J: -abs(design.x(J)))
        rows, broken = _check(design, study, spec, order, first_only=True)
        if not broken:  # the lowest degree that fits the anchors and meets every constraint
            rows.sort(key=lambda row: float(row["J_L"]))
            violations: list[str] = []
            break
        candidates.append((degree, design))
    else:  # every degree breaks a constraint: keep the least violating, with its account
        tried = [(*_check(d, study, spec, points), d) for _, d in candidates]
        rows, violations, design = min(tried, key=lambda t: len(t[1]))
    return ScheduledDesign(
        design.controller,
        design.J_L_range,
        design.center,
        design.half_span,
        design.omega_C_coefficients,
        design.omega_Q_coefficients,
        design.bounds,
        design.b_mn_zero,
        design.anchors,
        tuple(rows),
        tuple(violations),
    )


def neighbour_jumps(
    rows: Sequence[tuple[tuple[float, float], float, float]], factor: float = JUMP_FACTOR
) -> list[str]:
    """A sentence for each pair of neighbouring binned rows ``(J_L_range, ω_C, ω_Q)`` whose
    ω_C or ω_Q differ by more than ``factor``.

    >>> neighbour_jumps([((0.05, 0.1), 717.0, 768.0), ((0.1, 0.2), 57.0, 3399.0)])[0][:60]
    'schedule bins 1 and 2: omega_C 717 and 57 rad/s (a factor 12'
    """
    out = []
    for k, (a, b) in enumerate(itertools.pairwise(rows)):
        for name, va, vb in (("omega_C", a[1], b[1]), ("omega_Q", a[2], b[2])):
            if va > 0 and vb > 0 and max(va, vb) / min(va, vb) > factor:
                out.append(
                    f"schedule bins {k + 1} and {k + 2}: {name} {va:.4g} and {vb:.4g} rad/s "
                    f"(a factor {max(va, vb) / min(va, vb):.3g} > {factor:g} at J_L = "
                    f"{a[0][1]:.4g}); switching between them needs bumpless transfer"
                )
    return out
