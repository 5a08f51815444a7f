"""``srcdob certify``: robust-stability certificates (cvxpy LMIs) for designs over J_L ranges.

Without ``--gains`` it certifies the paper's SRC+SRCDOB (ω_C = 50π, ω_Q = 600·2π) over the
study's J_L range; with ``--gains DIR/gains.json`` (written by ``srcdob tune``) every row of the
table over the row's own range, rebuilt from the file alone — the plant family, uncertainty and
implementation included.  Exit code 1 when a design is
unstable at a sampled J_L (by eigenvalues); a range that the conservative LMI cannot cover is
reported plainly, with what is proven, and is not a failure.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from srcdob.commands import add_config, study_from_args
from srcdob.errors import InputError
from srcdob.io import staged_output
from srcdob.params import Study

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    parser.add_argument(
        "--gains",
        metavar="FILE",
        default=None,
        help="gains.json of `srcdob tune` (default: the paper's SRC+SRCDOB)",
    )
    parser.add_argument(
        "--loop",
        choices=("digital", "continuous", "both"),
        default="both",
        help="which loop to certify (default: both)",
    )
    parser.add_argument(
        "--fast",
        action="store_true",
        help="prove stability without refining the certified decay rate",
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="also write certificates.json and certificates.md into DIR",
    )


def _designs(
    args: argparse.Namespace, study: Study
) -> tuple[Study, list[tuple[str, Any, tuple[float, float]]]]:
    """The study to certify against and (label, controller, J_L range) for each design.

    With ``--gains`` the study is the one in the file (nominal plant, uncertainty and
    implementation the rows were tuned for); a ``--config`` that disagrees with it is an error.
    """
    if args.gains is None:
        from srcdob.controllers import paper_controllers

        ctrl = paper_controllers(study.plant)["src+srcdob"]
        return study, [("paper src+srcdob (omega_C = 50π)", ctrl, study.range_of("J_L"))]
    from srcdob.optimise.tables import from_json

    try:
        text = Path(args.gains).read_text(encoding="utf-8")
    except OSError as err:
        raise InputError("--gains", args.gains, err.strerror or "cannot be read") from None
    try:
        table = from_json(text)
    except (ValueError, KeyError, TypeError) as err:
        raise InputError(
            "--gains", args.gains, f"not a gains.json of srcdob tune ({err})"
        ) from None
    tuned_for = Study(
        name=f"{study.name} (from {Path(args.gains).name})",
        plant=table.plant,
        uncertainty=dict(table.uncertainty),
        implementation=table.implementation,
    )
    if args.config is not None:
        for name in ("plant", "uncertainty", "implementation"):
            if getattr(tuned_for, name) != getattr(study, name):
                raise InputError(
                    "--gains",
                    args.gains,
                    f"was tuned for another {name} than --config {args.config}",
                )
    designs = [
        (f"row {k} ({table.controller})", table.controller_of(row), tuple(row.J_L_range))
        for k, row in enumerate(table.rows)
    ]
    return tuned_for, designs


def _markdown(results: list[dict[str, Any]]) -> str:
    lines = [
        "# Robust-stability certificates",
        "",
        "| design | loop | J_L range | proven | decay rate ≥ 1/s | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        lo, hi = r["J_L_range"]
        rate = "" if r["decay_rate"] is None else f"{r['decay_rate']:.3g}"
        lines.append(
            f"| {r['design']} | {r['method']} | [{lo:.4g}, {hi:.4g}] | "
            f"{'yes' if r['proven'] else 'no'} | {rate} | {r['verdict']} |"
        )
    lines += ["", "## Assumptions", ""]
    for method in ("continuous", "digital"):
        text = next((r["assumptions"] for r in results if r["method"] == method), None)
        if text:
            lines += [f"**{method}**: {text}", ""]
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    study, designs = _designs(args, study_from_args(args))
    from srcdob.optimise.certify import certify

    loops = ["continuous", "digital"] if args.loop == "both" else [args.loop]
    results: list[dict[str, Any]] = []
    unstable = False
    for label, ctrl, J_L_range in designs:
        for method in loops:
            impl = study.implementation if method == "digital" else None
            cert = certify(
                ctrl, study, impl, J_L_range=J_L_range, bisections=0 if args.fast else 10
            )
            unstable = unstable or not cert.grid_stable
            results.append({"design": label, **cert.as_dict()})
            print(
                f"{label:<36} {method:<10} proven={'yes' if cert.proven else 'no ':<3} "
                f"{cert.verdict}"
            )
    if args.out is not None:
        with staged_output(args.out) as stage:
            stage.write_json("certificates.json", {"certificates": results})
            stage.write_text("certificates.md", _markdown(results))
        print(f"wrote certificates.json, certificates.md to {args.out}")
    return 1 if unstable else 0
