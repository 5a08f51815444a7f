"""Sections 5 and 6: the tuning problem and its result, and the certificates."""

from __future__ import annotations

from typing import Any

from srcdob.reports.document import Block, Inline
from srcdob.reports.maths import from_latex
from srcdob.reports.objectives import objective_heading
from srcdob.reports.report import text as t
from srcdob.reports.report.context import Context
from srcdob.reports.report.text import fmt


def build_tuning(ctx: Context) -> None:
    from srcdob.pipeline import tuning_spec

    r = ctx.r
    spec = r.tuning.spec if r.tuning is not None else tuning_spec(ctx.study)
    lo, hi = ctx.study.range_of("J_L")
    blocks: list[Block] = [
        t.p(
            {"b": "Decision variables: "},
            t.sym("omega_C"),
            " (the triple closed-loop root of C_FB) and ",
            t.sym("omega_Q"),
            " (the Q-filter cut-off) of ",
            t.CONTROLLER_NAMES.get(spec.controller, spec.controller),
            f", in ω_C ∈ {t.interval(*spec.omega_C_bounds)} rad/s, ω_Q ∈ "
            f"{t.interval(*spec.omega_Q_bounds)} rad/s (the search ranges the sample rate "
            f"permits), for the digital loop, over {spec.grid_points} plant samples of "
            f"J_L ∈ {t.interval6(lo, hi)} kg·m².",
        ),
    ]
    objective = r.tuning.table.meta["objective"] if r.tuning is not None else spec.objective
    if spec.objective == "disturbance":
        weight = spec.effective_motor_weight(ctx.study.plant.n)
        blocks.append(
            t.p(
                {"b": "Objective: "},
                "the worst case over the plant samples of the integrated squared load-angle "
                f"error over the horizon N T_s = {fmt(spec.horizon)} s after a unit load-side "
                f"step, plus w = {fmt(weight)} (1/n², load-referred) times the same after a "
                "unit motor-side step (x_L[k] and x_M[k] the load angle θ_L at sample k after "
                "each step; exact closed-loop simulation of the digital loop):",
            )
        )
        blocks.append(t.eq(from_latex(r"J = \max_{J_L} T_s \sum_{k<N} (x_L^2[k] + w\, x_M^2[k])")))
    else:
        blocks.append(t.p({"b": "Objective: "}, t.tuner_text(str(objective)), "."))
    rows: list[list[Any]] = []
    for name, (what, symbol, sense, unit) in t.CONSTRAINT_TEXT.items():
        value = getattr(spec, name)
        rows.append([what, f"{symbol} {sense} {fmt(value)}{unit}", [{"code": name}]])
    blocks.append(
        t.table(
            "constraints",
            [
                "Constraints, each for every plant sample (worst case over the range), and "
                "the key that sets it in the study's [tuning] table."
            ],
            ["constraint", "limit", "study file key"],
            rows,
            "lll",
        )
    )
    if r.tuning is None:
        if "tune" in r.failures:
            first, *rest = r.failures["tune"].splitlines()
            blocks.append(t.note("error", {"b": "No feasible design. "}, t.tuner_text(first)))
            blocks.append(t.ul([[t.tuner_text(line)] for line in rest]))
        else:
            blocks.append(t.p("The tune stage was not run."))
        ctx.section("tuning", "The tuning problem", blocks)
        return
    table = r.tuning.table
    rows = []
    for k, (row, label) in enumerate(zip(table.rows, table.meta["rows"], strict=True)):
        src = f"gains:rows/{k}"
        rows.append(
            [
                label,
                t.interval(*row.J_L_range),
                t.cell(row.omega_C, f"{src}/omega_C"),
                t.cell(row.omega_Q, f"{src}/omega_Q"),
                t.cell(row.objective, f"{src}/objective"),
                t.binding_text(row.binding, row.binding_J_L),
            ]
        )
    blocks.append(
        t.table(
            "tuning-result",
            [
                "Result of the tuning: the robust row and the schedule; the binding constraint "
                "is the one active at the optimum (relative slack below 0.2 %), and where."
            ],
            [
                "row",
                "J_L range (kg·m²)",
                "ω_C (rad/s)",
                "ω_Q (rad/s)",
                objective_heading(r.tuning.spec.objective),
                "binding constraint (where)",
            ],
            rows,
            "llrrrl",
            size="small",
        )
    )
    runs = r.tuning.results[0].runs
    best = r.tuning.results[0].evaluation.controller
    from srcdob.optimise.tune import REFERENCE_KEPT

    nlp = [run for run in runs if run[2] != REFERENCE_KEPT]
    rows = []
    for s0, s1, status in runs:
        rows.append([fmt(s0[0]), fmt(s0[1]), fmt(s1[0]), fmt(s1[1]), status.replace("_", " ")])
    spread = max(
        (max(abs(e[0] / best.omega_C - 1), abs(e[1] / (best.omega_Q or 1) - 1)) for _, e, _ in nlp),
        default=0.0,
    )
    reference = r.tuning.spec.objective == "goals" and bool(r.tuning.table.meta.get("reference"))
    blocks.append(
        t.p(
            {"b": "Optimality check. "},
            f"IPOPT started from {len(nlp)} point{'' if len(nlp) == 1 else 's'}: "
            + (
                "the reference design that sets the goals' targets, then the best points of "
                "a 7 × 7 scan of the box"
                if reference
                else "the best points of a 7 × 7 scan of the box"
            )
            + " (the runs stop once two of them end at the best point); "
            + (
                "the reference design itself was better by the exact check than every end "
                "point and is the reported design (the last line of the table). "
                if len(nlp) < len(runs)
                else "the reported design is the best end point, re-evaluated exactly "
                "(eigenvalues and all margins over the range, worst case refined between "
                "samples). "
            )
            + f"The end points lie within {fmt(100 * spread, 2)} % of it (robust row):",
        )
    )
    blocks.append(
        t.table(
            "multistart",
            [
                "Multistart of the robust row: start and end points of each NLP run (and the "
                "reference design, when it was kept)."
            ],
            [
                "start ω_C (rad/s)",
                "start ω_Q (rad/s)",
                "end ω_C (rad/s)",
                "end ω_Q (rad/s)",
                "solver status",
            ],
            rows,
            "rrrrl",
            size="small",
        )
    )
    ctx.section("tuning", "The tuning problem", blocks)


