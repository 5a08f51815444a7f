"""Tests of srcdob codegen on other studies (implementations, plants, controller tables) and on
the tuned default knee end to end (slow: each generates, compiles and runs its own library)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from codegen_support import (
    CC,
    EDGE,
    IMPL,
    KNEE,
    PID_DOB,
    ROBUST,
    SCHEDULED,
    Harness,
    _gains,
    _python_gains,
    _step_response_with,
    hexes,
    make_table,
    steps,
)

from srcdob.cli import main
from srcdob.digital import ControllerParameters, controller_program
from srcdob.loops import closed_loop
from srcdob.params import Implementation, TwoInertiaParams
from srcdob.precision import single_precision
from srcdob.reports.codegen import designs_of, generate
from srcdob.reports.codegen.designs import study_of
from srcdob.runtime import DriveController
from srcdob.simulate import builtin_scenario, simulate

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine")


# ---------------------------------------------------------------------------------------------
# other studies: implementation, plant and controller variants


HIP = TwoInertiaParams(J_M=1e-4, B_M=2e-5, J_L=0.4, B_L=20.0, K=4.0, n=100.0)
VARIANTS: dict[str, dict[str, Any]] = {
    "matched-2kHz-delay2": {
        "impl": Implementation(sample_time=5e-4, delay_samples=2, observer="matched")
    },
    "delay0": {"impl": Implementation(delay_samples=0)},
    "b_mn-designed": {"b_mn_zero": False},
    "no-load-damping": {"plant": KNEE.with_values(B_L=0.0)},
    "pid+dob-table": {
        "controller": "pid+dob",
        "rows": (
            ((0.05, 0.3), 0.1, PID_DOB),
            ((0.05, EDGE), 0.07, (80.0, 600.0)),
            ((EDGE, 0.3), 0.2, (40.0, 1200.0)),
        ),
        "scheduled": None,
        "baseline": ("src+srcdob", ROBUST),
    },
    "src-table": {
        "controller": "src",
        "rows": (
            ((0.05, 0.3), 0.1, (60.0, 0.0)),
            ((0.05, EDGE), 0.07, (80.0, 0.0)),
            ((EDGE, 0.3), 0.2, (40.0, 0.0)),
        ),
        "scheduled": None,
    },
    "pid-table": {
        "controller": "pid",
        "rows": (((0.05, 0.3), 0.1, (30.0, 0.0)), ((0.05, EDGE), 0.07, (40.0, 0.0))),
        "scheduled": None,
        "baseline": None,
    },
    "hip-5kHz": {
        "plant": HIP,
        "impl": Implementation(sample_time=2e-4, delay_samples=1),
        "rows": (
            ((0.25, 0.6), 0.4, (50.0, 600.0)),
            ((0.25, 0.4), 0.32, (90.0, 900.0)),
            ((0.4, 0.6), 0.5, (45.0, 500.0)),
        ),
        "scheduled": {
            **SCHEDULED,
            "J_L_range": [0.25, 0.6],
            "center": math.sqrt(0.15),
            "half_span": 0.5 * math.log(0.6 / 0.25),
        },
    },
}


@pytest.mark.slow
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_other_studies(variant: str, tmp_path: Path) -> None:
    """Generated, compiled and run for other implementations, plants and tables: bit for bit
    the Python controller on synthetic samples and, when the loop is stable, on a simulated
    tracking cycle; the closed-form step response; every row reproduced by design()."""
    options = VARIANTS[variant]
    table = make_table(**options)
    impl = table.implementation
    library = generate(table, check=False)
    assert sorted(library.names()) == sorted(library.about)
    t = np.arange(4000, dtype=float) * impl.sample_time
    r = 0.2 * np.sin(2 * math.pi * 1.5 * t)
    th_L = r + 1e-4 * np.sin(2 * math.pi * 30 * t)
    th_M = table.plant.n * th_L + 1e-3 * np.cos(2 * math.pi * 55 * t)
    for design in library.designs:
        src = design.controller in ("src", "src+srcdob")
        observer = design.rows[0].controller.omega_Q is not None
        harness = Harness(library.files, design.tag, tmp_path / design.tag,
                          scheduled=design.schedule is not None, src=src,
                          observer=observer)  # fmt: skip
        single = Harness(library.files, design.tag, tmp_path / f"{design.tag}-f", single=True,
                         scheduled=design.schedule is not None, src=src,
                         observer=observer)  # fmt: skip
        for index, row in enumerate(design.rows):
            ctrl = row.controller
            got = harness.torques([f"row {index}", *steps(r, th_M, th_L)])
            assert np.array_equal(got, np.array(DriveController(ctrl, impl).run(r, th_M, th_L)))
            program = single_precision(controller_program(ControllerParameters.of(ctrl, impl)))
            want32 = DriveController(program, impl, real=np.float32).run(r, th_M, th_L)
            got32 = single.torques([f"row {index}", *steps(r, th_M, th_L)])
            assert np.array_equal(got32, np.array(want32, dtype=float))
            plant = table.plant.with_values(J_L=row.J_L_range[1])
            if closed_loop(ctrl, plant, impl).is_stable:
                run = simulate(
                    ctrl, plant, impl, builtin_scenario("tracking", impl.sample_time, 1.0)
                )
                got = harness.torques([f"row {index}", *steps(run.r, run.theta_M, run.theta_L)])
                want = DriveController(ctrl, impl).run(run.r, run.theta_M, run.theta_L)
                assert np.array_equal(got, np.array(want))
            N = 2000
            closed = _step_response_with(ctrl, impl, (1e-3, 2e-2, 5e-4), N)
            got = harness.torques([f"row {index}", *steps([1e-3] * N, [2e-2] * N, [5e-4] * N)])
            assert np.max(np.abs(got - closed)) <= 1e-11 * np.max(np.abs(closed))
            arguments = hexes(ctrl.omega_C, ctrl.omega_Q or 1.0, ctrl.nominal.J_L)
            assert _gains(harness, f"row {index}") == _gains(harness, f"design {arguments}")


@pytest.mark.slow
def test_the_tuned_default_knee_end_to_end(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``srcdob tune`` then ``srcdob codegen`` on the built-in study: every row and the
    baseline on the paper's true plant (J_L = 2 J_Ln) through the full scenarios, the real
    bin 3 → bin 4 switch (bumpless, each row designed at its own nominal J_L), the interpolating
    schedule, codegen.json."""
    import json

    from srcdob.optimise.tables import from_json

    assert main(["tune", "--out", str(tmp_path / "tune")]) == 0
    gains = tmp_path / "tune" / "gains.json"
    assert main(["codegen", "--gains", str(gains), "--out", str(tmp_path / "code")]) == 0
    capsys.readouterr()
    table = from_json(gains.read_text())
    files = {p.name: p.read_text() for p in (tmp_path / "code").iterdir() if p.is_file()}
    files.pop(".srcdob-output", None)
    designs = designs_of(table)
    harnesses = {
        d.tag: Harness(
            files,
            d.tag,
            tmp_path / d.tag,
            scheduled=d.schedule is not None,
            src=d.controller == "src+srcdob",
        )
        for d in designs
    }
    plant = KNEE.with_values(J_L=0.2)
    for design in designs:
        for index, row in enumerate(design.rows):
            for name in ("motor-step", "load-step", "tracking"):
                # the step-by-step path (the controller's difference equations and the plant
                # stepped sample by sample, as on the drive): the default linear path, a lifted
                # recursion, equals it to rounding but not step for step, and an open-loop
                # replay through these gains integrates the difference (3.7e-7 of the largest
                # torque on the load step, 2.4e-4 on the tracking cycle, measured)
                sc = builtin_scenario(name, 1e-4)
                run = simulate(row.controller, plant, IMPL, sc, step_by_step=True)
                got = harnesses[design.tag].torques(
                    [f"row {index}", *steps(run.r, run.theta_M, run.theta_L)]
                )
                want = DriveController(row.controller, IMPL).run(run.r, run.theta_M, run.theta_L)
                assert np.array_equal(got, np.array(want)), (design.tag, index, name)
                error = np.max(np.abs(got[:-1] - run.T_M[1:])) / np.max(np.abs(run.T_M))
                # the generated controller against the closed-loop simulation, relative to the
                # largest torque: rounding, amplified by the bins' gains (k_p ≈ 1.5e6 1/s² at
                # ω_C ≈ 717 rad/s since the design goals; 1.4e-9 measured)
                assert error < (2e-5 if name == "tracking" else 1e-8), (design.tag, index, name)
    own = designs[0]
    bins = [row.controller for row in own.rows]
    sc = builtin_scenario("tracking", 1e-4)
    run = simulate(bins[3], plant, IMPL, sc, switches=[(2.0, bins[4])])
    k = int(np.searchsorted(sc.t, 2.0 - 0.5e-4))
    script = ["row 3", *steps(run.r[:k], run.theta_M[:k], run.theta_L[:k]), "switch-row 4"]
    got = harnesses[own.tag].torques(script + steps(run.r[k:], run.theta_M[k:], run.theta_L[k:]))
    assert np.array_equal(got[:-1], run.T_M[1:])
    old = DriveController(bins[3], IMPL).run(
        run.r[: k + 1], run.theta_M[: k + 1], run.theta_L[: k + 1]
    )
    assert abs(got[k] - old[k]) < 1e-12 * np.max(np.abs(got))  # the torque continues
    schedule = own.schedule
    assert schedule is not None
    study = study_of(table)
    for J in np.geomspace(0.03, 0.5, 15):
        got_gains = _gains(harnesses[own.tag], f"sched {hexes(float(J))}")
        assert got_gains == _python_gains(schedule.controller_at(study, float(J)))
    data = json.loads(files["codegen.json"])
    rows = data["single_precision_margins"]
    assert len(rows) == 3 * sum(len(d.rows) for d in designs)
    assert all(r["stable"] and r["stable_single"] for r in rows)
    assert max(abs(r["Ms_single"] / r["Ms"] - 1) for r in rows) < 1e-5
