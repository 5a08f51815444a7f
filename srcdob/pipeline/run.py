"""The main job: every stage on a study, in order (:func:`run_study`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from srcdob.controllers import Controller, make_controller
from srcdob.errors import CheckFailed
from srcdob.params import Study
from srcdob.pipeline._common import check_study, frozen
from srcdob.pipeline.analyse import (
    Analysis,
    Simulation,
    analyse_study,
    simulate_study,
    study_controllers,
    true_plant,
)
from srcdob.pipeline.certify import CertificateSet, certify_table
from srcdob.pipeline.exact import Verification, derive_study, verify_study
from srcdob.pipeline.tune import Tuning, tune_study
from srcdob.validate import choice

if TYPE_CHECKING:
    from srcdob.analysis import BodeSet, PoleSweep
    from srcdob.margins import Margins
    from srcdob.progress import Progress
    from srcdob.symbolic.artifacts import Derivation

__all__ = [
    "BASELINE",
    "STAGES",
    "TUNED",
    "ComparedLoops",
    "StudyResults",
    "TunedResponses",
    "compare_tuned",
    "paper_gains_fit",
    "run_study",
    "tuned_controllers",
]

STAGES = ("verify", "derive", "analyse", "simulate", "tune", "certify", "compare")

# the label of the tuned robust design beside the compared controllers
TUNED = "tuned src+srcdob"
# the label of the baseline controller tuned under the same constraints
BASELINE = "tuned pid+dob"

# J_L samples of the closed-loop poles over the range
POLE_SAMPLES = 25


@dataclass(frozen=True)
class ComparedLoops:
    """The loop views of the compared designs on the true plant, digital loop broken at the
    motor torque: ``designs`` maps each design's key to ``(controller, whose)``, whose gains
    (``"tuned"``, ``"paper"``, ``"given"``); ``open_loop`` its ``L`` (Bode, Nyquist) and
    ``margins`` its margins; ``views`` ``T``, ``K S`` and the disk margin against frequency
    (:func:`srcdob.analysis.loop_views`); ``poles`` its closed-loop poles over the study's
    J_L range (:data:`POLE_SAMPLES` geometric samples)."""

    designs: Mapping[str, tuple[str, str]]
    open_loop: BodeSet
    margins: Mapping[str, Margins]
    views: tuple[BodeSet, ...]
    poles: Mapping[str, PoleSweep]


@dataclass(frozen=True)
class TunedResponses:
    """The tuned robust design beside the compared controllers, as the report shows it: its
    time responses on the true plant and the tuned PID+DOB baseline's (the built-in
    scenarios; ``None`` when there is no tuning, or when the analysed controllers already are
    the tuned designs) and the sensitivities (Figs. 9, 10) of the tuned designs and the
    analysed controllers (``None`` without an analysis)."""

    controller: Controller | None
    simulation: Simulation | None
    sensitivities: tuple[BodeSet, BodeSet] | None
    loops: ComparedLoops | None = None
    # the low-frequency slope (dB/decade over the lowest decade) of every sensitivity curve,
    # per set key and curve label: what the captions state (∝ s: 20, ∝ s²: 40)
    slopes: Mapping[str, Mapping[str, float]] | None = None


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
    tuned: TunedResponses | None = None
    failures: Mapping[str, str] = field(default_factory=lambda: frozen({}))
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


def compare_tuned(
    study: Study, tuning: Tuning | None, analysis: Analysis | None
) -> TunedResponses | None:
    """Stage ``compare``: the time responses of the tuned robust design and the tuned
    PID+DOB baseline, the sensitivities of both beside the analysed controllers and the loop
    views of the compared designs (:func:`compared_loops`); ``None`` with neither a tuning nor
    an analysis."""
    from srcdob.analysis import low_frequency_slopes, sensitivities

    if tuning is None and analysis is None:
        return None
    tuned = tuning.robust.evaluation.controller if tuning is not None else None
    # where the paper's gains are unstable the analysed designs are the tuned ones already
    again = (
        tuned is not None
        and analysis is not None
        and any(_same(tuned, c) for c in analysis.controllers.values())
    )
    apart = {TUNED: tuned} if tuned is not None and not again else {}
    if apart and tuning is not None:  # the tuned baseline beside it, on every goal view
        base = tuning.comparison.tuned("pid+dob")
        shown = [tuned, *(analysis.controllers.values() if analysis is not None else ())]
        if (
            base is not None
            and base.design is not None
            and not any(c is not None and _same(base.design, c) for c in shown)
        ):
            apart[BASELINE] = base.design
    simulation = simulate_study(study, apart) if apart else None
    sens = None
    loops = None
    slopes = None
    if analysis is not None:
        ctrls = {**apart, **analysis.controllers}
        sens = sensitivities(ctrls, analysis.true_plant, study.implementation)
        loops = compared_loops(study, tuning, analysis)
        slopes = frozen({data.key: frozen(low_frequency_slopes(data)) for data in sens})
    return TunedResponses(tuned, simulation, sens, loops, slopes)


def _same(a: Controller, b: Controller) -> bool:
    return a.name == b.name and a.omega_C == b.omega_C and a.omega_Q == b.omega_Q


def compared_loops(study: Study, tuning: Tuning | None, analysis: Analysis) -> ComparedLoops:
    """The loop views (:class:`ComparedLoops`) of the recommended design (the tuned robust
    row), the analysed SRC+SRCDOB and PID+DOB (the paper's gains, or the tuned ones where the
    paper's are unstable) and the PID+DOB baseline tuned under the same constraints, each
    design once."""
    import numpy as np

    from srcdob.analysis import loop_views, open_loop, poles_over_range
    from srcdob.margins import margins

    ctrls: dict[str, Controller] = {}
    designs: dict[str, tuple[str, str]] = {}

    def add(key: str, ctrl: Controller | None, whose: str) -> None:
        if ctrl is None or any(_same(ctrl, c) for c in ctrls.values()):
            return
        ctrls[key] = ctrl
        designs[key] = (ctrl.name, whose)

    if tuning is not None:
        add(TUNED, tuning.robust.evaluation.controller, "tuned")
    for name, ctrl in analysis.controllers.items():
        add(name, ctrl, analysis.label)
    if tuning is not None:
        base = tuning.comparison.tuned("pid+dob")
        add(BASELINE, base.design if base is not None else None, "tuned")
    impl, true = study.implementation, analysis.true_plant
    lo, hi = study.range_of("J_L")
    values = np.geomspace(lo, hi, POLE_SAMPLES) if lo < hi else np.array([lo])
    return ComparedLoops(
        designs=frozen(designs),
        open_loop=open_loop(ctrls, true, impl),
        margins=frozen({k: margins(c, true, impl) for k, c in ctrls.items()}),
        views=loop_views(ctrls, true, impl),
        poles=frozen(
            {k: poles_over_range(c, study.plant, impl, values, k) for k, c in ctrls.items()}
        ),
    )


def run_study(
    study: Study,
    *,
    skip: Sequence[str] = (),
    started: Callable[[str], None] | None = None,
    finished: Callable[[str, Any], None] | None = None,
    progress: Progress | None = None,
) -> StudyResults:
    """Every stage of :data:`STAGES` on the study, in order, except those in ``skip``.

    ``started(stage)`` is called before a stage runs and ``finished(stage, result)`` after it
    (the CLI writes and prints there); ``result`` is the stage's result object, the
    :class:`srcdob.errors.CheckFailed` it raised (a failed check or an infeasible
    specification: recorded, and the later stages still run), or ``None`` for certify and
    compare when there is no gain table (tune skipped or failed). ``progress`` hears of the
    steps inside a stage (the tuner's solves). Bad input (:class:`srcdob.errors.InputError`)
    stops at once: the tuning settings are checked before the first stage.
    """
    for name in skip:
        choice("skip", name, STAGES, reason="unknown stage; one of {choices}")
    spec = check_study(study)  # bad [tuning] settings stop the run before anything is done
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

    def tune() -> Tuning:
        return tune_study(study, spec, progress=progress)

    # the identities do not depend on the study: their last proof for this symbolic code
    stage("verify", lambda: verify_study(study, reuse=True))
    stage("derive", lambda: derive_study(study, done.get("verify")))
    # the paper's gains are for its 10 kHz knee: where they are unstable on this study, the
    # analysis and the simulations show the tuned designs instead, so tune runs first
    paper_fits = paper_gains_fit(study)
    if not paper_fits:
        stage("tune", tune)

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
        stage("tune", tune)
    stage("certify", certify)
    stage("compare", lambda: compare_tuned(study, done.get("tune"), done.get("analyse")))
    return StudyResults(
        study=study,
        verification=done.get("verify"),
        derivation=done.get("derive"),
        analysis=done.get("analyse"),
        simulation=done.get("simulate"),
        tuning=done.get("tune"),
        certificates=done.get("certify"),
        tuned=done.get("compare"),
        failures=frozen(failures),
        stages=tuple(order),
    )


def paper_gains_fit(study: Study) -> bool:
    """Whether the paper's two controllers (:func:`study_controllers`) are stable in their
    digital loop on the study's true plant (:func:`true_plant`), as they are on the knee."""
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
    notes = [
        "the paper's gains are unstable on this study's true plant "
        f"(J_L = {true_plant(study).J_L:.4g} kg·m²)"
    ]
    b_mn_zero = tuning.spec.b_mn_zero if tuning is not None else True
    for name in ("src+srcdob", "pid+dob"):
        entry = tuning.comparison.tuned(name) if tuning is not None else None
        design = entry.design if entry is not None else None
        if entry is None or design is None:
            ctrls[name] = paper[name]
            notes.append(f"{name}: no tuned design (tune skipped or infeasible): the paper's gains")
            notes += [n for n in paper_notes if n.startswith(f"{name}:")]
            continue
        wC, wQ = float(design.omega_C), float(design.omega_Q or 0.0)
        ctrls[name] = make_controller(
            name, study.plant, wC, wQ, b_mn_zero=b_mn_zero if name == "src+srcdob" else True
        )
        notes.append(
            f"{name}: analysed and simulated with the design tuned by srcdob: ω_C = {wC:.4g}, "
            f"ω_Q = {wQ:.4g} rad/s"
        )
    return ctrls, tuple(notes)
