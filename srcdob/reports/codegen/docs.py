"""The library's own documentation: ``README.md``, ``example_isr.c`` and ``codegen.json``.

``example_isr.c`` is the integration example of the README, a file of its own so that the test
suite compiles it with the library; ``codegen.json`` lists the files with what each holds (the
design report's gains section lists them from there), the designs and the single-precision
margins (:mod:`srcdob.reports.codegen.check`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from srcdob._version import __version__
from srcdob.io import dumps_json
from srcdob.optimise.tables import GainTable
from srcdob.reports.codegen.check import PrecisionRow
from srcdob.reports.codegen.common import Names, box
from srcdob.reports.codegen.designs import Design
from srcdob.reports.escape import md_text

__all__ = ["codegen_json", "example_isr", "file_descriptions", "readme"]


def file_descriptions(prefix: str, designs: Sequence[Design]) -> dict[str, str]:
    """File name → one line on what it holds, for every file of the library."""
    out = {
        "README.md": "what the files are, how to build and call them, what was checked",
        "codegen.json": "the files, the designs and the single-precision margins, as data",
        "example_isr.c": "the integration example: a drive's control interrupt",
        f"{prefix}_real.h": f"the number type: double, or float with -D{prefix.upper()}_USE_FLOAT",
        f"{prefix}_study.h": "the study: sample time, delay, gear ratio, nominal plant, limit",
        f"{prefix}_delay.h": "an optional delay line with the analysed computation delay",
        f"{prefix}_delay.c": "the delay line",
    }
    for design in designs:
        base = f"{prefix}_{design.tag}"
        out[f"{base}.h"] = f"{design.controller}: state, init, reset, step, switch"
        out[f"{base}.c"] = f"{design.controller}: the controller's equations"
        out[f"{base}_gains.h"] = f"{design.controller}: gain sets, tuned rows, schedules"
        out[f"{base}_gains.c"] = (
            f"{design.controller}: the tuned row{'s' * (len(design.rows) > 1)} "
            f"({len(design.rows)}), bin selection, design "
            "formulas" + (", interpolating schedule" if design.schedule is not None else "")
        )
    return dict(sorted(out.items()))


def example_isr(prefix: str, design: Design) -> str:
    """The control interrupt of a drive running ``design`` (binned schedule when it has bins)."""
    n = Names(prefix, design.tag)
    b, M, P = n.base, n.M, n.P
    binned = len(design.rows) > design.first_bin
    lines = [
        *box(
            [
                f"example_isr.c -- a drive's control interrupt running {design.controller}.",
                "The five functions declared first are the drive's own.",
            ]
        ),
        f'#include "{b}.h"',
        "",
        "double read_motor_angle(void); /* theta_M [rad] */",
        "double read_load_angle(void); /* theta_L [rad] */",
        "double reference(void); /* theta_L^ref [rad] */",
        "double load_inertia(void); /* J_L of the present posture [kg*m^2] */",
        "void write_torque(double torque); /* [N*m], taking effect at the next period */",
        "",
        f"static {n.type('state')} joint;",
        f"static int row = {M}_ROBUST;",
        "",
        "void control_start(void) /* once, the drive enabled and the joint at rest */",
        "{",
        f"    {n.type('inputs')} now;",
        "    now.theta_M = read_motor_angle();",
        "    now.theta_L = read_load_angle();",
        "    now.r = now.theta_L; /* hold the joint where it is */",
    ]
    if binned:
        lines.append(f"    row = {b}_select_bin(load_inertia(), -1, {P}_R(0.02));")
    lines += [
        f"    {b}_init(&joint, &{b}_rows[row].gains);",
        f"    joint.torque_limit = {P}_R(5.0); /* [N*m] the drive's (init: the study's) */",
        f"    {b}_reset(&joint, &now, {P}_R(0.0));",
        "}",
        "",
        f"void control_isr(void) /* every {P}_SAMPLE_TIME */",
        "{",
        f"    {n.type('inputs')} in;",
        "    in.theta_M = read_motor_angle();",
        "    in.theta_L = read_load_angle();",
        "    in.r = reference();",
    ]
    if binned:
        lines += [
            "    {",
            f"        int bin = {b}_select_bin(load_inertia(), row, {P}_R(0.02));",
            "        if (bin != row) { /* bumpless: the torque continues */",
            f"            {b}_switch(&joint, &{b}_rows[bin].gains);",
            "            row = bin;",
            "        }",
            "    }",
        ]
    else:
        lines.append("    (void)load_inertia; /* one robust design: no schedule */")
    if design.schedule is not None:
        lines += [
            "    /* or the interpolating schedule (goals.md says which one the tuning",
            f"     * recommends): {b}_schedule(load_inertia(), &gains); then",
            f"     * {b}_switch(&joint, &gains); when J_L has changed */",
        ]
    lines += [f"    write_torque({b}_step(&joint, &in));", "}", ""]
    return "\n".join(lines)


def _fmt(x: float, digits: int = 4) -> str:
    return "n/a" if not math.isfinite(x) else f"{x:.{digits}g}"


def _precision_table(check: Sequence[PrecisionRow]) -> list[str]:
    if not check:
        return ["(not computed)"]
    lines = [
        "| controller | row | J_L (kg·m²) | Ms | disk margin | GM (dB) | PM (°) "
        "| largest relative change |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in check:
        d, s = row.double, row.single
        cells = [
            row.controller,
            row.row,
            _fmt(row.J_L),
            f"{_fmt(d.Ms, 6)} / {_fmt(s.Ms, 6)}",
            f"{_fmt(d.disk_margin, 6)} / {_fmt(s.disk_margin, 6)}",
            f"{_fmt(d.gain_margin_abs_dB, 5)} / {_fmt(s.gain_margin_abs_dB, 5)}",
            f"{_fmt(d.phase_margin_deg, 5)} / {_fmt(s.phase_margin_deg, 5)}",
            f"{row.largest_change():.1e}" + ("" if d.stable == s.stable else " (stability!)"),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def readme(
    table: GainTable,
    designs: Sequence[Design],
    prefix: str,
    provenance: Sequence[str],
    check: Sequence[PrecisionRow],
) -> str:
    """``README.md`` of the generated folder."""
    P = prefix.upper()
    impl = table.implementation
    first = designs[0]
    n = Names(prefix, first.tag)
    files = file_descriptions(prefix, designs)
    design_rows = []
    for design in designs:
        for index, row in enumerate(design.rows):
            c = row.controller
            design_rows.append(
                f"| `{prefix}_{design.tag}_rows[{index}]` | {design.controller} "
                f"| {md_text(row.label)} "
                f"| [{row.J_L_range[0]:.4g}, {row.J_L_range[1]:.4g}] | {c.omega_C:.5g} "
                f"| {'—' if c.omega_Q is None else f'{c.omega_Q:.5g}'} |"
            )
    scheduled = [d for d in designs if d.schedule is not None]
    meets = all(d.schedule.meets_constraints for d in scheduled if d.schedule is not None)
    example = example_isr(prefix, first)
    lines = [
        f"# Controller code: {md_text(str(table.meta.get('study', 'study')))}",
        "",
        md_text(" ".join(provenance)),
        "",
        "C99 source of the tuned controllers, printed from srcdob's block description of the "
        "digital controller — the one its margins, gain tables and simulations analyse. No "
        "allocation, no recursion, no global state, fixed-size data; `double` by default, "
        f"`float` with `-D{P}_USE_FLOAT`, from the same source.",
        "",
        "## Files",
        "",
        "| file | what |",
        "|---|---|",
        *[f"| `{name}` | {text} |" for name, text in files.items()],
        "",
        "## Build",
        "",
        "```sh",
        "cc -std=c99 -O2 -c *.c                      # double",
        f"cc -std=c99 -O2 -D{P}_USE_FLOAT -c *.c     # float",
        "```",
        "",
        "Link with the maths library (`-lm`) when the schedule functions are used. For the "
        "double build to compute bit for bit what srcdob computes (`srcdob.runtime."
        "DriveController`), keep floating-point contraction off: `-ffp-contract=off`, the "
        "default of GCC and Clang in `-std=c99` mode.",
        "",
        "## Designs",
        "",
        "| gain set | controller | row | J_L range (kg·m²) | ω_C (rad/s) | ω_Q (rad/s) |",
        "|---|---|---|---|---|---|",
        *design_rows,
        "",
        *(
            [
                "Interpolating schedule (`"
                + "`, `".join(f"{prefix}_{d.tag}_schedule(J_L, &gains)" for d in scheduled)
                + "`): ω_C and ω_Q from the coefficients of gains.json `meta.scheduled`, the "
                "gains designed at that J_L; "
                + (
                    "it meets every constraint at the frozen J_L values srcdob checked."
                    if meets
                    else "it does NOT meet every constraint (gains.json meta.scheduled.violations)."
                ),
                "",
            ]
            if scheduled
            else []
        ),
        "## Use",
        "",
        f"`{n.base}_step(&state, &inputs)` once per sample time ({impl.sample_time:g} s) with "
        "the load-angle reference `r` and the sampled motor and load angles (rad) returns the "
        "motor torque (N·m). This is `example_isr.c`:",
        "",
        "```c",
        example.rstrip(),
        "```",
        "",
        "* **Timing.** The analysis applies the torque computed from the samples at t_k from "
        f"t_(k+{impl.delay_samples}) on (`{P}_DELAY_SAMPLES`); with one sample, that is an "
        "interrupt that samples at the start of the period and whose torque takes effect at "
        f"the next. `step()` adds no delay; `{prefix}_delay.h` is a delay line for a drive "
        "that applies the torque at once. Another latency needs a study with that "
        "`delay_samples`.",
        "* **Start.** `init()` is the analysed state (all zero: at rest at zero angles); "
        "`reset()` starts at the present samples with a given torque (no velocity or "
        "derivative kick; the disturbance estimate equal to that torque).",
        "* **Switching** (`switch()`): bumpless. At the next step the new gains give the "
        "torque the old ones would have given; the angle memory and the SRC integral carry "
        "over, the remembered error is re-expressed in the new weights, the disturbance "
        "estimate d̂ keeps its value (through the Q-filter state) and the PID integral "
        "takes the rest. `select_bin()` picks the binned schedule's row for a J_L, with "
        "hysteresis.",
        "* **Torque limit and anti-windup** (`state.torque_limit`, `state.anti_windup`): "
        "`step()` returns the torque limited to ±torque_limit; with anti-windup (the default) "
        "the observer is fed the limited torque and each integrator holds while the torque is "
        "beyond the limit and its input would push it further (conditional integration).",
        "",
        "## Single precision",
        "",
        "Margins of each row at the plant of the J_L in its line (the true plant of that "
        "load inertia) with the designed numbers / with every number rounded to "
        "binary32 as the float build holds them (the rounded arithmetic adds noise of about "
        "2⁻²⁴ relative on every signal — at 100 rad of motor angle 7.6 µrad —, which srcdob's "
        "`simulate(..., single_precision=True)` runs in closed loop):",
        "",
        *_precision_table(check),
        "",
        "## How it is checked",
        "",
        "srcdob's test suite compiles this library with `cc -std=c99 -Wall -Wextra -Werror "
        "-pedantic` (and `-fsanitize=address,undefined`), in double and in float, and feeds "
        "`step()` the sampled signals of srcdob's simulations (disturbance steps, tracking, a "
        "schedule switch, a saturating run): the double torques equal those of "
        "`srcdob.runtime.DriveController` bit for bit, and the analysed closed loop's to "
        "rounding; the float build equals the same controller in numpy.float32 bit for bit.",
        "",
    ]
    return "\n".join(lines)


def codegen_json(
    table: GainTable,
    *,
    designs: Sequence[Design],
    prefix: str,
    source: Mapping[str, str],
    files: Mapping[str, str],
    check: Sequence[PrecisionRow],
) -> str:
    """``codegen.json``: the files, the designs and the single-precision margins."""
    out: dict[str, Any] = {
        "generator": f"srcdob {__version__} codegen",
        "source": dict(source),
        "prefix": prefix,
        "study": table.meta.get("study"),
        "implementation": table.implementation.as_dict(),
        "files": [{"name": k, "about": v} for k, v in files.items()],
        "designs": [
            {
                "controller": d.controller,
                "tag": d.tag,
                "source": d.source,
                "first_bin": d.first_bin,
                "scheduled": d.schedule is not None,
                "rows": [
                    {
                        "index": i,
                        "label": row.label,
                        "J_L_range": list(row.J_L_range),
                        "nominal_J_L": row.controller.nominal.J_L,
                        "omega_C": row.controller.omega_C,
                        "omega_Q": row.controller.omega_Q,
                    }
                    for i, row in enumerate(d.rows)
                ],
            }
            for d in designs
        ],
        "single_precision_margins": [row.as_dict() for row in check],
    }
    return dumps_json(out)
