"""``srcdob sweep``: one robust tuning per point of a grid of study settings.

``srcdob sweep --config F --grid KEY=VALUES [--grid …] --out DIR [--workers N | --scheduler
ADDRESS] [--resume] [--quiet]`` (keys and values: :mod:`srcdob.optimise.sweep`; running:
:mod:`srcdob.execution`; outputs: :mod:`srcdob.reports.sweep`).  Every task's study is built
and validated before the first task runs (exit 2 naming ``--grid``).  Each finished task is
written at once to ``DIR/tasks/<id>.json`` (the journal, which ``--resume`` continues); the
summary set is written as a whole at the end.  Exit 0 when every task finished (infeasible
ones are results), 1 when a task failed twice (its error is in the summary), 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from srcdob.commands import add_config, add_out, study_from_args
from srcdob.errors import InputError
from srcdob.io import check_output_folder, staged_output

if TYPE_CHECKING:
    from srcdob.optimise.sweep import SweepPlan

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    parser.add_argument(
        "--grid",
        metavar="SPEC",
        action="append",
        required=True,
        help="KEY=v1,v2,... or KEY=lo:hi:count (linear); repeat for more keys (their product "
        "is the grid). Keys: sample_time, delay_samples, observer, J_L_width (J_L in "
        "[J_Ln/sqrt(w), J_Ln*sqrt(w)]) and the [tuning] keys controller, objective, max_Ms, "
        "min_disk_margin, ...; at most 10000 tasks",
    )
    parser.add_argument(
        "--workers",
        metavar="N",
        type=int,
        default=None,
        help="local worker processes (default: the number of cores; 1: in this process)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="run the tasks on the Dask distributed cluster at ADDRESS "
        "(e.g. tcp://10.0.0.1:8786; needs pip install 'srcdob[distributed]')",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="skip the tasks already finished in DIR/tasks (same settings and study)",
    )
    add_out(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress display on stderr")


def run(args: argparse.Namespace) -> int:
    import os

    from srcdob.commands.progress import TaskDisplay
    from srcdob.execution import prestart, scheduler_address
    from srcdob.pipeline import SWEEP_PRELOAD, sweep_study
    from srcdob.progress import Step

    if args.scheduler is None and (args.workers or os.cpu_count() or 1) > 1:
        # the local workers' forkserver imports srcdob and casadi while this process does
        prestart(SWEEP_PRELOAD)
    from srcdob.reports.sweep import TaskFiles, stage_sweep, sweep_markdown

    if args.scheduler is not None:
        if args.workers is not None:
            raise InputError("--workers", args.workers, "not with --scheduler (the cluster's)")
        scheduler_address(args.scheduler)  # a malformed address before any work
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise InputError(
                "--scheduler",
                args.scheduler,
                "needs dask.distributed, which is not installed: pip install 'srcdob[distributed]'",
            ) from None
    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", args.workers, "must be an integer >= 1")
    study = study_from_args(args)
    out = check_output_folder(args.out)
    progress: list[TaskDisplay] = []

    def planned(plan: SweepPlan, resumed: int) -> None:
        bar = TaskDisplay(len(plan.tasks), "srcdob sweep", done=resumed, quiet=args.quiet)
        progress.append(bar)
        if resumed and not args.quiet:
            print(f"srcdob sweep: {resumed} of {len(plan.tasks)} tasks resumed", file=sys.stderr)

    def step(done: Step) -> None:
        progress[0].step(done)

    def warn(text: str) -> None:
        print(f"srcdob sweep: warning: {text}", file=sys.stderr)

    try:
        sweep = sweep_study(
            study,
            args.grid,
            journal=TaskFiles(out / "tasks", warn),
            workers=args.workers,
            scheduler=args.scheduler,
            resume=args.resume,
            progress=step,
            planned=planned,
        )
    finally:
        for bar in progress:
            bar.close()
    with staged_output(out) as stage:
        stage_sweep(stage, sweep)
    print(sweep_markdown(sweep).split("\n\n")[1])
    print(
        f"srcdob sweep: ran {sweep.ran}, resumed {sweep.resumed}; wrote {out.as_posix()}/"
        "{sweep.csv, sweep.json, sweep.md, sweep.html, tasks/}",
        file=sys.stderr,
    )
    return 1 if sweep.failed else 0
