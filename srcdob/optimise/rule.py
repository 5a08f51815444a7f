"""The design rule of objective ``"goals"``: targets from a reference design, as systune does.

Each soft goal (:mod:`srcdob.optimise.goals`) is normalised by its target, ``w · g / target``
(1: the target just met), and the tuner minimises the largest normalised goal over the J_L
range under the hard goals (:class:`srcdob.optimise.problem.Problem`). A target the study does
not give is the value of the **reference design**, so that 1 means "as good as the reference
on this channel", and a tuned design below 1 on every goal is better than the reference on
every channel at once:

* the paper's hand-picked gains of the tuned controller (section IV, which section V uses
  too: ω_C = 50π, ω_Q = 600·2π rad/s for SRC+SRCDOB, 30·2π and 25·2π for PID+DOB; each ω
  clipped to its search bounds) when they are stable on every plant sample of the range —
  they need not meet the hard goals (on the knee they do not: Ms = 2.4), they define what "as
  good as the paper" means;
* otherwise those gains scaled by one common factor ``c`` (the paper's ratio ω_Q/ω_C kept),
  the largest that meets every hard goal (searched downward from 1 by factors of 0.8, then
  bisected, and upward when no smaller factor meets them); such a reference is also a start
  of the tuner, so the tuned design is never worse than it;
* when no factor meets the hard goals, the design the classical rule tunes (objective
  ``"disturbance"``: the best worst-case load-side rejection the hard goals allow).

The reference is a start of the tuner, and the tuned design is never worse than it by the
exact check (:func:`srcdob.optimise.tune.tune_range` keeps the reference when the optimum the
surrogate ranked first is a hair worse). The baseline controller is tuned with the same
targets, so that its normalised goals compare directly.

>>> from srcdob.params import default_study
>>> from srcdob.pipeline import tuning_spec
>>> study = default_study()
>>> ref = reference_design(study, tuning_spec(study))
>>> ref.how.split(",")[0], ref.factor
("the paper's section IV gains", 1.0)
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from srcdob._threads import single_blas_thread
from srcdob.controllers import Controller, make_controller
from srcdob.errors import CheckFailed
from srcdob.optimise.config import TuningSpec
from srcdob.optimise.goals import GOALS, GoalValues, goal_values, tracking_scenario
from srcdob.params import Implementation, Study, TwoInertiaParams

__all__ = [
    "Reference",
    "goal_inputs",
    "reference_design",
    "targets_and_reference",
    "with_targets",
]

_STEP_DOWN = 0.8  # the factor between the scaled paper gains tried before the bisection
_BISECTIONS = 6


@dataclass(frozen=True)
class Reference:
    """The reference design of the targets: the controller, its goals' exact values (over
    ``plants``, with the tracking cycle), the factor applied to the paper's gains (``nan`` for
    the classical fallback) and a sentence saying what it is."""

    controller: Controller
    values: GoalValues
    factor: float
    how: str
    plants: tuple[TwoInertiaParams, ...] = ()


def goal_inputs(study: Study, spec: TuningSpec) -> tuple[Any, int]:
    """What the NLP's goal surrogates need (:class:`srcdob.optimise.objective.GoalInputs`)
    and the length of the tracking cycle in samples: the same object for the same
    implementation, horizon and encoder (so that a loop model built on it can be reused:
    :func:`srcdob.optimise.tune.loop_model`)."""
    return _goal_inputs(study.implementation, spec.horizon, spec.encoder_counts)


@functools.lru_cache(maxsize=8)
def _goal_inputs(impl: Implementation, horizon: float, encoder_counts: int) -> tuple[Any, int]:
    from srcdob.optimise.objective import GoalInputs

    cycle = tracking_scenario(impl.sample_time)
    q_M = 2 * math.pi / encoder_counts
    counts_L = impl.load_encoder_counts
    q_L = 2 * math.pi / counts_L if counts_L else 0.0
    noise = (q_M**2 / 12, q_L**2 / 12)
    inputs = GoalInputs.of(cycle.r, cycle.d_L, impl.sample_time, horizon, noise)
    return inputs, cycle.t.size


def _plants(study: Study, spec: TuningSpec) -> list[TwoInertiaParams]:
    """The plant samples the reference design's goal values are taken over: the study's
    range at ``spec.grid_points``."""
    from srcdob.optimise.robustness import Box, samples_of

    return samples_of(Box.from_study(study), spec.grid_points)


def _meets_hard_goals(
    ctrl: Controller, study: Study, spec: TuningSpec, plants: Sequence[TwoInertiaParams]
) -> bool:
    """Every hard goal over the range: stability and margins (the grid samples, not refined),
    modes, torque noise and the steps' peak torque."""
    from srcdob.optimise.robustness import Box, robustness

    report = robustness(
        ctrl, Box.from_study(study), study.implementation, points=spec.grid_points, refine=False
    )
    if not report.stable or spec.violated(report.worst_fields()):
        return False
    values = goal_values(ctrl, study, spec, plants, tracking=False)
    return (
        values.torque_noise <= spec.max_torque_noise and values.peak_torque <= spec.max_peak_torque
    )


