"""The trade-off between two soft goals, shown: a Pareto front by ε-constraints on the tuner.

For the default pair, load-side against motor-side step rejection: first the two anchors —
the design best on the first goal alone and the one best on the second alone, each under every
hard goal — then, for caps ``ε`` spaced geometrically between the anchors' values of the second
goal, the design best on the first goal with the second at most ``ε``
(:func:`srcdob.optimise.tune.tune_range` with ``caps``). Every point is checked exactly like a
tuned design (eigenvalues, margins, the goals); a cap no design meets under the hard goals is
an infeasible point, kept and marked. The points the others dominate (worse on both goals,
which a local optimum can give) are marked too, so that what is drawn as the front is monotone.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from srcdob._threads import single_blas_thread
from srcdob.errors import CheckFailed
from srcdob.optimise.config import TuningSpec
from srcdob.params import Study

__all__ = ["ParetoFront", "ParetoPoint", "pareto_front"]

_SAME = 1e-3  # relative difference below which two designs' goal values count as equal


@dataclass(frozen=True)
class ParetoPoint:
    """One point: the cap on the second goal (``None`` for an anchor), the design's values of
    both goals (their units) and its ``(ω_C, ω_Q)``, or why no design meets the cap
    (``infeasible``); ``dominated`` when another point is at least as good on both goals."""

    cap: float | None
    x: float
    y: float
    omega_C: float
    omega_Q: float
    infeasible: str | None = None
    dominated: bool = False

    @property
    def feasible(self) -> bool:
        return self.infeasible is None

    def as_dict(self) -> dict[str, Any]:
        return {
            "cap": self.cap,
            "x": self.x,
            "y": self.y,
            "omega_C": self.omega_C,
            "omega_Q": self.omega_Q,
            "feasible": self.feasible,
            "dominated": self.dominated,
            "infeasible": self.infeasible,
        }


@dataclass(frozen=True)
class ParetoFront:
    """The front of ``x_goal`` (minimised) against ``y_goal`` (capped), points by the cap."""

    x_goal: str
    y_goal: str
    points: tuple[ParetoPoint, ...]

    def front(self) -> tuple[ParetoPoint, ...]:
        """The feasible points no other dominates, by increasing ``y``."""
        return tuple(
            sorted((p for p in self.points if p.feasible and not p.dominated), key=lambda p: p.y)
        )

    def distinct(self, rel_tol: float = 1e-3) -> tuple[ParetoPoint, ...]:
        """The points of :meth:`front` that are distinct designs: a cap that does not bind
        ends at a design already on the front (both goals within ``rel_tol``), kept once."""
        kept: list[ParetoPoint] = []
        for p in self.front():
            if not any(
                math.isclose(p.x, q.x, rel_tol=rel_tol) and math.isclose(p.y, q.y, rel_tol=rel_tol)
                for q in kept
            ):
                kept.append(p)
        return tuple(kept)


def _point(
    study: Study,
    spec: TuningSpec,
    goals: tuple[str, str],
    cap: float | None,
    starts: tuple[tuple[float, float], ...] = (),
) -> ParetoPoint:
    from srcdob.optimise.tune import tune_range

    x_goal, y_goal = goals
    caps = () if cap is None else ((y_goal, cap),)
    try:
        result = tune_range(study, spec, caps=caps, tracking="tracking" in goals, starts=starts)
    except CheckFailed as err:
        return ParetoPoint(cap, math.nan, math.nan, math.nan, math.nan, str(err).splitlines()[0])
    ev = result.evaluation
    assert ev.goals is not None
    return ParetoPoint(
        cap,
        ev.goals.shown(x_goal),
        ev.goals.shown(y_goal),
        ev.controller.omega_C,
        float(ev.controller.omega_Q or 0.0),
    )


def _dominates(q: ParetoPoint, p: ParetoPoint) -> bool:
    """``q`` at least as good as ``p`` on both goals and better on one by more than
    :data:`_SAME` (rounding-level differences between two ends of the same design do not
    count)."""
    if not q.feasible:
        return False
    no_worse = q.x <= p.x * (1 + _SAME) and q.y <= p.y * (1 + _SAME)
    better = q.x < p.x * (1 - _SAME) or q.y < p.y * (1 - _SAME)
    return no_worse and better


@single_blas_thread
def pareto_front(
    study: Study,
    spec: TuningSpec,
    *,
    x_goal: str = "load_step",
    y_goal: str = "motor_step",
    points: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> ParetoFront:
    """The front of two soft goals over the study's range (module docstring); ``spec`` with
    its targets (:func:`srcdob.optimise.rule.with_targets`); ``points`` (default
    ``spec.pareto_points``, at least 2: the anchors) in all."""
    from srcdob.optimise.rule import with_targets

    count = max(2, spec.pareto_points if points is None else points)
    full = with_targets(study, spec)
    single = {
        goal: replace(full, goals=(goal,), goal_weights=(), multistart=min(full.multistart, 2))
        for goal in (x_goal, y_goal)
    }
    pair = (x_goal, y_goal)
    first = _point(study, single[x_goal], pair, None)
    if progress is not None:
        progress("pareto anchor")
    second = _point(study, single[y_goal], pair, None)
    if progress is not None:
        progress("pareto anchor")
    found = [first, second]
    # anchors within 0.1 % on the capped goal: one design is best on both, no trade-off
    if first.feasible and second.feasible and first.y > second.y * (1 + _SAME):
        lo, hi = math.log(second.y), math.log(first.y)
        previous = first
        for k in range(count - 2, 0, -1):  # from the first anchor's side, each from the last
            cap = math.exp(lo + (hi - lo) * k / (count - 1))
            starts = tuple((p.omega_C, p.omega_Q) for p in (previous, second) if p.feasible)
            point = _point(study, single[x_goal], pair, cap, starts)
            found.append(point)
            previous = point if point.feasible else previous
            if progress is not None:
                progress("pareto point")
    marked = []
    for p in found:
        dominated = p.feasible and any(q is not p and _dominates(q, p) for q in found)
        marked.append(replace(p, dominated=dominated))
    marked.sort(key=lambda p: (p.cap is not None, p.cap or 0.0))
    return ParetoFront(x_goal, y_goal, tuple(marked))
