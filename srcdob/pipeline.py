"""The whole job on a study, as library functions that return immutable result objects.

Read top to bottom, this module is what ``srcdob run`` does:

1. :func:`verify_study` — every identity of the derivation checked exactly, and the errata of
   the paper (:mod:`srcdob.symbolic`);
2. :func:`derive_study` — the derived expressions with the study's numbers (reusing the checks
   of step 1 instead of running them again);
3. :func:`analyse_study` — Bode plots of Figs. 4 and 8–10, compliances, margins of the paper's
   controllers on the true plant, and robustness against J_L over the study's range;
4. :func:`simulate_study` — the disturbance steps and tracking of Figs. 11–14;
5. :func:`tune_study` — ω_C and ω_Q tuned over the range and over a schedule of J_L bins, the
   paper's points and the baseline evaluated under the same constraints: the gain table;
6. :func:`certify_table` — LMI certificates of every row of a gain table (or
   :func:`certify_design` for one design).

:func:`run_study` chains them. Every function takes a :class:`srcdob.params.Study`; the loop
analysed is the study's digital implementation unless the continuous loop is asked for by name.
Writing files is the business of :mod:`srcdob.reports.outputs`; the command line
(:mod:`srcdob.commands`) only parses arguments, calls one of these and hands the result to a
writer. Heavy packages (casadi, cvxpy) are imported by the functions that need them, so that
``srcdob verify`` stays light.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from srcdob.controllers import Controller, make_controller, paper_controllers
from srcdob.errors import CheckFailed, InputError
from srcdob.paper import PAPER_SETTINGS, PAPER_TRUE_J_L_FACTOR
from srcdob.params import LOOPS, Implementation, Loop, Study, TwoInertiaParams
from srcdob.validate import choice, integer, positive

if TYPE_CHECKING:
    from srcdob.analysis import BodeSet, PlantSummary
    from srcdob.margins import Margins
    from srcdob.optimise.certify import Certificate
    from srcdob.optimise.config import TuningSpec
    from srcdob.optimise.robustness import RobustnessReport
    from srcdob.optimise.sweep import SweepPlan, SweepTask
    from srcdob.optimise.tables import GainRow, GainTable
    from srcdob.optimise.tune import Evaluation, TuningResult
    from srcdob.simulate import Scenario, SimulationResult
    from srcdob.symbolic.artifacts import Derivation
    from srcdob.symbolic.checks import Check
    from srcdob.symbolic.errata import Erratum

__all__ = [
    "STAGES",
    "Analysis",
    "CertificateSet",
    "Simulation",
    "StudyResults",
    "Sweep",
    "Tuning",
    "Verification",
    "analyse_study",
    "certify_design",
    "certify_table",
    "check_table",
    "comparison_controllers",
    "derive_study",
    "run_study",
    "simulate_study",
    "study_controllers",
    "study_of_table",
    "sweep_study",
    "true_plant",
    "tune_study",
    "tuning_spec",
    "verify_study",
]

# the order in which certificates are listed
CERTIFIED_LOOPS: tuple[Loop, ...] = ("continuous", "digital")


class FrozenMapping(Mapping[str, Any]):
    """A read-only mapping of a result object; unlike ``types.MappingProxyType`` it pickles,
    so that results can come back from worker processes (a robot's joints run in parallel).

    >>> m = FrozenMapping({"a": 1})
    >>> m["a"], dict(m) == {"a": 1}, m == {"a": 1}
    (1, True, True)
    """

    __slots__ = ("_data",)

    def __init__(self, data: Mapping[str, Any]) -> None:
        self._data = dict(data)

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        return f"FrozenMapping({self._data!r})"


def _frozen(mapping: Mapping[str, Any]) -> Mapping[str, Any]:
    return FrozenMapping(mapping)


# ---------------------------------------------------------------------------------------------
# 1. verification and 2. derivation (exact, sympy)


@dataclass(frozen=True)
class Verification:
    """The exact checks of the derivation and the errata of the paper."""

    checks: tuple[Check, ...]
    errata: tuple[Erratum, ...]

    @property
    def holds(self) -> bool:
        """Whether every check holds (``srcdob verify`` exits 1 otherwise)."""
        return all(c.holds for c in self.checks)

    def as_dict(self) -> dict[str, Any]:
        return {
            "checks": [c.as_dict() for c in self.checks],
            "errata": [e.as_dict() for e in self.errata],
        }


def verify_study(study: Study) -> Verification:
    """Every identity checked by polynomial arithmetic, and the errata. The identities are
    symbolic: the study only has to be valid."""
    from srcdob.symbolic.checks import run_checks
    from srcdob.symbolic.errata import errata

    _check_study(study)
    return Verification(tuple(run_checks()), tuple(errata()))


def derive_study(study: Study, verification: Verification | None = None) -> Derivation:
    """The derived expressions, the checks and errata, and the study's numbers (resonance,
    anti-resonance, α…δ). ``verification`` reuses the checks of :func:`verify_study`."""
    from srcdob.symbolic.artifacts import derivation

    _check_study(study)
    if verification is None:
        return derivation(study.plant.as_dict())
    return derivation(study.plant.as_dict(), checks=verification.checks, errata=verification.errata)


# ---------------------------------------------------------------------------------------------
# 3. frequency analysis


def comparison_controllers(
    nominal: TwoInertiaParams,
    src_omega: tuple[float, float] | None = None,
    pid_omega: tuple[float, float] | None = None,
    *,
    b_mn_zero: bool = True,
) -> dict[str, Controller]:
    """The two controllers the paper compares, ``{"src+srcdob": …, "pid+dob": …}``: the paper's
    settings (:mod:`srcdob.paper`) unless ``(ω_C, ω_Q)`` pairs are given."""
    paper = paper_controllers(nominal)
    picks = {"src+srcdob": src_omega, "pid+dob": pid_omega}
    out: dict[str, Controller] = {}
    for name, omega in picks.items():
        base = paper[name]
        wC, wQ = omega if omega is not None else (base.omega_C, base.omega_Q)
        out[name] = make_controller(
            name, nominal, wC, wQ, b_mn_zero=b_mn_zero if name == "src+srcdob" else True
        )
    return out


def study_controllers(
    study: Study,
    src_omega: tuple[float | None, float | None] = (None, None),
    pid_omega: tuple[float | None, float | None] = (None, None),
    *,
    b_mn_zero: bool = True,
) -> tuple[dict[str, Controller], tuple[str, ...]]:
    """The two controllers that analysis and simulation compare on ``study``, and a note for
    every gain that differs from what was asked.

    A given ``(ω_C, ω_Q)`` value is used as it is. One not given is the paper's, capped at the
    upper search bound the study's sampling permits (:func:`optimise.config.sampling_defaults`:
    ``ω_C ≤ min(2π·200 Hz, f_s/50·2π)``, ``ω_Q ≤ min(2π·1500 Hz, 0.15·2π f_s)``): the paper's
    gains are for a 10 kHz drive, and its ``ω_Q = 600·2π`` lies above the Nyquist frequency of a
    1 kHz one. At 10 kHz and faster nothing is capped.

    >>> from srcdob.params import default_study
    >>> study_controllers(default_study())[1]
    ()
    """
    from srcdob.optimise.config import sampling_defaults

    ts = study.implementation.sample_time
    caps = sampling_defaults(ts)
    cap_C, cap_Q = caps["omega_C_bounds"][1], caps["omega_Q_bounds"][1]
    paper = paper_controllers(study.plant)
    chosen: dict[str, tuple[float, float]] = {}
    notes: list[str] = []
    for name, given in (("src+srcdob", src_omega), ("pid+dob", pid_omega)):
        values = []
        for key, value, cap in zip(("omega_C", "omega_Q"), given, (cap_C, cap_Q), strict=True):
            if value is not None:
                values.append(float(value))
                continue
            wanted = float(getattr(paper[name], key) or 0.0)
            if wanted > cap:
                notes.append(
                    f"{name}: the paper's {key} = {wanted:.6g} rad/s is above what a "
                    f"{1 / ts:g} Hz drive permits; used {cap:.6g} rad/s, the upper "
                    f"{key}_bounds of optimise.config.sampling_defaults"
                )
            values.append(min(wanted, cap))
        chosen[name] = (values[0], values[1])
    ctrls = comparison_controllers(
        study.plant, chosen["src+srcdob"], chosen["pid+dob"], b_mn_zero=b_mn_zero
    )
    return ctrls, tuple(notes)


def true_plant(study: Study, J_L_factor: float = PAPER_TRUE_J_L_FACTOR) -> TwoInertiaParams:
    """The study's nominal plant with ``J_L`` scaled by ``J_L_factor`` (the paper: 2)."""
    factor = positive("true_JL_factor", J_L_factor, reason="must be a finite number > 0")
    return study.plant.with_values(J_L=factor * study.plant.J_L)


