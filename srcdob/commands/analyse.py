"""``srcdob analyse``: Bode plots (Figs. 4, 8, 9, 10), compliances, margins, plant summary."""

from __future__ import annotations

import argparse
from typing import Any

from srcdob.analysis import (
    BodeSet,
    compliances,
    plant_bode,
    plant_summary,
    psrc_bode,
    psrc_times_s2,
    sensitivities,
)
from srcdob.commands import add_config, add_out, study_from_args
from srcdob.commands.simulate import (
    add_controller_arguments,
    add_formats_argument,
    controllers_from_args,
    figure_files,
    formats_from_args,
    true_plant_from_args,
)
from srcdob.controllers import controller_gains
from srcdob.io import StagedOutput, staged_output
from srcdob.margins import margins
from srcdob.reports.figures import SWEEP_METRICS, bode_figure, sweep_figure

__all__ = ["add_arguments", "run"]

_CSV_COLUMNS = (
    "curve",
    "discrete",
    "f_Hz",
    "omega_rad_s",
    "magnitude_dB",
    "phase_deg",
    "re",
    "im",
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_config(parser)
    add_out(parser)
    add_controller_arguments(parser)
    add_formats_argument(parser)
    parser.add_argument(
        "--sweep-points",
        type=int,
        default=13,
        metavar="N",
        help="J_L samples of the margins-against-J_L sweep (default: 13)",
    )


def _bode_csv(data: BodeSet) -> str:
    lines = [",".join(_CSV_COLUMNS)]
    row_format = "%s,%d" + ",%.12g" * (len(_CSV_COLUMNS) - 2)  # one format per row: fast
    for row in data.rows():
        lines.append(row_format % tuple(row[c] for c in _CSV_COLUMNS))
    return "\n".join(lines) + "\n"


def _write(
    stage: StagedOutput,
    data: BodeSet,
    formats: tuple[str, ...],
    xlim: tuple[float, float] | None = None,
) -> None:
    stage.write_text(f"{data.key}.csv", _bode_csv(data))
    figure_files(stage, data.key, bode_figure(data, xlim=xlim), formats)


def _sweep(
    ctrls: dict[str, Any], study: Any, impl: Any, points: int
) -> tuple[dict[str, Any], str, Any]:
    """Robustness of each controller against J_L over the study's range: JSON rows, CSV text
    and the figure (worst cases refined between the grid points)."""
    import numpy as np

    from srcdob.optimise.config import TuningSpec
    from srcdob.optimise.robustness import robustness

    spec = TuningSpec.from_study(study)
    values: dict[str, Any] = {}
    metrics: dict[str, dict[str, Any]] = {}
    rows: dict[str, Any] = {}
    lines = ["controller,J_L," + ",".join(["stable", *SWEEP_METRICS])]
    for name, ctrl in ctrls.items():
        report = robustness(ctrl, study, impl, points=points)
        samples = sorted(report.samples, key=lambda smp: smp.plant.J_L)
        values[name] = np.array([smp.plant.J_L for smp in samples])
        metrics[name] = {
            key: np.array([getattr(smp, key) if smp.stable else np.nan for smp in samples])
            for key in SWEEP_METRICS
        }
        for smp in samples:
            cells = [f"{getattr(smp, key):.10g}" for key in SWEEP_METRICS]
            lines.append(f"{name},{smp.plant.J_L:.10g},{int(smp.stable)}," + ",".join(cells))
        rows[name] = {
            "verdict": report.verdict,
            "warnings": list(report.warnings),
            "worst": {k: {"value": w.value, "J_L": w.J_L} for k, w in report.worst.items()},
        }
    limits = {
        "Ms": spec.max_Ms, "disk_margin": spec.min_disk_margin,
        "gain_margin_dB": spec.min_gain_margin_dB, "phase_margin_deg": spec.min_phase_margin_deg,
        "decay_rate": spec.min_decay_rate, "damping": spec.min_damping,
    }  # fmt: skip
    lo, hi = study.range_of("J_L")
    title = f"Digital-loop robustness over J_L ∈ [{lo:g}, {hi:g}] kg·m² (limits: [tuning])"
    fig = sweep_figure("J_L [kg·m²]", values, metrics, limits, title)
    return rows, "\n".join(lines) + "\n", fig


def run(args: argparse.Namespace) -> int:
    study = study_from_args(args)
    impl = study.implementation
    ctrls = controllers_from_args(args, study.plant)
    true = true_plant_from_args(args, study.plant)
    formats = formats_from_args(args)
    nominal_summary = plant_summary(study.plant, "nominal")
    true_summary = plant_summary(true, f"true (J_L = {args.true_JL_factor:g} J_Ln)")
    psrc = psrc_bode(ctrls["src+srcdob"], true, impl)
    sets = [
        plant_bode(study.plant, impl, true),
        psrc,
        psrc_times_s2(psrc),
        *sensitivities(ctrls, true, impl),
        *compliances(ctrls, true, impl),
    ]
    loop_margins: dict[str, Any] = {}
    for name, ctrl in ctrls.items():
        loop_margins[name] = {
            "digital": margins(ctrl, true, impl).as_dict(),
            "continuous": margins(ctrl, true, None).as_dict(),
        }
    robust_rows, robust_csv, robust_fig = _sweep(ctrls, study, impl, points=args.sweep_points)
    summary = {
        "study": study.name,
        "robustness_vs_J_L": robust_rows,
        "plant": nominal_summary.as_dict(),
        "true_plant": {"parameters": true.as_dict(), **true_summary.as_dict()},
        "implementation": impl.as_dict(),
        "controllers": {name: controller_gains(c) for name, c in ctrls.items()},
        "margins": loop_margins,
        "figures": [data.key for data in sets],
    }
    with staged_output(args.out) as stage:
        for data in sets:
            # Fig. 8's curves differ only around the resonance and above: zoom there
            zoom = (1.0, 0.5 / impl.sample_time) if data.key.startswith("fig08") else None
            _write(stage, data, formats, zoom)
        stage.write_json("summary.json", summary)
        stage.write_text("margins_vs_J_L.csv", robust_csv)
        figure_files(stage, "margins_vs_J_L", robust_fig, formats)
    print(nominal_summary.table())
    print(true_summary.table())
    for name, m in loop_margins.items():
        d = m["digital"]
        print(
            f"{name:12} digital margins on the true plant: stable={d['stable']}, "
            f"GM={d['gain_margin_dB']:.2f} dB, PM={d['phase_margin_deg']:.1f} deg, "
            f"disk={d['disk_margin']:.3f}, Ms={d['Ms']:.3f}"
        )
    print("robustness over the J_L range (digital loop; worst case and where):")
    for name, r in robust_rows.items():
        worst = r["worst"]
        cells = ", ".join(
            f"{k.replace('worst_', '')} {w['value']:.3g} at J_L = {w['J_L']:.3g}"
            for k, w in worst.items()
        )
        print(f"  {name:12} {r['verdict']}: {cells}")
    return 0