def _stable(ctrl: Controller, study: Study, plants: Sequence[TwoInertiaParams]) -> bool:
    from srcdob.loops import closed_loop

    return all(closed_loop(ctrl, p, study.implementation).is_stable for p in plants)


def _scaled(study: Study, spec: TuningSpec, factor: float) -> Controller:
    from srcdob.paper import paper_setting

    setting = paper_setting(spec.controller)
    (loC, hiC), (loQ, hiQ) = spec.omega_C_bounds, spec.omega_Q_bounds
    wC = min(max(factor * setting.omega_C, loC), hiC)
    wQ = min(max(factor * float(setting.omega_Q or 0.0), loQ), hiQ)
    return make_controller(spec.controller, study.plant, wC, wQ, b_mn_zero=spec.b_mn_zero)


def reference_design(study: Study, spec: TuningSpec) -> Reference:
    """The reference design of the targets (module docstring)."""
    from srcdob.paper import paper_setting

    plants = _plants(study, spec)
    setting = paper_setting(spec.controller)
    section = "IV"  # both designs' gains are printed there (section V uses the same)

    def ok(factor: float) -> bool:
        return _meets_hard_goals(_scaled(study, spec, factor), study, spec, plants)

    hi_C = spec.omega_C_bounds[1] / setting.omega_C
    hi_Q = spec.omega_Q_bounds[1] / float(setting.omega_Q or 1.0)
    lo_C = spec.omega_C_bounds[0] / setting.omega_C
    lo_Q = spec.omega_Q_bounds[0] / float(setting.omega_Q or 1.0)
    smallest, largest = min(lo_C, lo_Q), max(hi_C, hi_Q)
    paper = _scaled(study, spec, 1.0)
    values = goal_values(paper, study, spec, plants)
    if all(math.isfinite(values.value(g)) for g in spec.goals) and _stable(paper, study, plants):
        how = (
            f"the paper's section {section} gains, ω_C = {paper.omega_C:.4g}, ω_Q = "
            f"{float(paper.omega_Q or 0.0):.4g} rad/s (1 means as good as the paper's design)"
        )
        return Reference(paper, values, 1.0, how, tuple(plants))
    found: float | None = None
    if ok(1.0):
        found = 1.0
    else:
        good, bad = None, 1.0
        factor = 1.0
        while factor > smallest:
            factor *= _STEP_DOWN
            if ok(factor):
                good = factor
                break
            bad = factor
        if good is None:  # faster than the paper, then
            factor = 1.0
            while factor < largest and good is None:
                factor /= _STEP_DOWN
                if ok(factor):
                    good = factor
                else:
                    bad = factor
        if good is not None:
            for _ in range(_BISECTIONS):
                mid = math.sqrt(good * bad)
                if ok(mid):
                    good = mid
                else:
                    bad = mid
            found = good
    if found is not None:
        ctrl = _scaled(study, spec, found)
        how = (
            f"the paper's section {section} gains scaled by {found:.3g}: ω_C = "
            f"{ctrl.omega_C:.4g}, ω_Q = {float(ctrl.omega_Q or 0.0):.4g} rad/s"
            + (
                " (the paper's own gains: they meet every hard goal)"
                if found == 1.0
                else " (the largest factor at which every hard goal holds)"
            )
        )
        return Reference(ctrl, goal_values(ctrl, study, spec, plants), found, how, tuple(plants))
    from srcdob.optimise.tune import tune_range

    classical = replace(spec, objective="disturbance", goal_targets=())
    try:
        result = tune_range(study, classical)
    except CheckFailed:
        # no design meets the hard goals: the targets do not matter, and unless the paper's
        # gains give finite goals the tuner's own account of the infeasibility is the answer
        if not all(math.isfinite(values.value(g)) for g in spec.goals):
            raise
        how = (
            f"the paper's section {section} gains (no scaled version and no design of the "
            "classical rule meets the hard goals)"
        )
        return Reference(paper, values, math.nan, how, tuple(plants))
    ctrl = result.evaluation.controller
    how = (
        "the design of the classical rule (best worst-case load-side rejection under the hard "
        f"goals): ω_C = {ctrl.omega_C:.4g}, ω_Q = {float(ctrl.omega_Q or 0.0):.4g} rad/s; no "
        "scaled version of the paper's gains meets the hard goals"
    )
    return Reference(ctrl, goal_values(ctrl, study, spec, plants), math.nan, how, tuple(plants))