@dataclass(frozen=True)
class Analysis:
    """Frequency analysis of a study (``srcdob analyse``).

    ``bode``: the Bode data sets (Figs. 4, 8, 8·s², 9, 10 and the compliances), digital and
    continuous curves; ``margins[name][loop]``: the margins of each controller on the true plant,
    ``loop`` in ``"digital"``, ``"continuous"``; ``robustness[name]``: the digital loop's
    robustness over the study's J_L range (``sweep_points`` samples, worst cases refined);
    ``limits``: the ``[tuning]`` limits the sweep is drawn against.
    """

    study: Study
    true_plant: TwoInertiaParams
    true_JL_factor: float
    controllers: Mapping[str, Controller]
    nominal_summary: PlantSummary
    true_summary: PlantSummary
    bode: tuple[BodeSet, ...]
    margins: Mapping[str, Mapping[str, Margins]]
    robustness: Mapping[str, RobustnessReport]
    limits: Mapping[str, float]
    notes: tuple[str, ...] = ()
    # whose gains the controllers have: "paper" (fitted to the study's sampling), "tuned"
    # (srcdob run where the paper's are unstable) or "given" (the command line's)
    label: str = "paper"

    @property
    def unstable(self) -> tuple[str, ...]:
        """The controllers whose digital loop on the true plant is unstable: their margins and
        sensitivities mean nothing (``srcdob analyse`` exits 1)."""
        return tuple(name for name, m in self.margins.items() if not m["digital"].stable)

    def summary(self) -> dict[str, Any]:
        """The JSON-ready summary (``summary.json``)."""
        from srcdob.controllers import controller_gains

        return (
            {
                "study": self.study.name,
                "robustness_vs_J_L": {
                    name: {
                        "verdict": report.verdict,
                        "warnings": list(report.warnings),
                        "worst": {
                            k: {"value": w.value, "J_L": w.J_L} for k, w in report.worst.items()
                        },
                    }
                    for name, report in self.robustness.items()
                },
                "plant": self.nominal_summary.as_dict(),
                "true_plant": {
                    "parameters": self.true_plant.as_dict(),
                    **self.true_summary.as_dict(),
                },
                "implementation": self.study.implementation.as_dict(),
                "controllers": {name: controller_gains(c) for name, c in self.controllers.items()},
                "margins": {
                    name: {loop: m.as_dict() for loop, m in per_loop.items()}
                    for name, per_loop in self.margins.items()
                },
                "figures": [data.key for data in self.bode],
            }
            | ({"notes": list(self.notes)} if self.notes else {})
            | ({"unstable": list(self.unstable)} if self.unstable else {})
            | ({"label": self.label} if self.label != "paper" else {})
        )


