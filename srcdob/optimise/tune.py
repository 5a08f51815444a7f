"""Tuning of ω_C and ω_Q over the uncertainty range for the digital loop, with casadi/IPOPT.

Method (robust rather than clever; two decision variables):

1. Decision variables ``u = (ln ω_C, ln ω_Q)`` inside ``omega_C_bounds × omega_Q_bounds``.
2. The loop is :class:`optimise.objective.LoopModel`: the controller response derived from the
   block formulas of :mod:`srcdob.digital` and the symbolic placement gains, as casadi
   expressions of ``u``; the ZOH plant per sample numeric on its own frequency grid.
3. Constraints inside the NLP, over every plant sample and grid frequency, in log form for
   scaling: ``ln|1 + L|² ≥ −2 ln max_Ms`` (``|S| ≤ max_Ms``) and
   ``ln 4|1 + L|² − ln|1 − L|² ≥ 2 ln min_disk_margin`` (``|S − ½| ≤ 1/α``).
4. Objective: ``"disturbance"`` minimises ``t`` with ``ln J_v(u) ≤ t`` for every sample (the
   worst case in epigraph form), ``J_v`` the Parseval surrogate of the finite-horizon integral
   (within ~0.2 % of the exact value on the knee); ``"bandwidth"`` maximises
   ``½(ln ω_C + ln ω_Q)``; ``"mix"`` minimises ``(1 − w) t − w ½(ln ω_C + ln ω_Q)``.
5. Multi-start: a coarse scan of the box evaluates the same casadi function; IPOPT starts from
   the ``multistart`` best scan points (feasible ones by objective, then the least violating),
   and stops early once two starts end at the best point found so far (the runs, kept in
   :class:`TuningResult` ``runs`` and in the report, are that evidence).
6. Closed-loop decay rate and damping are not smooth in ``u`` (eigenvalues): each NLP result is
   checked by the closed-loop eigenvalues of every sample; a violating result is cut back by
   bisection along the segment to its (checked) start point.  The classical gain and phase
   margins, and the frequency constraints between grid points, are checked a posteriori by
   :func:`optimise.robustness.robustness`; a violation tightens the NLP's Ms and disk limits by
   the missing ratio and re-solves (at most three rounds).
7. The reported objective is the exact one (:func:`optimise.objective.exact_disturbance`,
   worst over the samples), not the surrogate.

An infeasible specification raises :class:`srcdob.errors.CheckFailed` with the best achievable
worst-case Ms and disk margin inside the bounds.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg

from srcdob._threads import PerThread, single_blas_thread
from srcdob.arrays import FloatArray
from srcdob.controllers import Controller, make_controller
from srcdob.digital import controller_ss
from srcdob.errors import CheckFailed
from srcdob.loops import Mode, interconnect
from srcdob.optimise.config import TuningSpec
from srcdob.optimise.goals import GoalValues
from srcdob.optimise.objective import LoopModel, exact_disturbance
from srcdob.optimise.problem import GoalTerms, Problem, caps_terms
from srcdob.optimise.robustness import _MARGINAL, Box, RobustnessReport, robustness, samples_of
from srcdob.params import Implementation, Study, TwoInertiaParams
from srcdob.plant import plant_ss, sampled_plant

if TYPE_CHECKING:
    from srcdob.optimise.rule import Reference

__all__ = [
    "REFERENCE_KEPT",
    "Evaluation",
    "GoalTerms",
    "TuningResult",
    "evaluate",
    "normalised_goals",
    "objective_value",
    "tune_range",
]

_SCAN = 7  # scan points per axis for the multi-start


@dataclass(frozen=True)
class Evaluation:
    """A design evaluated exactly: objective (worst over the samples) and robustness.

    ``disturbance``: worst exact ``T_s Σ θ_L²`` (d_L step plus weighted d_M step) and the
    ``J_L`` where it occurs; ``steady_state_error``: largest final ``|θ_L|`` per unit ``d_L``.
    """

    controller: Controller
    objective: float
    disturbance: float
    disturbance_J_L: float
    steady_state_error: float
    report: RobustnessReport
    violated: tuple[str, ...]
    # the design goals' exact values (objective "goals", and every evaluation that asks) and
    # each soft goal's normalised value, w·value/target (1: the target just met)
    goals: GoalValues | None = None
    normalised: tuple[tuple[str, float], ...] = ()

    @property
    def feasible(self) -> bool:
        return self.report.stable and not self.violated

    def normalised_value(self, goal: str) -> float:
        return dict(self.normalised).get(goal, math.nan)


@dataclass(frozen=True)
class TuningResult:
    """The tuned design of one range: its evaluation, the binding constraints (name and the
    ``J_L`` where each binds) and the NLP runs (start and end ``(ω_C, ω_Q)``)."""

    evaluation: Evaluation
    J_L_range: tuple[float, float]
    binding: str
    binding_J_L: float | None
    active: tuple[tuple[str, float | None], ...]
    runs: tuple[tuple[tuple[float, float], tuple[float, float], str], ...]


def objective_value(spec: TuningSpec, disturbance: float, omega_C: float, omega_Q: float) -> float:
    """The classical objective of :class:`TuningSpec` (smaller is better) for given values
    (objective ``"goals"`` is the largest normalised goal: :func:`evaluate`)."""
    if spec.objective == "goals":
        raise ValueError("objective 'goals' has no closed form: evaluate the design")
    band = 0.5 * (math.log(omega_C) + math.log(omega_Q))
    if spec.objective == "disturbance":
        return disturbance
    if spec.objective == "bandwidth":
        return -band
    w = spec.mix_weight
    return float((1 - w) * math.log(disturbance) - w * band)


@single_blas_thread
def evaluate(
    ctrl: Controller,
    study: Study,
    spec: TuningSpec,
    J_L_range: tuple[float, float] | None = None,
    refine: bool = True,
    *,
    goals: bool | None = None,
    tracking: bool = True,
    caps: Sequence[tuple[str, float]] = (),
    report: RobustnessReport | None = None,
    values: GoalValues | None = None,
) -> Evaluation:
    """Exact objective and robustness of ``ctrl`` over the range (default: the study's);
    ``goals`` (default: with objective ``"goals"``) adds the design goals' exact values, their
    normalised values (against ``spec``'s targets, which must then be complete) and the hard
    goals on torque noise and peak torque among the violations. ``report`` (the robustness of
    ``ctrl`` over the range with ``spec.grid_points`` and ``refine``) and ``values`` (its goals
    over the range's ``spec.grid_points`` samples, with ``tracking``): what the caller has
    computed already, not computed again."""
    from srcdob.optimise.goals import goal_values

    if spec.objective == "goals" and any(spec.target(g) is None for g in spec.goals):
        from srcdob.optimise.rule import targets_and_reference

        spec = targets_and_reference(study, spec)[0]  # the reference design's values
    box = Box.from_study(study, J_L_range)
    impl = study.implementation
    weight = spec.effective_motor_weight(study.plant.n)
    if report is None:
        report = robustness(ctrl, box, impl, points=spec.grid_points, refine=refine)
    plants = samples_of(box, spec.grid_points)
    worst, where, steady = -math.inf, math.nan, 0.0
    for p in plants:
        J, _, ss = exact_disturbance(ctrl, p, impl, spec.horizon, weight)
        if worst < J:
            worst, where = J, p.J_L
        steady = max(steady, abs(ss)) if math.isfinite(ss) else math.nan
    value = (
        math.nan
        if spec.objective == "goals"
        else objective_value(spec, worst, ctrl.omega_C, float(ctrl.omega_Q or 1.0))
    )
    violated = list(spec.violated(report.worst_fields())) if report.stable else ["stability"]
    normalised: tuple[tuple[str, float], ...] = ()
    if not (goals or (goals is None and spec.objective == "goals")):
        values = None
    elif values is None:
        values = goal_values(ctrl, study, spec, plants, tracking=tracking)
    if values is not None:
        for goal, cap in caps:
            if values.shown(goal) > cap * (1 + 1e-6):
                violated.append(f"cap on {goal}")
        if values.torque_noise > spec.max_torque_noise * (1 + 1e-9):
            violated.append("max_torque_noise")
        if values.peak_torque > spec.max_peak_torque * (1 + 1e-9):
            violated.append("max_peak_torque")
        if all(spec.target(g) is not None for g in spec.goals):
            normalised = normalised_goals(values, spec)
            if spec.objective == "goals":
                value = max(v for _, v in normalised)
    return Evaluation(
        ctrl, value, worst, where, steady, report, tuple(violated), values, normalised
    )


def normalised_goals(values: GoalValues, spec: TuningSpec) -> tuple[tuple[str, float], ...]:
    """``weight · value / target`` of each soft goal of ``spec`` (targets in the goal's unit)."""

    out = []
    for goal in spec.goals:
        target = spec.target(goal)
        if target is None:
            raise ValueError(f"no target for the goal {goal}")
        out.append((goal, spec.weight(goal) * values.shown(goal) / target))
    return tuple(out)


def _modes_pass(
    ctrl: Controller,
    plants: Sequence[TwoInertiaParams],
    impl: Implementation | None,
    min_damping: float,
    min_decay_rate: float,
) -> bool:
    """:func:`optimise.robustness.modes_meet` with the eigenvalues of all plants' closed loops
    in one batched call: the same closed-loop matrices (:func:`srcdob.loops.interconnect`),
    the same LAPACK routine on each (``np.linalg.eigvals`` of a stack runs it matrix by matrix,
    so the poles are bit for bit those of :meth:`StateSpace.poles`), the same stability test
    (:meth:`StateSpace.is_stable`: rounding margin from the balanced matrix), marginality and
    mode limits (:meth:`srcdob.loops.Mode.from_pole`), hence the same decision."""
    if not plants:
        return True
    delay = impl.delay_samples if impl is not None else 0
    dt = float(impl.sample_time) if impl is not None else None
    closed_ctrl = controller_ss(ctrl, impl, extra_outputs=True)
    A = np.stack(
        [
            interconnect(
                plant_ss(p) if impl is None else sampled_plant(p, impl.sample_time),
                closed_ctrl,
                p,
                delay,
                True,
            ).A
            for p in plants
        ]
    )
    all_poles = np.asarray(np.linalg.eigvals(A), dtype=complex)
    for A_k, poles in zip(A, all_poles, strict=True):
        magnitude = np.abs(poles)
        if dt is None:
            if np.any(np.abs(poles.real) <= _MARGINAL * magnitude):
                return False
        elif np.any(np.abs(magnitude - 1) <= _MARGINAL):
            return False
        if poles.size:
            balanced, _ = scipy.linalg.matrix_balance(A_k, permute=False)
            margin = 1e-12 * max(float(np.linalg.norm(balanced)), 1.0)
            inside = poles.real < -margin if dt is None else magnitude < 1 - margin
            if not np.all(inside):
                return False
        modes = [Mode.from_pole(pole, dt) for pole in poles]
        modes = [m for m in modes if math.isfinite(m.decay_rate)]
        damping = min((m.damping for m in modes), default=1.0)
        decay = min((m.decay_rate for m in modes), default=math.inf)
        if damping < min_damping or decay < min_decay_rate:
            return False
    return True


def _modes_ok(
    ctrl: Controller, plants: Sequence[TwoInertiaParams], study: Study, spec: TuningSpec
) -> bool:
    return _modes_pass(ctrl, plants, study.implementation, spec.min_damping, spec.min_decay_rate)


# the loop models built so far, by their arguments, per thread (like the LMIs of
# optimise.lmi: a task in one thread of a Dask worker never shares casadi objects with another)
_MODELS: PerThread[LoopModel] = PerThread(16)


def loop_model(
    controller: str,
    nominal: TwoInertiaParams,
    impl: Implementation,
    plants: tuple[TwoInertiaParams, ...],
    *,
    horizon: float,
    motor_weight: float,
    b_mn_zero: bool,
    goals: Any,
) -> LoopModel:
    """:meth:`LoopModel.build` once per set of arguments and thread (a loop model is
    immutable, its arrays read-only): the Pareto front's points and the robust design share the
    range, the nominal plant and the goal inputs (the same object for the same inputs:
    :func:`optimise.rule.goal_inputs`; the key holds it, so its identity is never reused)."""
    build = functools.partial(
        LoopModel.build, controller, nominal, impl, plants,
        horizon=horizon, motor_weight=motor_weight, b_mn_zero=b_mn_zero, goals=goals,
    )  # fmt: skip
    return _MODELS.get((*build.args, *sorted(build.keywords.items())), build)


# the line of ``TuningResult.runs`` that says the reference design was kept (not an NLP run)
REFERENCE_KEPT = "the reference design: better than the optimum found"


@single_blas_thread
def tune_range(
    study: Study,
    spec: TuningSpec,
    J_L_range: tuple[float, float] | None = None,
    nominal_J_L: float | None = None,
    progress: Callable[[str], None] | None = None,
    *,
    caps: Sequence[tuple[str, float]] = (),
    tracking: bool = True,
    starts: Sequence[tuple[float, float]] = (),
    anchor: tuple[float, float] | None = None,
) -> TuningResult:
    """Tune ``spec.controller`` over ``J_L_range`` (default: the study's) designed with the
    nominal ``nominal_J_L`` (default: the study's nominal); see the module docstring.

    Objective ``"goals"`` only: ``caps`` are upper bounds on soft goals (goal, value in its
    unit) as further hard goals (the ε-constraints of a Pareto front); ``tracking=False``
    leaves the cycle out of the exact evaluation (when it is not among ``spec.goals``);
    ``starts``: ``(ω_C, ω_Q)`` points the NLP starts from first (e.g. a neighbour's optimum);
    ``anchor``: an ``(ω_C, ω_Q)`` (the robust design, for a schedule bin) the result is moved
    towards, as far as ``spec.schedule_slack`` of the largest normalised goal allows (see
    :func:`_anchored`)."""
    if caps and spec.objective != "goals":
        raise ValueError("caps on goals need objective 'goals'")
    rng = J_L_range if J_L_range is not None else study.range_of("J_L")
    nominal = study.plant if nominal_J_L is None else study.plant.with_values(J_L=nominal_J_L)
    plants = samples_of(Box.from_study(study, rng), spec.grid_points)
    weight = spec.effective_motor_weight(study.plant.n)
    goal: GoalTerms | None = None
    cap: GoalTerms | None = None
    inputs = None
    cycle = 0  # samples of the tracking cycle (objective "goals")
    first: list[tuple[float, float]] = list(starts)
    reference = None
    floor = 0.0  # at most the reference's objective: its normalised goals are w on its targets
    if spec.objective == "goals":
        from srcdob.optimise.rule import goal_inputs, targets_and_reference

        floor = max((spec.weight(g) for g in spec.goals if spec.target(g) is None), default=0.0)
        spec, reference = targets_and_reference(study, spec)
        inputs, cycle = goal_inputs(study, spec)
        goal = GoalTerms.of(spec, study, len(plants), cycle)
        if caps:
            cap = caps_terms(spec, study, dict(caps), len(plants), cycle)
        if reference is not None:  # a start at which every normalised goal is its weight
            ref = reference.controller
            ref_omega = (float(ref.omega_C), float(ref.omega_Q or spec.omega_Q_bounds[0]))
            first.append(ref_omega)
    model = loop_model(
        spec.controller,
        nominal,
        study.implementation,
        tuple(plants),
        horizon=spec.horizon,
        motor_weight=weight,
        b_mn_zero=spec.b_mn_zero,
        goals=inputs,
    )

    def design(s: Any, problem: Problem) -> Controller:
        wC, wQ = problem.omega(s)
        return make_controller(spec.controller, nominal, wC, wQ, b_mn_zero=spec.b_mn_zero)

    # a hair inside the limits: the exact check refines peaks between grid frequencies
    Ms, disk = spec.max_Ms * (1 - 1e-4), spec.min_disk_margin * (1 + 1e-4)
    evaluations: list[Evaluation] = []
    runs: list[tuple[tuple[float, float], tuple[float, float], str]] = []
    noise_limit = spec.max_torque_noise * (1 - 1e-4) if goal is not None else math.inf
    problem = Problem(model, spec, Ms, disk, goal=goal, noise_limit=noise_limit, cap=cap)
    checked: dict[tuple[float, ...], bool] = {}

    def modes_ok(s: Any) -> bool:
        """The eigenvalue check of the design at scaled ``s``, once per point (the box, hence
        the design at ``s``, is the same for every round's problem)."""
        key = tuple(float(v) for v in s)
        if key not in checked:
            checked[key] = _modes_ok(design(s, problem), plants, study, spec)
        return checked[key]

    grid = [(i + 0.5) / _SCAN for i in range(_SCAN)]
    points = list(itertools.product(grid, grid))
    scanned = sorted(
        zip(problem.scan_points(points), points, strict=True),
        key=lambda item: (item[0][0] > 0, item[0][0] if item[0][0] > 0 else item[0][1]),
    )
    # the surrogate knows nothing of closed-loop stability: start from the best-ranked scan
    # points whose modes pass the eigenvalue check, and only then from the others; only the
    # first ``multistart`` starts are used, so the screening stops once that many pass
    passing: list[Any] = []
    failing: list[Any] = []
    for _, s in scanned:
        (passing if modes_ok(s) else failing).append(s)
        if len(passing) >= spec.multistart:
            break
    starts = [problem.scaled(*omega) for omega in first] + passing + failing
    for _round in range(3):
        candidates = []
        for s in starts[: spec.multistart]:
            end, status = problem.solve(s)
            start_ok = modes_ok(s)
            end_ok = modes_ok(end)
            if not end_ok and start_ok:
                lo, hi = np.asarray(s), end  # cut back towards the checked start
                for _ in range(10):
                    mid = (lo + hi) / 2
                    if modes_ok(mid):
                        lo = mid
                    else:
                        hi = mid
                end, status, end_ok = lo, status + " (cut by the eigenvalue check)", True
            runs.append((problem.omega(s), problem.omega(end), status))
            violation, f, _ = problem.scan_point(end)
            # never prefer a design the eigenvalues reject over one they accept
            candidates.append((not end_ok, violation > 1e-3, f, tuple(end)))
            if progress is not None:
                progress(status)
            if _agree(candidates):
                break  # two starts ended at the best point: the runs record them
        candidates.sort()
        pick = candidates[0]
        chosen = np.asarray(pick[-1])
        near = anchor is not None and goal is not None and spec.schedule_slack > 0
        evaluation = None
        if near:  # the design nearest the anchor within the slack, checked instead of the pick
            assert anchor is not None
            moved = _anchored(problem, chosen, anchor, modes_ok=modes_ok, runs=runs)
            if moved is not None:
                # the slack against the optimum's surrogate (within ~0.3 % of the exact value)
                limit = math.exp(problem.scan_point(chosen)[2]) * (1 + spec.schedule_slack)
                evaluation = evaluate(
                    design(moved, problem), study, spec, rng, tracking=tracking, caps=caps
                )
                evaluations.append(evaluation)
                if evaluation.feasible and evaluation.objective <= limit:
                    break
                if evaluation.feasible:  # beyond the slack: the optimum itself is checked
                    evaluation = None
        if evaluation is None:
            evaluation = evaluate(
                design(chosen, problem), study, spec, rng, tracking=tracking, caps=caps
            )
            evaluations.append(evaluation)
            if evaluation.feasible:
                break
        # tighten from the design that failed
        problem, Ms, disk, noise_limit, cap = _tightened(
            evaluation,
            problem,
            study,
            (Ms, disk, noise_limit),
            cap=cap,
            caps=caps,
            samples=len(plants),
            cycle=cycle,
        )
        if goal is not None:
            starts = _warm(candidates, starts)
    # the feasible one if any (only the last round can be, and an anchored design after it
    # replaces the optimum), else the best objective
    best = evaluations[-1]
    if not best.feasible:
        best = max(evaluations, key=lambda ev: (ev.feasible, -ev.objective))
    if not best.feasible:
        raise CheckFailed(
            _infeasible_message(
                problem, spec, best, rng, lambda s: _stable(design(s, problem), plants, study)
            )
        )
    if reference is not None and anchor is None and nominal_J_L is None and best.objective > floor:
        # the reference is one of the starts, but the ends are ranked by the surrogate (within
        # ~0.3 % of the exact check): the optimum found can be a hair worse than the reference
        # by the exact check, and the tuned design is never worse than the reference
        ref_check = _checked_reference(reference, study, spec, rng, tracking=tracking, caps=caps)
        if ref_check is not None and ref_check.feasible and ref_check.objective < best.objective:
            best = ref_check
            runs.append((ref_omega, ref_omega, REFERENCE_KEPT))
    binding, binding_J_L, active = _binding(best, spec)
    return TuningResult(
        best, (float(rng[0]), float(rng[1])), binding, binding_J_L, tuple(active), tuple(runs)
    )


def _checked_reference(
    reference: Reference,
    study: Study,
    spec: TuningSpec,
    rng: tuple[float, float],
    *,
    tracking: bool,
    caps: Sequence[tuple[str, float]],
) -> Evaluation | None:
    """The reference design's exact evaluation over ``rng``, as :func:`evaluate` gives it
    (its goals' values taken from ``reference`` when they are over the same samples, with the
    tracking cycle); ``None`` when its margins already break a hard constraint, so that it
    cannot be kept."""
    ctrl = reference.controller
    box = Box.from_study(study, rng)
    report = robustness(ctrl, box, study.implementation, points=spec.grid_points, refine=True)
    if not report.stable or list(spec.violated(report.worst_fields())):
        return None
    same = tracking and tuple(samples_of(box, spec.grid_points)) == reference.plants
    values = reference.values if same else None
    return evaluate(
        ctrl, study, spec, rng, tracking=tracking, caps=caps, report=report, values=values
    )


def _warm(candidates: Sequence[tuple[Any, ...]], starts: Sequence[Any]) -> list[Any]:
    """The next round's starts: this round's two best ends first, then the others."""
    ends = list(dict.fromkeys(tuple(c[-1]) for c in sorted(candidates)))
    return [np.asarray(e) for e in ends[:2]] + list(starts)


# the least a limit is tightened by after an exact check found it broken (a ratio just below
# 1 would leave the surrogate's optimum where it was, round after round)
_MIN_TIGHTEN = 0.999


def _tightened(
    evaluation: Evaluation,
    problem: Problem,
    study: Study,
    limits: tuple[float, float, float],
    *,
    cap: GoalTerms | None,
    caps: Sequence[tuple[str, float]],
    samples: int,
    cycle: int,
) -> tuple[Problem, float, float, float, GoalTerms | None]:
    """The next round's NLP after an a posteriori violation (between grid points, a classical
    margin, the noise limit or a cap the surrogate missed): the limits tightened by the missing
    ratio; returns it with the new ``(Ms, disk, noise limit, cap)``."""
    Ms, disk, noise_limit = limits
    spec = problem.spec
    worst = evaluation.report.worst_fields()
    Ms = Ms * min(1.0, spec.max_Ms / max(worst["worst_Ms"], 1e-9)) ** 1.5
    disk = disk * max(1.0, spec.min_disk_margin / max(worst["worst_disk_margin"], 1e-9)) ** 1.5
    if "min_gain_margin_dB" in evaluation.violated or "min_phase_margin_deg" in (
        evaluation.violated
    ):
        Ms, disk = 1 + (Ms - 1) * 0.9, disk * 1.05
    if evaluation.goals is not None and "max_torque_noise" in evaluation.violated:
        # at least 0.1 % tighter: the surrogate's noise may sit that far below the exact value
        noise_limit *= min(spec.max_torque_noise / evaluation.goals.torque_noise, _MIN_TIGHTEN)
    if evaluation.goals is not None and caps:  # a hair tighter where the surrogate missed
        tight = dict(caps) if cap is None else dict(zip(cap.terms, cap.limits, strict=True))
        for g, limit in caps:
            if f"cap on {g}" in evaluation.violated:
                tight[g] *= min(limit / evaluation.goals.shown(g), _MIN_TIGHTEN)
        cap = caps_terms(spec, study, tight, samples, cycle)
    goal = problem.goal
    new = Problem(problem.model, spec, Ms, disk, goal=goal, noise_limit=noise_limit, cap=cap)
    return new, Ms, disk, noise_limit, cap


def _anchored(
    problem: Problem,
    best_s: FloatArray,
    anchor: tuple[float, float],
    *,
    modes_ok: Callable[[Any], bool],
    runs: list[tuple[tuple[float, float], tuple[float, float], str]],
) -> FloatArray | None:
    """The scaled design nearest ``anchor`` whose largest normalised goal (surrogate) is at
    most ``1 + schedule_slack / 2`` times the optimum's, under the same hard goals (the NLP of
    ``problem`` with :class:`Problem`'s ``anchor``), solved from the anchor;
    ``None`` when it is the optimum itself or fails the eigenvalue check. The caller keeps it
    only if the exact check passes and its largest normalised goal is within
    ``schedule_slack`` of the optimum's."""
    target = problem.scaled(*anchor)
    _, _, worst = problem.scan_point(best_s)
    ceiling = worst + math.log1p(problem.spec.schedule_slack / 2)
    near = Problem(
        problem.model,
        problem.spec,
        problem.Ms,
        problem.disk,
        goal=problem.goal,
        noise_limit=problem.noise_limit,
        cap=problem.cap,
        anchor=(target, ceiling),
    )
    if near.feasible_at(target) and modes_ok(target):
        # the anchor itself meets every constraint of that NLP (the slack, the hard goals,
        # the caps): it is the nearest point, exactly, where a solve from it would end a
        # solver tolerance away (and the bins' gains would differ from the robust row's in
        # their seventh digit)
        runs.append((problem.omega(target), problem.omega(target), "the anchor (within the slack)"))
        end = np.asarray(target)
        return None if math.dist(end, best_s) < 1e-6 else end
    found: list[tuple[float, tuple[float, ...]]] = []
    for s in (np.asarray(target),):  # from the anchor: the nearest point is found from there
        end, status = near.solve(s)
        runs.append((problem.omega(s), problem.omega(end), status + " (towards the anchor)"))
        violation, _, end_worst = problem.scan_point(end)
        if violation > 1e-3 or end_worst > ceiling + 1e-6 or not modes_ok(end):
            continue
        found.append((math.dist(end, target), tuple(end)))
    if not found:
        return None
    end = np.asarray(min(found)[1])
    return None if math.dist(end, best_s) < 1e-6 else end


def _agree(candidates: Sequence[tuple[bool, bool, float, tuple[float, ...]]]) -> bool:
    """Whether the best candidate so far was reached from two starts (ends within 1e-5 of
    the scaled box): the multistart's optimality evidence, enough to stop."""
    if len(candidates) < 2:
        return False
    best = min(candidates)
    return sum(math.dist(best[-1], c[-1]) < 1e-5 for c in candidates) >= 2


def _binding(
    ev: Evaluation, spec: TuningSpec, rtol: float = 2e-3
) -> tuple[str, float | None, list[tuple[str, float | None]]]:
    """Active constraints at the optimum, tightest first (relative slack below ``rtol``)."""
    worst = ev.report.worst_fields()
    slack: list[tuple[float, str, float | None]] = []
    from srcdob.optimise.config import CONSTRAINTS

    for name, (key, sense) in CONSTRAINTS.items():
        limit, value = getattr(spec, name), worst[key]
        rel = (limit - value) / limit if sense == "<=" else (value - limit) / max(abs(limit), 1e-12)
        where = worst[f"{key.removesuffix('_dB').removesuffix('_deg')}_J_L"]
        slack.append((rel, name, float(where)))
    for label, value, (lo, hi) in (
        ("omega_C_bounds", ev.controller.omega_C, spec.omega_C_bounds),
        ("omega_Q_bounds", float(ev.controller.omega_Q or 0), spec.omega_Q_bounds),
    ):
        slack.append((math.log(value / lo), f"{label}.lo", None))
        slack.append((math.log(hi / value), f"{label}.hi", None))
    slack.sort()
    active = [(name, where) for rel, name, where in slack if rel <= rtol]
    if not active:
        return "none", None, []
    return active[0][0], active[0][1], active


def _stable(ctrl: Controller, plants: Sequence[TwoInertiaParams], study: Study) -> bool:
    """Asymptotic stability on every plant sample (eigenvalues; no damping or decay limit)."""
    return _modes_pass(ctrl, plants, study.implementation, 0.0, 1e-9)


def _infeasible_message(
    problem: Problem,
    spec: TuningSpec,
    best: Evaluation,
    rng: tuple[float, float],
    stable_at: Callable[[Any], bool],
) -> str:
    """The best worst-case Ms and disk margin reachable inside the bounds (dense scan of the
    designs that are stable on every plant sample: margins of an unstable loop mean nothing)."""
    grid = np.linspace(0, 1, 15)
    best_Ms: tuple[float, tuple[float, float] | None] = (math.inf, None)
    best_disk: tuple[float, tuple[float, float] | None] = (0.0, None)
    for s in itertools.product(grid, grid):
        if not stable_at(s):
            continue
        one_plus, one_minus, _ = (
            np.array(v).ravel() for v in problem.values([*s, *[0.0] * (problem.nx - 2)])
        )
        Ms = 1 / math.sqrt(one_plus.min())
        disk = float(np.min(2 * np.sqrt(one_plus / one_minus)))
        if Ms < best_Ms[0]:
            best_Ms = (Ms, problem.omega(s))
        if disk > best_disk[0]:
            best_disk = (disk, problem.omega(s))
    report = best.report
    why = ", ".join(best.violated) or "none"
    lines = [
        f"infeasible specification for {spec.controller} over J_L in [{rng[0]:g}, {rng[1]:g}]: "
        f"no (omega_C, omega_Q) in omega_C_bounds = [{spec.omega_C_bounds[0]:g}, "
        f"{spec.omega_C_bounds[1]:g}], omega_Q_bounds = [{spec.omega_Q_bounds[0]:g}, "
        f"{spec.omega_Q_bounds[1]:g}] rad/s meets every constraint (best attempt breaks: {why})",
    ]
    if best_Ms[1] is not None:
        lines.append(
            f"best achievable worst-case Ms = {best_Ms[0]:.4g} (max_Ms = {spec.max_Ms:g}) "
            f"at omega_C = {best_Ms[1][0]:.4g}, omega_Q = {best_Ms[1][1]:.4g} rad/s"
        )
    if best_disk[1] is not None:
        lines.append(
            f"best achievable worst-case disk margin = {best_disk[0]:.4g} "
            f"(min_disk_margin = {spec.min_disk_margin:g}) at omega_C = "
            f"{best_disk[1][0]:.4g}, omega_Q = {best_disk[1][1]:.4g} rad/s"
        )
    w = report.worst
    lines.append(
        f"best attempt (omega_C = {best.controller.omega_C:.4g}, omega_Q = "
        f"{float(best.controller.omega_Q or 0):.4g}): verdict {report.verdict}, worst decay rate "
        f"{w['worst_decay_rate'].value:.4g} 1/s (min {spec.min_decay_rate:g}), worst damping "
        f"{w['worst_damping'].value:.4g} (min {spec.min_damping:g})"
    )
    lines.extend(_on_bounds(spec, best.controller.omega_C, best.controller.omega_Q))
    lines.extend(report.warnings)
    return "\n".join(lines)


def _on_bounds(spec: TuningSpec, omega_C: float, omega_Q: float | None) -> list[str]:
    """A sentence for each frequency of the best attempt that sits on a bound of the search
    (the limit may then be the bound, not the plant).

    >>> from srcdob.optimise.config import TuningSpec
    >>> _on_bounds(TuningSpec(omega_C_bounds=(31.4, 1257.0)), 31.4, 500.0)[0][:72]
    'the best attempt lies at omega_C = 31.4 rad/s, the lower bound of omega_'
    """
    lines = []
    for name, value in (("omega_C", omega_C), ("omega_Q", omega_Q)):
        if value is None:
            continue
        key = f"{name}_bounds"
        lo, hi = getattr(spec, key)
        for end, bound in (("lower", lo), ("upper", hi)):
            if math.isclose(value, bound, rel_tol=1e-6):
                origin = "derived from the sampling" if key in spec.derived else "set in [tuning]"
                lines.append(
                    f"the best attempt lies at {name} = {value:.4g} rad/s, the {end} bound of "
                    f"{key} ({origin}): the bound, not the plant, may be what limits it; "
                    f"widen tuning.{key} to search beyond it"
                )
    return lines


def with_spec(spec: TuningSpec, **changes: Any) -> TuningSpec:
    """A copy of ``spec`` with some options changed (validated)."""
    return replace(spec, **changes)
