"""Stage 5, tuning: the robust design and the schedule (the gain table), and the designs it is
compared with — the paper's hand-picked gains and the baseline controller tuned under the same
constraints."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from srcdob.controllers import Controller, make_controller
from srcdob.errors import CheckFailed, InputError
from srcdob.paper import PAPER_SETTINGS
from srcdob.params import Study
from srcdob.pipeline._common import check_study

if TYPE_CHECKING:
    from srcdob.optimise.config import TuningSpec
    from srcdob.optimise.pareto import ParetoFront
    from srcdob.optimise.rule import Reference
    from srcdob.optimise.schedule import ScheduledDesign
    from srcdob.optimise.tables import GainRow, GainTable
    from srcdob.optimise.tune import Evaluation, TuningResult
    from srcdob.progress import Progress

__all__ = ["ComparedDesign", "Comparison", "Tuning", "tune_study"]

Origin = Literal["tuned", "paper"]


@dataclass(frozen=True)
class ComparedDesign:
    """One design of the comparison: whose gains (``origin``: ``"tuned"`` by srcdob or the
    ``"paper"``'s hand-picked ones), the controller it is, and either its exact evaluation
    under the study's constraints (and, when tuned, the tuner's result) or the reason no
    design could be tuned (``infeasible``: the first line of the tuner's message)."""

    label: str
    controller: str
    origin: Origin
    evaluation: Evaluation | None = None
    result: TuningResult | None = None
    infeasible: str | None = None

    def __post_init__(self) -> None:
        if (self.evaluation is None) == (self.infeasible is None):
            raise ValueError("a compared design has an evaluation or is infeasible, not both")

    @property
    def design(self) -> Controller | None:
        """The controller (``None`` when infeasible)."""
        return self.evaluation.controller if self.evaluation is not None else None

    def as_dict(self) -> dict[str, Any]:
        """The JSON record of ``gains.json`` ``meta.comparison``."""
        if self.evaluation is None:
            return {
                "label": self.label,
                "controller": self.controller,
                "infeasible": self.infeasible,
            }
        ev = self.evaluation
        out: dict[str, Any] = {
            "label": self.label,
            "controller": self.controller,
            "omega_C": ev.controller.omega_C,
            "omega_Q": ev.controller.omega_Q,
            "objective": ev.objective,
            "disturbance": ev.disturbance,
            "disturbance_J_L": ev.disturbance_J_L,
            "steady_state_error": ev.steady_state_error,
            "verdict": ev.report.verdict,
            "violated": list(ev.violated),
            **ev.report.worst_fields(),
            "warnings": list(ev.report.warnings),
        }
        if ev.goals is not None:
            out["goals"] = ev.goals.as_dict()
        if ev.normalised:
            out["normalised"] = dict(ev.normalised)
        if self.result is not None:
            out |= {"binding": self.result.binding, "binding_J_L": self.result.binding_J_L}
        return out


@dataclass(frozen=True)
class Comparison:
    """The tuned robust design beside the paper's points and the baseline, in the order the
    tables list them: the tuned design, the paper's points of its controller, the baseline
    tuned under the same constraints, the paper's points of the baseline's controller."""

    designs: tuple[ComparedDesign, ...]

    def __iter__(self) -> Iterator[ComparedDesign]:
        return iter(self.designs)

    def __len__(self) -> int:
        return len(self.designs)

    def __getitem__(self, index: int) -> ComparedDesign:
        return self.designs[index]

    def tuned(self, controller: str) -> ComparedDesign | None:
        """The design srcdob tuned for ``controller`` (``None`` when it was not tuned)."""
        return next(
            (d for d in self.designs if d.origin == "tuned" and d.controller == controller), None
        )

    @property
    def robust(self) -> ComparedDesign:
        """The tuned robust design (the gain table's first row)."""
        return self.designs[0]

    @property
    def baseline(self) -> ComparedDesign:
        """The other controller tuned under the same constraints (possibly infeasible)."""
        found = next(
            (d for d in self.designs[1:] if d.origin == "tuned"), None
        )  # always present: tune_study adds it
        if found is None:
            raise LookupError("the comparison has no baseline")
        return found

    def paper(self, controller: str | None = None) -> tuple[ComparedDesign, ...]:
        """The paper's hand-picked points (of ``controller`` only, when given)."""
        return tuple(
            d
            for d in self.designs
            if d.origin == "paper" and (controller is None or d.controller == controller)
        )

    def as_dicts(self) -> list[dict[str, Any]]:
        return [d.as_dict() for d in self.designs]


@dataclass(frozen=True)
class Tuning:
    """The tuned designs of a study (``srcdob tune``).

    ``table``: the gain table (robust row, then the schedule bins); ``results``: the tuner's
    result per row; ``comparison``: the tuned robust design beside the paper's hand-picked
    points and the baseline controller tuned under the same constraints; ``scheduled``: the
    interpolating schedule, ``None`` without one, or the reason it could not be tuned
    (``schedule_failure``).
    """

    study: Study
    spec: TuningSpec
    table: GainTable
    results: tuple[TuningResult, ...]
    comparison: Comparison
    scheduled: ScheduledDesign | None = None
    schedule_failure: str | None = None
    # objective "goals": the reference design of the targets and the Pareto front
    reference: Reference | None = None
    pareto: ParetoFront | None = None

    @property
    def robust(self) -> TuningResult:
        """The tuner's result of the robust row (the whole J_L range)."""
        return self.results[0]


def _tuned(label: str, controller: str, result: TuningResult) -> ComparedDesign:
    return ComparedDesign(label, controller, "tuned", result.evaluation, result)


def _paper_designs(study: Study, spec: TuningSpec, controller: str) -> list[ComparedDesign]:
    from srcdob.optimise.tune import evaluate

    designs = []
    for setting in PAPER_SETTINGS:
        if setting.controller != controller:
            continue
        ctrl = make_controller(
            controller, study.plant, setting.omega_C, setting.omega_Q, b_mn_zero=spec.b_mn_zero
        )
        goals = spec.objective == "goals"
        designs.append(
            ComparedDesign(
                setting.label, controller, "paper", evaluate(ctrl, study, spec, goals=goals)
            )
        )
    return designs


def gain_row(result: TuningResult, study: Study) -> GainRow:
    """The gain-table row of a tuned design: gains, worst-case margins, what binds and the
    difference equations the firmware runs."""
    from srcdob.digital import difference_equations
    from srcdob.optimise.tables import DifferenceEquation, GainRow, gain_fields

    ev = result.evaluation
    blocks = difference_equations(ev.controller, study.implementation)["blocks"]
    return GainRow(
        J_L_range=result.J_L_range,
        **gain_fields(ev.controller, study.implementation.sample_time),
        stable=ev.report.stable,
        objective=ev.objective,
        **ev.report.worst_fields(),
        binding=result.binding,
        binding_J_L=result.binding_J_L,
        difference_equations={
            k: DifferenceEquation(b=tuple(v["b"]), a=tuple(v["a"])) for k, v in blocks.items()
        },
    )


def _objective_text(spec: TuningSpec, study: Study) -> str:
    weight = spec.effective_motor_weight(study.plant.n)
    if spec.objective == "goals":
        terms = ", ".join(
            f"{g} (target {spec.target(g):.4g}, weight {spec.weight(g):g})" for g in spec.goals
        )
        return (
            "goals: the largest of weight × value / target over the soft goals, each the worst "
            f"case over the J_L samples: {terms}; under the hard goals (margins, modes, "
            f"max_torque_noise = {spec.max_torque_noise:g} N·m, max_peak_torque = "
            f"{spec.max_peak_torque:g} N·m; digital loop)"
        )
    classical = (
        "; the classical rule, blind to the motor-side step, tracking and noise: objective = "
        '"goals" (the default) trades those off, README "Design goals"'
    )
    J = (
        f"T_s·Σ_(k<N) θ_L[k]² after a unit step of d_L plus {weight:.6g} × the same for d_M "
        f"(N = horizon/T_s, horizon = {spec.horizon:g} s; digital loop, exact closed-loop "
        "simulation)"
    )
    if spec.objective == "disturbance":
        return f"disturbance: worst case over the J_L samples of J = {J}{classical}"
    if spec.objective == "bandwidth":
        return (
            "bandwidth: the largest ½(ln ω_C + ln ω_Q) under the constraints; the objective "
            f"column is −½ ln(ω_C·ω_Q / (rad/s)²){classical}"
        )
    return (
        f"mix: (1 − w) ln J − w ½ ln(ω_C·ω_Q / (rad/s)²), w = mix_weight = {spec.mix_weight:g}, "
        f"J the worst case over the J_L samples of {J}{classical}"
    )


# a schedule bin's torque noise is held to this many times the robust design's (objective
# "goals"): a bin gains on its goals by raising the gains, and the ripple they make is felt
BIN_NOISE_FACTOR = 2.0


def _omegas(result: TuningResult) -> tuple[float, float]:
    ctrl = result.evaluation.controller
    return ctrl.omega_C, float(ctrl.omega_Q or 0.0)


def _tune_bin(
    study: Study,
    spec: TuningSpec,
    robust: TuningResult,
    J_L_range: tuple[float, float],
    step: Callable[[str], None] | None,
) -> tuple[TuningResult, str]:
    """One schedule bin, designed at its geometric centre. Objective ``"goals"``: kept near
    the robust design (``anchor``, within ``schedule_slack``) and with at most
    :data:`BIN_NOISE_FACTOR` times its torque noise; when that cap makes the bin infeasible,
    tuned without it and the note says so."""
    from srcdob.optimise.tune import tune_range

    lo, hi = J_L_range
    centre = math.sqrt(lo * hi)
    goals = robust.evaluation.goals
    if spec.objective != "goals" or goals is None:
        return tune_range(study, spec, J_L_range, centre, step), ""
    cap = BIN_NOISE_FACTOR * goals.torque_noise
    caps = [("torque_noise", cap)] if cap < spec.max_torque_noise else []
    anchor = _omegas(robust)
    try:
        return tune_range(
            study, spec, J_L_range, centre, step, caps=caps, anchor=anchor, starts=[anchor]
        ), ""
    except CheckFailed:
        if not caps:
            raise
    result = tune_range(study, spec, J_L_range, centre, step, anchor=anchor, starts=[anchor])
    noise = result.evaluation.goals.torque_noise if result.evaluation.goals else math.nan
    return result, (
        f"no design of J_L in [{lo:.4g}, {hi:.4g}] meets the hard goals with at most "
        f"{BIN_NOISE_FACTOR:g}× the robust design's torque noise ({cap:.3g} N·m RMS); "
        f"this bin's needs {noise:.3g} N·m RMS"
    )


def tune_study(
    study: Study,
    spec: TuningSpec | None = None,
    *,
    schedule: bool = True,
    progress: Progress | None = None,
) -> Tuning:
    """Tune the robust design for the study's whole J_L range and (``schedule``) one design per
    geometric J_L bin and the interpolating schedule; evaluate the paper's points and tune the
    baseline (PID+DOB for SRC+SRCDOB and vice versa) under the same constraints. ``spec``
    defaults to the study's ``[tuning]``; ``progress`` hears of every NLP solve (silent without
    it). An infeasible specification raises :class:`srcdob.errors.CheckFailed` with the best
    achievable values; an infeasible baseline is recorded in the comparison."""
    from srcdob.optimise.config import TuningSpec, geometric_bins
    from srcdob.optimise.tables import GainTable
    from srcdob.optimise.tune import tune_range
    from srcdob.progress import counted

    checked = check_study(study)
    spec = spec if spec is not None else checked
    if "J_L" not in study.uncertainty:
        raise InputError("uncertainty.J_L", None, "a J_L range is required for tuning")
    reference: Reference | None = None
    if spec.objective == "goals":
        from srcdob.optimise.rule import targets_and_reference

        spec, reference = targets_and_reference(study, spec)
    rng = study.range_of("J_L")
    bins = geometric_bins(*rng, spec.bins) if schedule and rng[0] < rng[1] else []
    baseline = "pid+dob" if spec.controller == "src+srcdob" else "src+srcdob"
    anchors = max(5, spec.bins + 1) if bins else 0  # the interpolating schedule's anchors
    front = spec.pareto_points if spec.objective == "goals" else 0
    step = counted(progress, spec.multistart * (2 + len(bins) + anchors) + 2 * front, "tune")
    results = [tune_range(study, spec, progress=step)]
    robust = results[0]
    bin_notes: list[str] = []
    for k, (lo, hi) in enumerate(bins):
        result, note = _tune_bin(study, spec, robust, (lo, hi), step)
        results.append(result)
        if note:
            bin_notes.append(f"schedule bin {k + 1}: {note}")
    designs = [_tuned(f"tuned {spec.controller} (robust, whole range)", spec.controller, robust)]
    designs += _paper_designs(study, spec, spec.controller)
    base_spec = TuningSpec.from_study(study, baseline)
    if spec.objective == "goals":  # the same targets: normalised goals that compare directly
        from dataclasses import replace

        notes = dict(base_spec.derived_notes) | {
            "goal_targets": f"those of the tuned {spec.controller}, so that both compare"
        }
        base_spec = replace(
            base_spec,
            goals=spec.goals,
            goal_targets=spec.goal_targets,
            goal_weights=spec.goal_weights,
            derived=tuple(dict.fromkeys((*base_spec.derived, "goal_targets"))),
            derived_notes=tuple(sorted(notes.items())),
        )
    try:
        base = tune_range(study, base_spec, progress=step)
        designs.append(_tuned(f"tuned {baseline} (same constraints)", baseline, base))
    except CheckFailed as err:  # the baseline may be infeasible where the tuned design is not
        designs.append(
            ComparedDesign(
                f"tuned {baseline}", baseline, "tuned", infeasible=str(err).splitlines()[0]
            )
        )
    designs += _paper_designs(study, base_spec, baseline)
    comparison = Comparison(tuple(designs))
    scheduled: ScheduledDesign | None = None
    schedule_failure: str | None = None
    extra: dict[str, Any] = {}
    if bins:
        from srcdob.optimise.schedule import neighbour_jumps, tune_schedule

        try:
            scheduled = tune_schedule(
                study,
                spec,
                progress=step,
                anchor=_omegas(robust) if spec.objective == "goals" else None,
            )
            extra["scheduled"] = scheduled.as_dict()
        except CheckFailed as err:
            schedule_failure = str(err).splitlines()[0]
            extra["scheduled"] = {"infeasible": schedule_failure}
        extra["schedule_jumps"] = neighbour_jumps(
            [
                (r.J_L_range, r.evaluation.controller.omega_C,
                 float(r.evaluation.controller.omega_Q or 0.0))
                for r in results[1:]
            ]
        )  # fmt: skip
    pareto: ParetoFront | None = None
    if spec.objective == "goals" and spec.pareto_points >= 2:
        from srcdob.optimise.pareto import pareto_front

        pareto = pareto_front(study, spec, progress=step)
        extra["pareto"] = {
            "x_goal": pareto.x_goal,
            "y_goal": pareto.y_goal,
            "points": [p.as_dict() for p in pareto.points],
        }
    if reference is not None:
        extra["reference"] = {
            "how": reference.how,
            "omega_C": reference.controller.omega_C,
            "omega_Q": reference.controller.omega_Q,
            "goals": reference.values.as_dict(),
        }
    meta = {
        "study": study.name,
        "tuning": spec.as_dict(),
        "objective": _objective_text(spec, study),
        "rows": ["robust design for the whole range"]
        + [f"schedule bin {i + 1}" for i in range(len(bins))],
        "active_constraints": [[list(a) for a in r.active] for r in results],
        "comparison": comparison.as_dicts(),
        "warnings": list(study.warnings) + list(robust.evaluation.report.warnings),
        **extra,
    }
    if bin_notes:
        meta["bin_notes"] = bin_notes
    table = GainTable(
        study.plant,
        study.uncertainty,
        study.implementation,
        spec.controller,
        tuple(gain_row(r, study) for r in results),
        meta,
    )
    return Tuning(
        study,
        spec,
        table,
        tuple(results),
        comparison,
        scheduled,
        schedule_failure,
        reference,
        pareto,
    )