def analyse_study(
    study: Study,
    controllers: Mapping[str, Controller] | None = None,
    *,
    true_JL_factor: float = PAPER_TRUE_J_L_FACTOR,
    sweep_points: int = 13,
    notes: Sequence[str] = (),
    label: str = "paper",
) -> Analysis:
    """Bode data, margins and robustness against J_L of ``controllers`` (default: the paper's
    SRC+SRCDOB and PID+DOB as :func:`study_controllers` fits them to the study) on the true
    plant ``J_L = true_JL_factor · J_Ln``. ``controllers`` must hold ``"src+srcdob"``
    (Fig. 8). ``notes`` (with the defaults' own) are kept with the result, and ``label``
    (``"paper"``, ``"tuned"`` or ``"given"``) says whose gains they are."""
    from srcdob.analysis import (
        compliances,
        plant_bode,
        plant_summary,
        psrc_bode,
        psrc_times_s2,
        sensitivities,
    )
    from srcdob.margins import margins
    from srcdob.optimise.robustness import robustness

    spec = _check_study(study)
    ctrls, notes = _controllers(study, controllers, notes)
    if "src+srcdob" not in ctrls:
        raise InputError("controllers", sorted(ctrls), "must include src+srcdob (Fig. 8)")
    integer("sweep_points", sweep_points, minimum=2, reason="must be an integer >= 2")
    impl = study.implementation
    true = true_plant(study, true_JL_factor)
    psrc = psrc_bode(ctrls["src+srcdob"], true, impl)
    bode = (
        plant_bode(study.plant, impl, true),
        psrc,
        psrc_times_s2(psrc),
        *sensitivities(ctrls, true, impl),
        *compliances(ctrls, true, impl),
    )
    loop_margins = {
        name: _frozen({"digital": margins(c, true, impl), "continuous": margins(c, true, None)})
        for name, c in ctrls.items()
    }
    reports = {name: robustness(c, study, impl, points=sweep_points) for name, c in ctrls.items()}
    limits = {
        "Ms": spec.max_Ms,
        "disk_margin": spec.min_disk_margin,
        "gain_margin_dB": spec.min_gain_margin_dB,
        "phase_margin_deg": spec.min_phase_margin_deg,
        "decay_rate": spec.min_decay_rate,
        "damping": spec.min_damping,
    }
    return Analysis(
        study=study,
        true_plant=true,
        true_JL_factor=float(true_JL_factor),
        controllers=_frozen(ctrls),
        nominal_summary=plant_summary(study.plant, "nominal"),
        true_summary=plant_summary(true, f"true (J_L = {true_JL_factor:g} J_Ln)"),
        bode=bode,
        margins=_frozen(loop_margins),
        robustness=_frozen(reports),
        limits=_frozen(limits),
        notes=notes,
        label=choice("label", label, ("paper", "tuned", "given")),
    )


def _controllers(
    study: Study, controllers: Mapping[str, Controller] | None, notes: Sequence[str]
) -> tuple[dict[str, Controller], tuple[str, ...]]:
    if controllers is not None:
        return dict(controllers), tuple(notes)
    ctrls, own = study_controllers(study)
    return ctrls, (*notes, *own)


# ---------------------------------------------------------------------------------------------
# 4. simulation


