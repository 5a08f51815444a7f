"""srcdob: robust resonance suppression for two-inertia servo joints (SRC + SRCDOB).

The names a user needs are importable from here; each is loaded from its module on first use,
so ``import srcdob`` stays light (no casadi, cvxpy or matplotlib until they are needed).

- studies: :class:`Study`, :func:`load_study`, :func:`default_study`, :class:`TwoInertiaParams`,
  :class:`Implementation`;
- plant and controllers: :func:`plant_ss`, :func:`sampled_plant`, :func:`resonance`,
  :func:`antiresonance`, :func:`make_controller`, :func:`paper_controllers`,
  :func:`controller_ss`, :func:`difference_equations`;
- loops, margins, simulation: :func:`closed_loop`, :func:`loop_transfer`,
  :func:`loop_margins` (:func:`srcdob.margins.margins`), :func:`simulate_loop`
  (:func:`srcdob.simulate.simulate`), :func:`builtin_scenario`; the two functions are exported
  under these names because ``srcdob.margins`` and ``srcdob.simulate`` are their modules;
- robustness, tuning, certification: :func:`robustness`, :class:`TuningSpec`,
  :func:`tune_range`, :func:`evaluate`, :func:`certify`;
- the whole job, stage by stage (:mod:`srcdob.pipeline`): :func:`verify_study`,
  :func:`derive_study`, :func:`analyse_study`, :func:`simulate_study`, :func:`tune_study`,
  :func:`certify_table`, :func:`certify_design`, :func:`run_study`; design sweeps
  (:func:`sweep_study`, :func:`plan_sweep`) and robots (:func:`load_robot`, :func:`run_robot`,
  :func:`tune_robot`);
- identification: :func:`load_data`, :func:`fit_frequency_response` (:class:`FitResult`),
  the data types :class:`FrequencyData`, :class:`TimeLog`, synthetic data
  :func:`synth_log`, :func:`model_response`, and :func:`h1_estimate`;
- figures (matplotlib, returned, never shown): :func:`bode_figure` of a :class:`BodeSet`,
  :func:`open_loop` and :func:`loop_figure` (Bode and Nyquist of a loop with its margins
  marked), :func:`figure_bytes`;
- progress of long calls: pass ``progress=`` a callable taking a :class:`Step` (silent by
  default).

The loop analysed: functions that take a :class:`Study` analyse its digital implementation
unless ``loop="continuous"`` is asked for by name; functions that take a plant take the
implementation explicitly (``None`` is the ideal continuous loop).

>>> import srcdob
>>> srcdob.default_study().name
'knee'
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from srcdob._version import __version__

if TYPE_CHECKING:
    from srcdob.analysis import BodeSet, Curve, open_loop
    from srcdob.controllers import (
        PID,
        PIDDOB,
        SRC,
        SRCDOB,
        Controller,
        make_controller,
        paper_controllers,
    )
    from srcdob.digital import controller_ss, difference_equations
    from srcdob.errors import CheckFailed, InputError
    from srcdob.identify import (
        FrequencyData,
        TimeLog,
        h1_estimate,
        load_data,
        model_response,
        synth_log,
    )
    from srcdob.loops import ClosedLoop, closed_loop, loop_transfer
    from srcdob.margins import Margins
    from srcdob.margins import margins as loop_margins
    from srcdob.optimise.certify import Certificate, certify
    from srcdob.optimise.config import TuningSpec
    from srcdob.optimise.fit import FitResult, fit_frequency_response
    from srcdob.optimise.robustness import RobustnessReport, robustness
    from srcdob.optimise.sweep import plan_sweep
    from srcdob.optimise.tables import GainRow, GainTable
    from srcdob.optimise.tune import Evaluation, TuningResult, evaluate, tune_range
    from srcdob.paper import PAPER_SETTINGS, PaperSetting
    from srcdob.params import (
        Implementation,
        Study,
        TwoInertiaParams,
        default_study,
        load_study,
        parse_study,
    )
    from srcdob.pipeline import (
        Analysis,
        CertificateSet,
        Simulation,
        StudyResults,
        Sweep,
        SweepRow,
        Tuning,
        Verification,
        analyse_study,
        certify_design,
        certify_table,
        derive_study,
        run_robot,
        run_study,
        simulate_study,
        sweep_study,
        tune_robot,
        tune_study,
        tuning_spec,
        verify_study,
    )
    from srcdob.plant import StateSpace, antiresonance, plant_ss, resonance, sampled_plant
    from srcdob.progress import Step
    from srcdob.reports.figures import bode_figure, figure_bytes
    from srcdob.reports.loop_figures import loop_figure
    from srcdob.robot import Robot, load_robot
    from srcdob.simulate import Scenario, SimulationResult, builtin_scenario
    from srcdob.simulate import simulate as simulate_loop

# public name -> the module that defines it (and the name there, where it differs)
_RENAMED = {"loop_margins": "margins", "simulate_loop": "simulate"}
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(("CheckFailed", "InputError"), "srcdob.errors"),
    **dict.fromkeys(
        (
            "Implementation",
            "Study",
            "TwoInertiaParams",
            "default_study",
            "load_study",
            "parse_study",
        ),
        "srcdob.params",
    ),
    **dict.fromkeys(("PAPER_SETTINGS", "PaperSetting"), "srcdob.paper"),
    **dict.fromkeys(
        ("StateSpace", "antiresonance", "plant_ss", "resonance", "sampled_plant"), "srcdob.plant"
    ),
    **dict.fromkeys(
        ("PID", "PIDDOB", "SRC", "SRCDOB", "Controller", "make_controller", "paper_controllers"),
        "srcdob.controllers",
    ),
    **dict.fromkeys(("controller_ss", "difference_equations"), "srcdob.digital"),
    **dict.fromkeys(("ClosedLoop", "closed_loop", "loop_transfer"), "srcdob.loops"),
    **dict.fromkeys(("Margins", "loop_margins"), "srcdob.margins"),
    **dict.fromkeys(
        ("Scenario", "SimulationResult", "builtin_scenario", "simulate_loop"), "srcdob.simulate"
    ),
    **dict.fromkeys(("RobustnessReport", "robustness"), "srcdob.optimise.robustness"),
    "TuningSpec": "srcdob.optimise.config",
    **dict.fromkeys(
        ("Evaluation", "TuningResult", "evaluate", "tune_range"), "srcdob.optimise.tune"
    ),
    **dict.fromkeys(("Certificate", "certify"), "srcdob.optimise.certify"),
    **dict.fromkeys(("GainRow", "GainTable"), "srcdob.optimise.tables"),
    **dict.fromkeys(
        (
            "Analysis",
            "CertificateSet",
            "Simulation",
            "StudyResults",
            "Tuning",
            "Verification",
            "analyse_study",
            "certify_design",
            "certify_table",
            "derive_study",
            "run_robot",
            "run_study",
            "simulate_study",
            "Sweep",
            "SweepRow",
            "sweep_study",
            "tune_robot",
            "tune_study",
            "tuning_spec",
            "verify_study",
        ),
        "srcdob.pipeline",
    ),
    **dict.fromkeys(("BodeSet", "Curve", "open_loop"), "srcdob.analysis"),
    **dict.fromkeys(
        ("FrequencyData", "TimeLog", "h1_estimate", "load_data", "model_response", "synth_log"),
        "srcdob.identify",
    ),
    **dict.fromkeys(("FitResult", "fit_frequency_response"), "srcdob.optimise.fit"),
    "plan_sweep": "srcdob.optimise.sweep",
    "Step": "srcdob.progress",
    **dict.fromkeys(("bode_figure", "figure_bytes"), "srcdob.reports.figures"),
    "loop_figure": "srcdob.reports.loop_figures",
    **dict.fromkeys(("Robot", "load_robot"), "srcdob.robot"),
}

__all__ = [
    "PAPER_SETTINGS",
    "PID",
    "PIDDOB",
    "SRC",
    "SRCDOB",
    "Analysis",
    "BodeSet",
    "Certificate",
    "CertificateSet",
    "CheckFailed",
    "ClosedLoop",
    "Controller",
    "Curve",
    "Evaluation",
    "FitResult",
    "FrequencyData",
    "GainRow",
    "GainTable",
    "Implementation",
    "InputError",
    "Margins",
    "PaperSetting",
    "Robot",
    "RobustnessReport",
    "Scenario",
    "Simulation",
    "SimulationResult",
    "StateSpace",
    "Step",
    "Study",
    "StudyResults",
    "Sweep",
    "SweepRow",
    "TimeLog",
    "Tuning",
    "TuningResult",
    "TuningSpec",
    "TwoInertiaParams",
    "Verification",
    "__version__",
    "analyse_study",
    "antiresonance",
    "bode_figure",
    "builtin_scenario",
    "certify",
    "certify_design",
    "certify_table",
    "closed_loop",
    "controller_ss",
    "default_study",
    "derive_study",
    "difference_equations",
    "evaluate",
    "figure_bytes",
    "fit_frequency_response",
    "h1_estimate",
    "load_data",
    "load_robot",
    "load_study",
    "loop_figure",
    "loop_margins",
    "loop_transfer",
    "make_controller",
    "model_response",
    "open_loop",
    "paper_controllers",
    "parse_study",
    "plan_sweep",
    "plant_ss",
    "resonance",
    "robustness",
    "run_robot",
    "run_study",
    "sampled_plant",
    "simulate_loop",
    "simulate_study",
    "sweep_study",
    "synth_log",
    "tune_range",
    "tune_robot",
    "tune_study",
    "tuning_spec",
    "verify_study",
]


if not TYPE_CHECKING:  # hidden from mypy, which would take any srcdob.<name> for Any

    def __getattr__(name: str) -> Any:
        module = _EXPORTS.get(name)
        if module is None:
            raise AttributeError(f"module 'srcdob' has no attribute {name!r}")
        value = getattr(importlib.import_module(module), _RENAMED.get(name, name))
        globals()[name] = value  # later look-ups skip this function
        return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})
