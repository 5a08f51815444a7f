"""Stages 3 and 4: the frequency analysis (Figs. 4, 8–10, compliances, margins, robustness
against J_L) and the time responses (Figs. 11–14) of the compared controllers on the true plant.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from srcdob.controllers import Controller, make_controller, paper_controllers
from srcdob.errors import InputError
from srcdob.paper import PAPER_TRUE_J_L_FACTOR
from srcdob.params import Implementation, Study, TwoInertiaParams
from srcdob.pipeline._common import check_study, frozen
from srcdob.validate import choice, integer, positive

if TYPE_CHECKING:
    from srcdob.analysis import BodeSet, PlantSummary
    from srcdob.margins import Margins
    from srcdob.optimise.robustness import RobustnessReport
    from srcdob.simulate import Scenario, SimulationResult

__all__ = [
    "Analysis",
    "Simulation",
    "analyse_study",
    "comparison_controllers",
    "simulate_study",
    "study_controllers",
    "true_plant",
    "true_plant_rule",
]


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
                symbol = {"omega_C": "ω_C", "omega_Q": "ω_Q"}[key]
                notes.append(
                    f"{name}: the paper's {symbol} = {wanted:.4g} rad/s is above what a "
                    f"{1 / ts:.4g} Hz drive permits; used {cap:.4g} rad/s, the upper end of "
                    f"the {symbol} search range at this sample rate"
                )
            values.append(min(wanted, cap))
        chosen[name] = (values[0], values[1])
    ctrls = comparison_controllers(
        study.plant, chosen["src+srcdob"], chosen["pid+dob"], b_mn_zero=b_mn_zero
    )
    return ctrls, tuple(notes)


def _true_J_L(study: Study, J_L_factor: float | None) -> tuple[float, str]:
    if J_L_factor is not None:
        factor = positive("true_JL_factor", J_L_factor, reason="must be a finite number > 0")
        return float(factor) * study.plant.J_L, "given"
    J_Ln = study.plant.J_L
    lo, hi = study.range_of("J_L")
    paper = PAPER_TRUE_J_L_FACTOR * J_Ln
    if lo * (1 - 1e-12) <= paper <= hi * (1 + 1e-12):
        return paper, "paper"
    if lo == hi:
        return lo, "nominal" if lo == J_Ln else "farthest"
    # the range's own value (J_L quoted as given), the upper end on a tie
    return (lo if abs(math.log(lo / J_Ln)) > abs(math.log(hi / J_Ln)) else hi), "farthest"


def true_plant_rule(study: Study, J_L_factor: float | None = None) -> tuple[float, str]:
    """The true plant of analysis and simulation as ``(J_L, rule)``, ``J_L`` in kg·m².

    ``J_L_factor`` given: ``J_L = J_L_factor · J_Ln``, rule ``"given"``. Otherwise the true
    plant lies inside the study's J_L range:

    * ``"paper"``: ``J_L = 2 J_Ln``, the paper's true plant, when the range contains it (the
      paper's knee: [0.05, 0.3] ∋ 0.2);
    * ``"farthest"``: else the end of the range farthest from ``J_Ln`` in ratio, the largest
      load-inertia error the study admits (as the paper's 2 J_Ln is a large error; the upper
      end on a tie);
    * ``"nominal"``: the study gives no J_L range (a single point, the nominal): ``J_L = J_Ln``.

    The other plant parameters keep their nominal values.

    >>> from srcdob.params import default_study
    >>> true_plant_rule(default_study())
    (0.2, 'paper')
    """
    return _true_J_L(study, J_L_factor)


def true_plant(study: Study, J_L_factor: float | None = None) -> TwoInertiaParams:
    """The study's nominal plant with ``J_L`` scaled by ``J_L_factor``, or, without one, with
    the ``J_L`` :func:`true_plant_rule` chooses inside the study's range."""
    J_L, _ = _true_J_L(study, J_L_factor)
    return study.plant.with_values(J_L=J_L)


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
    # how the true plant was chosen (:func:`true_plant_rule`)
    true_plant_rule: str = "paper"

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
                    "J_L_factor": self.true_JL_factor,
                    "rule": self.true_plant_rule,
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
    true_JL_factor: float | None = None,
    sweep_points: int = 13,
    notes: Sequence[str] = (),
    label: str = "paper",
) -> Analysis:
    """Bode data, margins and robustness against J_L of ``controllers`` (default: the paper's
    SRC+SRCDOB and PID+DOB as :func:`study_controllers` fits them to the study) on the true
    plant ``J_L = true_JL_factor · J_Ln`` (default: :func:`true_plant_rule`). ``controllers``
    must hold ``"src+srcdob"`` (Fig. 8). ``notes`` (with the defaults' own) are kept with the
    result, and ``label`` (``"paper"``, ``"tuned"`` or ``"given"``) says whose gains they are."""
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

    spec = check_study(study)
    ctrls, notes = _controllers(study, controllers, notes)
    if "src+srcdob" not in ctrls:
        raise InputError("controllers", sorted(ctrls), "must include src+srcdob (Fig. 8)")
    integer("sweep_points", sweep_points, minimum=2, reason="must be an integer >= 2")
    impl = study.implementation
    _, rule = true_plant_rule(study, true_JL_factor)
    true = true_plant(study, true_JL_factor)
    factor = true.J_L / study.plant.J_L
    psrc = psrc_bode(ctrls["src+srcdob"], true, impl)
    bode = (
        plant_bode(study.plant, impl, true),
        psrc,
        psrc_times_s2(psrc),
        *sensitivities(ctrls, true, impl),
        *compliances(ctrls, true, impl),
    )
    loop_margins = {
        name: frozen({"digital": margins(c, true, impl), "continuous": margins(c, true, None)})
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
        true_JL_factor=float(factor),
        controllers=frozen(ctrls),
        nominal_summary=plant_summary(study.plant, "nominal"),
        true_summary=plant_summary(true, f"true (J_L = {true.J_L:.6g} kg·m², {factor:.4g} J_Ln)"),
        bode=bode,
        margins=frozen(loop_margins),
        robustness=frozen(reports),
        limits=frozen(limits),
        notes=notes,
        label=choice("label", label, ("paper", "tuned", "given")),
        true_plant_rule=rule,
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
    # how the true plant was chosen (:func:`true_plant_rule`)
    true_plant_rule: str = "paper"

    def summary(self) -> dict[str, Any]:
        """The JSON-ready summary (``simulation.json``)."""
        from srcdob.controllers import controller_gains

        return {
            "study": self.study.name,
            "true_plant": self.true_plant.as_dict(),
            "true_plant_rule": self.true_plant_rule,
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
    true_JL_factor: float | None = None,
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

    check_study(study)
    impl = implementation if implementation is not None else study.implementation
    ctrls, notes = _controllers(study, controllers, notes)
    _, rule = true_plant_rule(study, true_JL_factor)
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
    return Simulation(study, impl, true, frozen(ctrls), tuple(runs), unstable, notes, rule)