@dataclass(frozen=True)
class Simulation:
    """Time responses of a study (``srcdob simulate``): per scenario, one result per controller
    (and per ideal continuous loop with ``with_continuous``). ``unstable``: the controllers whose
    closed loop on the true plant is unstable (by eigenvalues)."""

    study: Study
    implementation: Implementation
    true_plant: TwoInertiaParams
    controllers: Mapping[str, Controller]
    runs: tuple[tuple[Scenario, tuple[SimulationResult, ...]], ...]
    unstable: tuple[str, ...]
    notes: tuple[str, ...] = ()

    def summary(self) -> dict[str, Any]:
        """The JSON-ready summary (``simulation.json``)."""
        from srcdob.controllers import controller_gains

        return {
            "study": self.study.name,
            "true_plant": self.true_plant.as_dict(),
            "implementation": self.implementation.as_dict(),
            "controllers": {name: controller_gains(c) for name, c in self.controllers.items()},
            "runs": [
                {**res.summary(), "description": scenario.description}
                for scenario, results in self.runs
                for res in results
            ],
        } | ({"notes": list(self.notes)} if self.notes else {})


def simulate_study(
    study: Study,
    controllers: Mapping[str, Controller] | None = None,
    *,
    scenarios: Sequence[Scenario] | None = None,
    true_JL_factor: float = PAPER_TRUE_J_L_FACTOR,
    implementation: Implementation | None = None,
    with_continuous: bool = False,
    on_warning: Callable[[str], None] | None = None,
    notes: Sequence[str] = (),
) -> Simulation:
    """The digital ``controllers`` (default: the paper's pair, :func:`study_controllers`) on
    the true plant through ``scenarios`` (default: the built-in motor step, load step and
    knee cycle). ``implementation`` overrides the study's (e.g. a torque limit for this run).
    ``on_warning`` hears, before the runs, of every controller whose loop is unstable (a run
    that then overflows raises :class:`srcdob.errors.CheckFailed`)."""
    from srcdob.loops import closed_loop
    from srcdob.simulate import SCENARIO_NAMES, builtin_scenario, simulate, simulate_continuous

    _check_study(study)
    impl = implementation if implementation is not None else study.implementation
    ctrls, notes = _controllers(study, controllers, notes)
    true = true_plant(study, true_JL_factor)
    chosen = (
        tuple(scenarios)
        if scenarios is not None
        else tuple(builtin_scenario(name, impl.sample_time) for name in SCENARIO_NAMES)
    )
    unstable = tuple(name for name, c in ctrls.items() if not closed_loop(c, true, impl).is_stable)
    for name in unstable:
        if on_warning is not None:
            on_warning(f"{name} is unstable on the true plant (closed-loop eigenvalues)")
    runs = []
    for scenario in chosen:
        results: list[SimulationResult] = []
        for name, ctrl in ctrls.items():
            results.append(simulate(ctrl, true, impl, scenario, label=name))
            if with_continuous:
                results.append(simulate_continuous(ctrl, true, scenario))
        runs.append((scenario, tuple(results)))
    return Simulation(study, impl, true, _frozen(ctrls), tuple(runs), unstable, notes)


# ---------------------------------------------------------------------------------------------
# 5. tuning: the gain table


def tuning_spec(study: Study, controller: str | None = None) -> TuningSpec:
    """The study's ``[tuning]`` settings (``controller`` overrides ``[tuning].controller``)."""
    from srcdob.optimise.config import TuningSpec

    return TuningSpec.from_study(study, controller)


@dataclass(frozen=True)
class Tuning:
    """The tuned designs of a study (``srcdob tune``).

    ``table``: the gain table (robust row, then the schedule bins); ``results``: the tuner's
    result per row; ``comparison``: the tuned robust design beside the paper's hand-picked
    points and the baseline controller tuned under the same constraints (JSON-ready entries).
    """

    study: Study
    spec: TuningSpec
    table: GainTable
    results: tuple[TuningResult, ...]
    comparison: tuple[Mapping[str, Any], ...]
    # the interpolating schedule (optimise.schedule.ScheduledDesign), None without a schedule
    scheduled: Any = None