def build_certificates(ctx: Context) -> None:
    c = ctx.r.certificates
    if c is None or ctx.certs is None:
        why = (
            "the tuning is infeasible: there is no gain table to certify"
            if "tune" in ctx.r.failures
            else "the certify stage was not run"
        )
        ctx.section(
            "certificates", "Robust-stability certificates", [t.p(f"No certificate: {why}.")]
        )
        return
    entries = ctx.certs["certificates"]
    rows: list[list[Any]] = []
    for k, (entry, (_label, cert)) in enumerate(zip(entries, c.certificates, strict=True)):
        src = f"certificates:certificates/{k}"
        count = len(cert.pieces)
        rows.append(
            [
                _design(entry["design"]),
                entry["method"],
                t.interval(*entry["J_L_range"]),
                "yes" if entry["proven"] else "NO",
                str(count),
                t.cell(entry["condition_number"], f"{src}/condition_number", 3),
            ]
        )
    blocks: list[Block] = [
        t.p(
            "Each row of the gain table is certified over its own J_L range, for the ideal "
            "continuous loop and for the digital loop, by LMIs solved with ",
            entries[0]["solver"] if entries else "cvxpy",
            ". A range is cut into pieces where no single Lyapunov matrix covers it; a row "
            "is proven when every piece is. What a certificate covers: ",
            "every constant J_L in the range",
            " (time-invariant uncertainty; the continuous test also covers arbitrarily "
            "time-varying J_L), the loop named, the other plant parameters as the "
            "assumptions below say. The decay rate was not refined (the run's fast mode): "
            "stability is proven, its margin is not quantified.",
        ),
        t.table(
            "certificate-table",
            ["The certificates (certificates/certificates.json)."],
            ["design", "loop", "J_L range", "proven", "pieces", "cond(P)"],
            rows,
            "lllcrr",
        ),
    ]
    pieces: list[Inline] = []
    for label, cert in c.certificates:
        spans = ", ".join(t.interval(p.J_L_lo, p.J_L_hi) for p in cert.pieces)
        pieces.append([f"{_design(label)}, {cert.method}: ", spans])
    blocks.append(t.p({"b": "The pieces"}, " (J_L intervals, kg·m², each proven on its own):"))
    blocks.append(t.ul(pieces))
    for method in ("continuous", "digital"):
        text = next((e["assumptions"] for e in entries if e["method"] == method), None)
        if text:
            blocks.append(t.p({"b": f"Assumptions of the {method} test. "}, text))
    ctx.section("certificates", "Robust-stability certificates", blocks)


def _design(label: str) -> str:
    """A certificate's design label (``row 0 (src+srcdob)``) as the tables name rows."""
    import re

    match = re.fullmatch(r"row (\d+) \((.+)\)", label)
    if match is None:
        return t.tuner_text(label)
    k, controller = int(match[1]), t.CONTROLLER_NAMES.get(match[2], match[2])
    return f"{'robust row' if k == 0 else f'bin {k}'} ({controller})"