_CACHE: dict[Any, tuple[TuningSpec, Reference]] = {}


def with_targets(study: Study, spec: TuningSpec) -> TuningSpec:
    """``spec`` with a target for every soft goal: the given ones, else the reference
    design's values (recorded in ``derived`` and ``derived_notes``)."""
    return targets_and_reference(study, spec)[0]


@single_blas_thread
def targets_and_reference(study: Study, spec: TuningSpec) -> tuple[TuningSpec, Reference | None]:
    """:func:`with_targets` and the reference design it took the targets from (``None`` when
    every target was given). The same study and spec give the same result without computing
    it again."""
    where = (study.plant, tuple(sorted(study.uncertainty.items())), study.implementation)
    if all(spec.target(goal) is not None for goal in spec.goals):
        for key, (filled, reference) in _CACHE.items():
            if key[:3] == where and filled == spec:  # the targets this study's reference gave
                return spec, reference
        return spec, None
    key = (*where, spec)
    if key not in _CACHE:
        if len(_CACHE) > 32:
            _CACHE.clear()
        _CACHE[key] = _targets(study, spec)
    return _CACHE[key]


def _targets(study: Study, spec: TuningSpec) -> tuple[TuningSpec, Reference]:
    reference = reference_design(study, spec)
    targets = dict(spec.goal_targets)
    notes = dict(spec.derived_notes)
    for goal in spec.goals:
        if goal in targets:
            continue
        value = reference.values.shown(goal)
        if not (math.isfinite(value) and value > 0):
            raise CheckFailed(
                f"no target for the goal {goal}: the reference design ({reference.how}) gives "
                f"{value:.4g} {GOALS[goal].unit}; set tuning.goal_targets.{goal}"
            )
        targets[goal] = value
    notes["goal_targets"] = f"the values of the reference design, {reference.how}"
    derived = tuple(dict.fromkeys((*spec.derived, "goal_targets")))
    filled = replace(
        spec,
        goal_targets=tuple(sorted(targets.items())),
        derived=derived,
        derived_notes=tuple(sorted(notes.items())),
    )
    return filled, reference