def _evaluation_summary(ev: Evaluation) -> dict[str, Any]:
    return {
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


def _tuned_entry(label: str, controller: str, result: TuningResult) -> dict[str, Any]:
    return {
        "label": label,
        "controller": controller,
        **_evaluation_summary(result.evaluation),
        "binding": result.binding,
        "binding_J_L": result.binding_J_L,
    }


def _paper_entries(study: Study, spec: TuningSpec, controller: str) -> list[dict[str, Any]]:
    from srcdob.optimise.tune import evaluate

    entries = []
    for setting in PAPER_SETTINGS:
        if setting.controller != controller:
            continue
        ctrl = make_controller(
            controller, study.plant, setting.omega_C, setting.omega_Q, b_mn_zero=spec.b_mn_zero
        )
        entries.append(
            {
                "label": setting.label,
                "controller": controller,
                **_evaluation_summary(evaluate(ctrl, study, spec)),
            }
        )
    return entries


def _gain_row(result: TuningResult, study: Study) -> GainRow:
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
    if spec.objective == "disturbance":
        return (
            f"{spec.objective}: worst case over the J_L samples of T_s·Σ_(k<N) θ_L[k]² after a "
            f"unit step of d_L plus {weight:.6g} × the same for d_M (N = horizon/T_s, horizon = "
            f"{spec.horizon:g} s; digital loop, exact closed-loop simulation)"
        )
    return f"{spec.objective} (optimise/config.py TuningSpec); row objective values in those units"


def tune_study(
    study: Study,
    spec: TuningSpec | None = None,
    *,
    schedule: bool = True,
    progress: Callable[[str], None] | None = None,
) -> Tuning:
    """Tune the robust design for the study's whole J_L range and (``schedule``) one design per
    geometric J_L bin; evaluate the paper's points and tune the baseline (PID+DOB for
    SRC+SRCDOB and vice versa) under the same constraints. ``spec`` defaults to the study's
    ``[tuning]``. An infeasible specification raises :class:`srcdob.errors.CheckFailed` with
    the best achievable values; an infeasible baseline is recorded in the comparison."""
    from srcdob.optimise.config import TuningSpec, geometric_bins
    from srcdob.optimise.tables import GainTable
    from srcdob.optimise.tune import Progress, tune_range

    checked = _check_study(study)
    spec = spec if spec is not None else checked
    if "J_L" not in study.uncertainty:
        raise InputError("uncertainty.J_L", None, "a J_L range is required for tuning")
    rng = study.range_of("J_L")
    bins = geometric_bins(*rng, spec.bins) if schedule and rng[0] < rng[1] else []
    baseline = "pid+dob" if spec.controller == "src+srcdob" else "src+srcdob"
    step = progress
    if step is None:
        anchors = max(5, spec.bins + 1) if bins else 0  # the interpolating schedule's anchors
        step = Progress(spec.multistart * (2 + len(bins) + anchors), "srcdob tune").step
    results = [tune_range(study, spec, progress=step)]
    for lo, hi in bins:
        results.append(tune_range(study, spec, (lo, hi), math.sqrt(lo * hi), step))
    robust = results[0]
    comparison: list[dict[str, Any]] = [
        _tuned_entry(f"tuned {spec.controller} (robust, whole range)", spec.controller, robust)
    ]
    comparison += _paper_entries(study, spec, spec.controller)
    base_spec = TuningSpec.from_study(study, baseline)
    try:
        base = tune_range(study, base_spec, progress=step)
        comparison.append(_tuned_entry(f"tuned {baseline} (same constraints)", baseline, base))
    except CheckFailed as err:  # the baseline may be infeasible where the tuned design is not
        comparison.append(
            {
                "label": f"tuned {baseline}",
                "controller": baseline,
                "infeasible": str(err).splitlines()[0],
            }
        )
    comparison += _paper_entries(study, base_spec, baseline)
    scheduled: Any = None
    extra: dict[str, Any] = {}
    if bins:
        from srcdob.optimise.schedule import neighbour_jumps, tune_schedule

        try:
            scheduled = tune_schedule(study, spec, progress=step)
            extra["scheduled"] = scheduled.as_dict()
        except CheckFailed as err:
            extra["scheduled"] = {"infeasible": str(err).splitlines()[0]}
        extra["schedule_jumps"] = neighbour_jumps(
            [
                (r.J_L_range, r.evaluation.controller.omega_C,
                 float(r.evaluation.controller.omega_Q or 0.0))
                for r in results[1:]
            ]
        )  # fmt: skip
    meta = {
        "study": study.name,
        "tuning": spec.as_dict(),
        "objective": _objective_text(spec, study),
        "rows": ["robust design for the whole range"]
        + [f"schedule bin {i + 1}" for i in range(len(bins))],
        "active_constraints": [[list(a) for a in r.active] for r in results],
        "comparison": comparison,
        "warnings": list(study.warnings) + list(robust.evaluation.report.warnings),
        **extra,
    }
    table = GainTable(
        study.plant,
        study.uncertainty,
        study.implementation,
        spec.controller,
        tuple(_gain_row(r, study) for r in results),
        meta,
    )
    return Tuning(
        study, spec, table, tuple(results), tuple(_frozen(c) for c in comparison), scheduled
    )


# ---------------------------------------------------------------------------------------------
# 6. certificates


@dataclass(frozen=True)
class CertificateSet:
    """LMI certificates: ``(design label, certificate)`` pairs, one per design and loop."""

    study: Study
    certificates: tuple[tuple[str, Certificate], ...]

    @property
    def unstable(self) -> bool:
        """Whether a design is unstable at a sampled J_L (``srcdob certify`` exits 1)."""
        return any(not cert.grid_stable for _, cert in self.certificates)

    def as_dict(self) -> dict[str, Any]:
        return {
            "certificates": [
                {"design": label, **cert.as_dict()} for label, cert in self.certificates
            ]
        }


def _loops(loops: Loop | Sequence[Loop]) -> tuple[Loop, ...]:
    chosen = (loops,) if isinstance(loops, str) else tuple(loops)
    for loop in chosen:
        choice("loop", loop, LOOPS, reason="must be digital or continuous")
    return chosen


def _certify(
    study: Study,
    designs: Sequence[tuple[str, Controller, tuple[float, float]]],
    loops: Loop | Sequence[Loop],
    fast: bool,
) -> CertificateSet:
    from srcdob.optimise.certify import certify

    chosen = _loops(loops)
    out = []
    for label, ctrl, J_L_range in designs:
        for loop in chosen:
            cert = certify(
                ctrl, study, loop=loop, J_L_range=J_L_range, bisections=0 if fast else 10
            )
            out.append((label, cert))
    return CertificateSet(study, tuple(out))


def certify_design(
    study: Study,
    ctrl: Controller | None = None,
    *,
    label: str | None = None,
    loops: Loop | Sequence[Loop] = CERTIFIED_LOOPS,
    J_L_range: tuple[float, float] | None = None,
    fast: bool = False,
) -> CertificateSet:
    """Certificates of one design (default: the paper's SRC+SRCDOB) over the study's J_L
    range, for the continuous and the digital loop (``loops``). ``fast`` proves stability
    without refining the certified decay rate."""
    _check_study(study)
    if ctrl is None:
        ctrl = paper_controllers(study.plant)["src+srcdob"]
        label = label or "paper src+srcdob (omega_C = 50π)"
    rng = J_L_range if J_L_range is not None else study.range_of("J_L")
    return _certify(study, [(label or ctrl.name, ctrl, rng)], loops, fast)


def study_of_table(table: GainTable, name: str) -> Study:
    """The study a gain table was tuned for: its nominal plant, uncertainty and implementation."""
    return Study(
        name=name,
        plant=table.plant,
        uncertainty=dict(table.uncertainty),
        implementation=table.implementation,
    )


def check_table(table: GainTable, *, rtol: float = 1e-6) -> list[str]:
    """What a gain table claims that its own contents do not support, one sentence per finding
    (empty when every row holds):

    * the stored difference-equation coefficients (what the firmware runs) must be those of the
      controller its ω_C, ω_Q and nominal values describe (relative ``1e-12`` of each block's
      largest coefficient);
    * the stored ``stable`` flag and every ``worst_*`` value must agree (``rtol``) with the
      row's own robustness evaluation over its J_L range, with the table's grid.
    """
    from srcdob.digital import difference_equations
    from srcdob.optimise.robustness import Box, robustness

    study = study_of_table(table, "gain table")
    points = int(table.meta.get("tuning", {}).get("grid_points", 9))
    problems = []
    for k, row in enumerate(table.rows):
        ctrl = table.controller_of(row)
        expected = difference_equations(ctrl, table.implementation)["blocks"]
        for name, stored in sorted(row.difference_equations.items()):
            want = expected.get(name)
            if want is None:
                problems.append(f"row {k}: block {name} is not part of this controller")
                continue
            for part, got in (("b", stored.b), ("a", stored.a)):
                ref = list(want[part])
                scale = max((abs(x) for x in ref), default=1.0) or 1.0
                if len(got) != len(ref) or any(
                    abs(g - r) > 1e-12 * scale for g, r in zip(got, ref, strict=False)
                ):
                    problems.append(
                        f"row {k}: block {name}.{part} = {list(got)} disagrees with ω_C = "
                        f"{row.omega_C:.6g}, ω_Q = {_fmt_number(row.omega_Q)} and the nominal "
                        f"plant (expected {ref})"
                    )
        box = Box.from_study(study, _pair(row.J_L_range))
        report = robustness(ctrl, box, table.implementation, points=points)
        if report.stable != row.stable:
            problems.append(
                f"row {k}: stable = {row.stable} is not what its eigenvalues say ({report.verdict})"
            )
        for key, value in report.worst_fields().items():
            stored_value = getattr(row, key)
            if not key.endswith("_J_L") and not _agrees(stored_value, value, rtol):
                problems.append(f"row {k}: {key} = {stored_value:.6g}, re-evaluated {value:.6g}")
    return problems


def _fmt_number(value: float | None) -> str:
    return "none" if value is None else f"{value:.6g}"


def _agrees(a: float, b: float, rtol: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= rtol * max(abs(a), abs(b), 1e-300)


def certify_table(
    table: GainTable,
    *,
    loops: Loop | Sequence[Loop] = CERTIFIED_LOOPS,
    fast: bool = False,
    name: str = "gain table",
) -> CertificateSet:
    """Certificates of every row of a gain table over the row's own J_L range, against the
    study the table was tuned for (:func:`study_of_table`), rebuilt from the table alone."""
    study = study_of_table(table, name)
    designs = [
        (f"row {k} ({table.controller})", table.controller_of(row), _pair(row.J_L_range))
        for k, row in enumerate(table.rows)
    ]
    return _certify(study, designs, loops, fast)


def _pair(values: Sequence[float]) -> tuple[float, float]:
    lo, hi = values
    return float(lo), float(hi)


# ---------------------------------------------------------------------------------------------
# the main job


# what the forkserver of a sweep's local workers imports once (warmed: every worker forks warm)
SWEEP_PRELOAD = ("srcdob.optimise.sweep_worker",)

STAGES = ("verify", "derive", "analyse", "simulate", "tune", "certify")


@dataclass(frozen=True)
class StudyResults:
    """What :func:`run_study` produced, stage by stage (``None`` for a stage skipped or failed);
    ``failures`` maps a stage to the message of its :class:`srcdob.errors.CheckFailed`."""

    study: Study
    verification: Verification | None = None
    derivation: Derivation | None = None
    analysis: Analysis | None = None
    simulation: Simulation | None = None
    tuning: Tuning | None = None
    certificates: CertificateSet | None = None
    failures: Mapping[str, str] = field(default_factory=lambda: _frozen({}))
    # the stages in the order they ran (tune runs first where the paper's gains are unstable)
    stages: tuple[str, ...] = ()

    @property
    def exit_code(self) -> int:
        """1 when a stage failed, a check did not hold, an analysed or simulated loop or a
        certified design is unstable, else 0."""
        checks = [
            *(self.verification.checks if self.verification is not None else ()),
            *(self.derivation.checks if self.derivation is not None else ()),
        ]
        unstable = (
            (self.certificates is not None and self.certificates.unstable)
            or bool(self.simulation is not None and self.simulation.unstable)
            or bool(self.analysis is not None and self.analysis.unstable)
        )
        return 1 if self.failures or unstable or not all(c.holds for c in checks) else 0


def run_study(
    study: Study,
    *,
    skip: Sequence[str] = (),
    started: Callable[[str], None] | None = None,
    finished: Callable[[str, Any], None] | None = None,
) -> StudyResults:
    """Every stage of :data:`STAGES` on the study, in order, except those in ``skip``.

    ``started(stage)`` is called before a stage runs and ``finished(stage, result)`` after it
    (the CLI writes and prints there); ``result`` is the stage's result object, the
    :class:`srcdob.errors.CheckFailed` it raised (a failed check or an infeasible
    specification: recorded, and the later stages still run), or ``None`` for certify when
    there is no gain table to certify (tune skipped or failed). Bad input
    (:class:`srcdob.errors.InputError`) stops at once: the tuning settings are checked before
    the first stage.
    """
    for name in skip:
        choice("skip", name, STAGES, reason="unknown stage; one of {choices}")
    spec = _check_study(study)  # bad [tuning] settings stop the run before anything is done
    done: dict[str, Any] = {}
    failures: dict[str, str] = {}

    order: list[str] = []

    def stage(name: str, compute: Callable[[], Any]) -> None:
        if name in skip:
            return
        order.append(name)
        if started is not None:
            started(name)
        try:
            result = compute()
        except CheckFailed as err:
            failures[name] = str(err)
            result = err
        else:
            done[name] = result
        if finished is not None:
            finished(name, result)

    def certify() -> CertificateSet | None:
        tuning: Tuning | None = done.get("tune")
        if tuning is None:
            return None
        return certify_table(tuning.table, fast=True, name=study.name)

    def compared() -> tuple[dict[str, Controller] | None, tuple[str, ...]]:
        tuning: Tuning | None = done.get("tune")
        return (None, ()) if paper_fits else tuned_controllers(study, tuning)

    stage("verify", lambda: verify_study(study))
    stage("derive", lambda: derive_study(study, done.get("verify")))
    # the paper's gains are for its 10 kHz knee: where they are unstable on this study, the
    # analysis and the simulations show the tuned designs instead, so tune runs first
    paper_fits = paper_gains_fit(study)
    if not paper_fits:
        stage("tune", lambda: tune_study(study, spec))

    def analyse() -> Analysis:
        ctrls, notes = compared()
        label = "paper" if paper_fits or done.get("tune") is None else "tuned"
        return analyse_study(study, ctrls, notes=notes, label=label)

    def simulate() -> Simulation:
        ctrls, notes = compared()
        return simulate_study(study, ctrls, notes=notes)

    stage("analyse", analyse)
    stage("simulate", simulate)
    if paper_fits:
        stage("tune", lambda: tune_study(study, spec))
    stage("certify", certify)
    return StudyResults(
        study=study,
        verification=done.get("verify"),
        derivation=done.get("derive"),
        analysis=done.get("analyse"),
        simulation=done.get("simulate"),
        tuning=done.get("tune"),
        certificates=done.get("certify"),
        failures=_frozen(failures),
        stages=tuple(order),
    )


def paper_gains_fit(study: Study) -> bool:
    """Whether the paper's two controllers (:func:`study_controllers`) are stable in their
    digital loop on the study's true plant (``J_L = 2 J_Ln``), as they are on the knee."""
    from srcdob.loops import closed_loop

    ctrls, _ = study_controllers(study)
    true = true_plant(study)
    return all(closed_loop(c, true, study.implementation).is_stable for c in ctrls.values())


def tuned_controllers(
    study: Study, tuning: Tuning | None
) -> tuple[dict[str, Controller], tuple[str, ...]]:
    """The tuned designs of ``tuning`` for analysis and simulation, one per compared controller:
    the robust row of the tuned controller and the other one tuned under the same constraints;
    where ``tuning`` has none (tune skipped, failed or infeasible), the paper's gains as
    :func:`study_controllers` fits them to the study. With notes saying which is which."""
    paper, paper_notes = study_controllers(study)
    ctrls: dict[str, Controller] = {}
    notes = ["the paper's gains are unstable on this study's true plant (J_L = 2 J_Ln)"]
    b_mn_zero = tuning.spec.b_mn_zero if tuning is not None else True
    for name in ("src+srcdob", "pid+dob"):
        entry = None
        if tuning is not None:
            entry = next(
                (
                    e
                    for e in tuning.comparison
                    if e.get("controller") == name
                    and str(e.get("label", "")).startswith("tuned")
                    and "omega_C" in e
                ),
                None,
            )
        if entry is None:
            ctrls[name] = paper[name]
            notes.append(f"{name}: no tuned design (tune skipped or infeasible); the paper's gains")
            notes += [n for n in paper_notes if n.startswith(f"{name}:")]
            continue
        wC, wQ = float(entry["omega_C"]), float(entry["omega_Q"])
        ctrls[name] = make_controller(
            name, study.plant, wC, wQ, b_mn_zero=b_mn_zero if name == "src+srcdob" else True
        )
        notes.append(
            f"{name}: analysed and simulated with {entry['label']}: omega_C = {wC:.6g}, "
            f"omega_Q = {wQ:.6g} rad/s"
        )
    return ctrls, tuple(notes)


def _check_study(study: object) -> TuningSpec:
    """A :class:`Study` whose every section is valid, ``[tuning]`` included (a stage that does
    not tune still rejects a malformed one; light: no casadi is imported); its tuning spec."""
    if not isinstance(study, Study):
        raise InputError("study", study, "must be a Study (srcdob.load_study)")
    return tuning_spec(study)


# ---------------------------------------------------------------------------------------------
# design sweeps (srcdob sweep)


@dataclass(frozen=True)
class Sweep:
    """A finished design sweep: the plan, one row per task in grid order (the task file's
    record with ``status`` ``"feasible"``, ``"infeasible"`` or ``"failed"``; a failed one has
    ``error`` instead of results), and how many tasks ran now and how many were resumed."""

    plan: SweepPlan
    rows: tuple[Mapping[str, Any], ...]
    ran: int
    resumed: int

    @property
    def failed(self) -> tuple[Mapping[str, Any], ...]:
        return tuple(r for r in self.rows if r["status"] == "failed")


def _journaled(path: Path, task: SweepTask, digest: str) -> dict[str, Any] | None:
    import json

    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("study_digest") != digest:
        return None
    if record.get("settings") != dict(task.settings) or record.get("id") != task.id:
        return None
    return record


def sweep_study(
    study: Study,
    grid: Sequence[str],
    *,
    tasks_dir: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: Callable[[bool], None] | None = None,
    planned: Callable[[SweepPlan, int], None] | None = None,
) -> Sweep:
    """Tune every task of the grid (:func:`srcdob.optimise.sweep.plan_sweep`; bad specs raise
    before any work) with :func:`srcdob.execution.run_tasks`. With ``tasks_dir``, each
    finished task's record is written there at once, atomically, as ``<task id>.json`` (the
    journal); ``resume`` skips the tasks whose file is there with the same settings and study.
    Failed tasks are not journaled (a resume runs them again). ``planned(plan, resumed)`` is
    called before the first task runs, ``progress(ok)`` after each one."""
    import json

    from srcdob.execution import run_tasks
    from srcdob.io import atomic_write_bytes, dumps_json
    from srcdob.optimise.sweep import plan_sweep, run_task, variant_of

    plan = plan_sweep(study, grid)
    folder = Path(tasks_dir) if tasks_dir is not None else None
    done: dict[str, dict[str, Any]] = {}
    if resume and folder is not None:
        for task in plan.tasks:
            record = _journaled(folder / f"{task.id}.json", task, plan.study_digest)
            if record is not None:
                done[task.id] = record
    if planned is not None:
        planned(plan, len(done))
    todo = [task for task in plan.tasks if task.id not in done]
    failures: dict[str, dict[str, Any]] = {}

    def finished(outcome: Any) -> None:
        task = by_id[outcome.key]
        if outcome.ok:
            record = dict(outcome.value) | {
                "status": "feasible" if outcome.value["feasible"] else "infeasible",
                "study_digest": plan.study_digest,
                "attempts": outcome.runs,
            }
            if folder is not None:
                atomic_write_bytes(folder / f"{task.id}.json", dumps_json(record).encode())
            done[task.id] = json.loads(dumps_json(record))  # as a resume would read it
        else:
            failures[task.id] = {
                "id": task.id,
                "settings": dict(task.settings),
                "status": "failed",
                "error": outcome.error,
                "attempts": outcome.runs,
            }
        if progress is not None:
            progress(outcome.ok)

    by_id = {task.id: task for task in plan.tasks}
    resumed = len(done)
    run_tasks(
        run_task,
        [(task.id, variant_of(task)) for task in todo],
        workers=workers,
        scheduler=scheduler,
        finished=finished,
        preload=SWEEP_PRELOAD,
    )
    rows = tuple(done.get(task.id) or failures[task.id] for task in plan.tasks)
    return Sweep(plan, rows, len(todo), resumed)
