"""The whole job on a study, as library functions that return immutable result objects.

Read top to bottom, this is what ``srcdob run`` does (:func:`run_study` chains the stages):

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
   :func:`certify_design` for one design);
7. :func:`compare_tuned` — the tuned design's time responses and sensitivities beside the
   compared controllers (what the design report shows).

Beside the job: :func:`sweep_study`, one robust tuning per point of a grid of study settings,
and :func:`run_robot`, :func:`tune_robot`, the job on every joint of a robot file.

Each stage is a module of this package (``exact``, ``analyse``, ``tune``, ``certify``,
``run``, ``sweep``, ``robot``). Every function takes a :class:`srcdob.params.Study`; the loop
analysed is the study's digital implementation unless the continuous loop is asked for by
name. Writing
files is the business of :mod:`srcdob.reports.outputs`; the command line
(:mod:`srcdob.commands`) parses arguments, calls these and hands the results to the writers.
Heavy packages (casadi, cvxpy) are imported by the functions that need them, so that
``srcdob verify`` stays light.
"""

from __future__ import annotations

from srcdob.pipeline._common import FrozenMapping, tuning_spec
from srcdob.pipeline.analyse import (
    Analysis,
    Simulation,
    analyse_study,
    comparison_controllers,
    simulate_study,
    study_controllers,
    true_plant,
    true_plant_rule,
)
from srcdob.pipeline.certify import (
    CERTIFIED_LOOPS,
    CertificateSet,
    certify_design,
    certify_table,
    check_table,
    study_of_table,
)
from srcdob.pipeline.exact import Verification, derive_study, verify_study
from srcdob.pipeline.robot import run_robot, tune_robot
from srcdob.pipeline.run import (
    BASELINE,
    STAGES,
    TUNED,
    ComparedLoops,
    StudyResults,
    TunedResponses,
    compare_tuned,
    compared_loops,
    paper_gains_fit,
    run_study,
    tuned_controllers,
)
from srcdob.pipeline.sweep import SWEEP_PRELOAD, Journal, Sweep, SweepRow, sweep_study
from srcdob.pipeline.tune import ComparedDesign, Comparison, Tuning, gain_row, tune_study

__all__ = [
    "BASELINE",
    "CERTIFIED_LOOPS",
    "STAGES",
    "SWEEP_PRELOAD",
    "TUNED",
    "Analysis",
    "CertificateSet",
    "ComparedDesign",
    "ComparedLoops",
    "Comparison",
    "FrozenMapping",
    "Journal",
    "Simulation",
    "StudyResults",
    "Sweep",
    "SweepRow",
    "TunedResponses",
    "Tuning",
    "Verification",
    "analyse_study",
    "certify_design",
    "certify_table",
    "check_table",
    "compare_tuned",
    "compared_loops",
    "comparison_controllers",
    "derive_study",
    "gain_row",
    "paper_gains_fit",
    "run_robot",
    "run_study",
    "simulate_study",
    "study_controllers",
    "study_of_table",
    "sweep_study",
    "true_plant",
    "true_plant_rule",
    "tune_robot",
    "tune_study",
    "tuned_controllers",
    "tuning_spec",
    "verify_study",
]
