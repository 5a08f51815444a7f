"""The summary's design goals: which gains to use and why, every goal for the recommendation,
the paper's gains and the baseline with ratios and the losses in words (the same table and
sentences as ``tuning/goals.md``), and the load/motor trade-off front with the designs marked.
"""

from __future__ import annotations

from srcdob.reports.document import Block
from srcdob.reports.report import text as t
from srcdob.reports.report.context import Context

__all__ = ["goal_blocks", "which_gains"]


def which_gains(ctx: Context) -> list[Block]:
    """The first paragraph of the summary: the one design to put on the drive, and why."""
    from srcdob.reports.goal_table import goal_summary

    tuning = ctx.r.tuning
    if tuning is None or tuning.spec.objective != "goals":
        return []
    return [t.p({"b": "Which gains to use. "}, goal_summary(tuning))]


def goal_blocks(ctx: Context) -> list[Block]:
    """The blocks of the design goals (nothing without a tuning under objective "goals")."""
    from srcdob.reports.goal_table import goal_rows, goal_sentences

    tuning = ctx.r.tuning
    if tuning is None or tuning.spec.objective != "goals":
        return []
    _, *rest = goal_sentences(tuning)
    blocks: list[Block] = []
    head, rows = goal_rows(tuning)
    blocks.append(
        t.table(
            "goals",
            [
                "Design goals: soft goals (traded off, each normalised by its target) and hard "
                "goals (limits), in physical units, for the recommendation, the paper's gains "
                "and the tuned baseline; ratios of the recommendation to each (tuning/goals.md)."
            ],
            head,
            rows,
            "ll" + "r" * (len(head) - 2),
            size="small",
        )
    )
    blocks.append(t.ul([[sentence] for sentence in rest]))
    if tuning.pareto is not None:
        from srcdob.reports.goal_figures import design_marks, pareto_figure

        front = tuning.pareto
        points = front.front()
        distinct = len(front.distinct())  # a cap that does not bind: a design already shown
        shown = (
            f"{distinct} distinct designs ({len(points)} points: {len(points) - distinct} "
            f"cap{'s' if len(points) - distinct > 1 else ''} did not bind)"
            if distinct < len(points)
            else f"{len(points)} designs"
        )
        blocks.append(
            t.fig(
                "pareto",
                pareto_figure(front, design_marks(tuning)),
                [
                    f"The trade-off between {front.x_goal.replace('_', '-')} and "
                    f"{front.y_goal.replace('_', '-')} rejection: {shown} of one gain "
                    "set for the whole J_L range, each the best on the first goal with the "
                    "second capped, every one meeting the hard goals (tuning/pareto.csv). A "
                    "design to the lower left of the line would be better on both; none under "
                    "the hard goals exists among the designs tried."
                ],
            )
        )
    return blocks
