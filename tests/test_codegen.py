"""Tests of srcdob codegen: the generated C library, compiled and driven by tests/codegen_harness.c.

The C controller is compared with the Python controller (:class:`srcdob.runtime.DriveController`,
the block description stepped on numbers) on the sampled signals of srcdob's simulations, with
the analysed closed loop (:func:`srcdob.simulate.simulate`, the controller's state space), with
an independent closed form of the step responses written here (exact rational arithmetic), and
in single precision with the same controller in ``numpy.float32``.
"""

from __future__ import annotations

import functools
import math
import re
import shutil
import subprocess
from collections.abc import Iterable, Sequence
from dataclasses import replace
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from srcdob.cli import main
from srcdob.controllers import Controller, make_controller
from srcdob.digital import ControllerParameters, controller_program, difference_equations
from srcdob.errors import InputError
from srcdob.loops import closed_loop
from srcdob.margins import margins
from srcdob.optimise.tables import DifferenceEquation, GainRow, GainTable, gain_fields, to_json
from srcdob.params import Implementation, TwoInertiaParams, knee_params
from srcdob.plant import plant_ss, zoh
from srcdob.precision import single_precision
from srcdob.reports.codegen import designs_of, generate
from srcdob.reports.codegen.designs import scheduled_design, study_of
from srcdob.runtime import DriveController, select_row
from srcdob.simulate import Scenario, builtin_scenario, simulate

CC = shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
HARNESS = Path(__file__).with_name("codegen_harness.c")
KNEE = knee_params()
IMPL = Implementation()
# the tuned knee of `srcdob tune` (README "What the default study gives"): the robust design,
# two schedule bins far apart (a switch between them is a hard case) and the PID+DOB baseline
ROBUST = (65.4524880896181, 483.25947306194143)
BIN_1 = (712.7338, 781.2416)
BIN_2 = (57.45385, 3399.379)
PID_DOB = (48.57434377749017, 878.8381278436186)
EDGE = math.sqrt(0.05 * 0.3)
SCHEDULED = {  # meta.scheduled of that run (the coefficients; the check table is not needed)
    "controller": "src+srcdob",
    "J_L_range": [0.05, 0.3],
    "center": 0.1224744871391589,
    "half_span": 0.8958797346140275,
    "degree": 2,
    "omega_C_coefficients": [6.570861987757129, 0.017240447397234616, -0.0007449889101967919],
    "omega_Q_coefficients": [6.65624288304415, -0.05303467850540099, 0.0006228625812345113],
    "omega_C_bounds": [31.41592653589793, 1256.6370614359173],
    "omega_Q_bounds": [62.83185307179586, 9424.77796076938],
    "b_mn_zero": True,
    "meets_constraints": True,
    "violations": [],
}


# ---------------------------------------------------------------------------------------------
# test data: gain tables built here, their robustness fields from srcdob.margins at the ends


def _row(ctrl: Controller, impl: Implementation, rng: tuple[float, float]) -> GainRow:
    ends = [margins(ctrl, ctrl.nominal.with_values(J_L=J), impl) for J in rng]
    modes = [
        m for J in rng for m in closed_loop(ctrl, ctrl.nominal.with_values(J_L=J), impl).modes()
    ]
    stable = all(m.stable for m in ends)
    finite = [m for m in modes if math.isfinite(m.decay_rate)]
    blocks = difference_equations(ctrl, impl)["blocks"]
    return GainRow(
        J_L_range=rng,
        **gain_fields(ctrl, impl.sample_time),
        stable=stable,
        objective=1.0,
        worst_disk_margin=min(m.disk_margin for m in ends),
        worst_disk_margin_J_L=rng[0],
        worst_Ms=max(m.Ms for m in ends),
        worst_Ms_J_L=rng[0],
        worst_gain_margin_dB=min(m.gain_margin_abs_dB for m in ends),
        worst_gain_margin_J_L=rng[0],
        worst_phase_margin_deg=min(m.phase_margin_deg for m in ends),
        worst_phase_margin_J_L=rng[0],
        worst_decay_rate=min(m.decay_rate for m in finite),
        worst_decay_rate_J_L=rng[0],
        worst_damping=min(m.damping for m in finite),
        worst_damping_J_L=rng[0],
        binding="none",
        binding_J_L=None,
        difference_equations={
            k: DifferenceEquation(b=tuple(v["b"]), a=tuple(v["a"])) for k, v in blocks.items()
        },
    )


def make_table(
    *,
    plant: TwoInertiaParams = KNEE,
    impl: Implementation = IMPL,
    controller: str = "src+srcdob",
    rows: Sequence[tuple[tuple[float, float], float, tuple[float, float]]] = (
        ((0.05, 0.3), 0.1, ROBUST),
        ((0.05, EDGE), math.sqrt(0.05 * EDGE), BIN_1),
        ((EDGE, 0.3), math.sqrt(EDGE * 0.3), BIN_2),
    ),
    scheduled: dict[str, Any] | None = SCHEDULED,
    baseline: tuple[str, tuple[float, float]] | None = ("pid+dob", PID_DOB),
    b_mn_zero: bool = True,
) -> GainTable:
    """A gain table as ``srcdob tune`` writes it, from given designs."""
    observer = controller in ("src+srcdob", "pid+dob")
    built = []
    for rng, J_Ln, (wC, wQ) in rows:
        ctrl = make_controller(
            controller, plant.with_values(J_L=J_Ln), wC, wQ if observer else None, b_mn_zero
        )
        built.append(_row(ctrl, impl, rng))
    meta: dict[str, Any] = {
        "study": "test",
        "tuning": {"b_mn_zero": b_mn_zero},
        "rows": ["robust design for the whole range"]
        + [f"schedule bin {i}" for i in range(1, len(rows))],
    }
    if scheduled is not None:
        meta["scheduled"] = scheduled
    if baseline is not None:
        name, (wC, wQ) = baseline
        meta["comparison"] = [
            {
                "label": f"tuned {name} (same constraints)",
                "controller": name,
                "omega_C": wC,
                "omega_Q": wQ,
            }
        ]
    lo = min(r[0][0] for r in rows)
    hi = max(r[0][1] for r in rows)
    return GainTable(plant, {"J_L": (lo, hi)}, impl, controller, tuple(built), meta)


@functools.cache
def knee_table() -> GainTable:
    return make_table()


# ---------------------------------------------------------------------------------------------
# building and running the harness


@functools.cache
def _sanitizers() -> tuple[str, ...]:
    """``-fsanitize=address,undefined`` where this compiler and system run it."""
    import tempfile

    flags = ("-fsanitize=address,undefined",)
    with tempfile.TemporaryDirectory() as folder:
        src, exe = Path(folder) / "probe.c", Path(folder) / "probe"
        src.write_text("int main(void) { return 0; }\n")
        try:
            command = [CC or "cc", *flags, str(src), "-o", str(exe)]
            built = subprocess.run(command, capture_output=True, check=False)
            ok = (
                built.returncode == 0
                and subprocess.run([str(exe)], capture_output=True, check=False).returncode == 0
            )
        except OSError:
            ok = False
    return flags if ok else ()


def _write(library_files: dict[str, str] | Any, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in dict(library_files).items():
        (folder / name).write_text(text, encoding="utf-8")


class Harness:
    """tests/codegen_harness.c compiled with one controller of a generated library."""

    def __init__(self, files: Any, design_tag: str, folder: Path, *, single: bool = False,
                 prefix: str = "srcdob", scheduled: bool = False, src: bool = True,
                 observer: bool = True) -> None:  # fmt: skip
        _write(files, folder)
        (folder / "harness_include.h").write_text(
            f'#include "{prefix}_{design_tag}.h"\n#include "{prefix}_delay.h"\n'
        )
        shutil.copy(HARNESS, folder / HARNESS.name)
        defines = [f"-DPREFIX={prefix}", f"-DTAG={design_tag}"]
        defines += ["-DHAS_SCHEDULE"] * scheduled + ["-DSRC_FAMILY"] * src
        defines += ["-DOBSERVER"] * observer + [f"-D{prefix.upper()}_USE_FLOAT"] * single
        sources = [str(p) for p in sorted(folder.glob("*.c")) if p.name != "example_isr.c"]
        self.exe = folder / "harness"
        command = [CC or "cc", *FLAGS, "-O1", *_sanitizers(), *defines, *sources, "-o",
                   str(self.exe), "-lm"]  # fmt: skip
        built = subprocess.run(command, capture_output=True, text=True, check=False)
        assert built.returncode == 0, built.stderr

    def run(self, script: Sequence[str]) -> list[str]:
        done = subprocess.run(
            [str(self.exe)],
            input="\n".join(script) + "\n",
            capture_output=True,
            text=True,
            check=False,
        )
        assert done.returncode == 0, done.stderr
        assert not done.stderr, done.stderr
        return done.stdout.split("\n")[:-1]

    def torques(self, script: Sequence[str]) -> np.ndarray:
        return np.array([float.fromhex(line) for line in self.run(script)])


def hexes(*values: float) -> str:
    return " ".join(float(v).hex() for v in values)


def steps(r: Iterable[float], th_M: Iterable[float], th_L: Iterable[float]) -> list[str]:
    lines = [hexes(a, b, c) for a, b, c in zip(r, th_M, th_L, strict=True)]
    return [f"steps {len(lines)}", *lines]


def _harness(tmp: Path, tag: str = "src_srcdob", single: bool = False) -> Harness:
    table = knee_table()
    files = generate(table, check=False).files
    src = tag.startswith("src")
    return Harness(files, tag, tmp / f"{tag}-{int(single)}", single=single,
                   scheduled=tag == "src_srcdob", src=src)  # fmt: skip


@pytest.fixture(scope="module")
def harness_double(tmp_path_factory: pytest.TempPathFactory) -> Harness:
    return _harness(tmp_path_factory.mktemp("double"))


@pytest.fixture(scope="module")
def harness_single(tmp_path_factory: pytest.TempPathFactory) -> Harness:
    return _harness(tmp_path_factory.mktemp("single"), single=True)


@pytest.fixture(scope="module")
def harness_pid(tmp_path_factory: pytest.TempPathFactory) -> Harness:
    return _harness(tmp_path_factory.mktemp("pid"), tag="pid_dob")


def _controllers() -> dict[str, tuple[str, int, Controller]]:
    """label → (harness tag, row index, controller) of every design of the knee table."""
    out = {}
    for design in designs_of(knee_table()):
        for index, row in enumerate(design.rows):
            out[f"{design.tag}-{index}"] = (design.tag, index, row.controller)
    return out


def _scenario(name: str, duration: float) -> Scenario:
    if name == "saturating":
        t = np.arange(round(duration / 1e-4) + 1, dtype=float) * 1e-4
        d_L = np.where((t >= 0.1) & (t < 0.4), 150.0, 0.0)
        return Scenario(name, t, np.zeros(t.size), np.zeros(t.size), d_L)
    return builtin_scenario(name, IMPL.sample_time, duration)


# ---------------------------------------------------------------------------------------------
# the code


def test_generated_files_compile_warning_free_in_double_and_float(tmp_path: Path) -> None:
    library = generate(knee_table(), check=False)
    _write(library.files, tmp_path)
    for name in library.names():
        if not name.endswith(".c"):
            continue
        for extra in ([], ["-DSRCDOB_USE_FLOAT"]):
            done = subprocess.run(
                [CC or "cc", *FLAGS, *extra, "-c", name, "-o", f"{name}.o"],
                cwd=tmp_path, capture_output=True, text=True, check=False,
            )  # fmt: skip
            assert done.returncode == 0, (name, extra, done.stderr)
    assert {"example_isr.c", "srcdob_src_srcdob.c", "srcdob_pid_dob_gains.c"} <= set(
        library.names()
    )


def test_generated_code_is_ascii_without_allocation_recursion_or_global_state() -> None:
    library = generate(knee_table(), check=False)
    for name, text in library.files.items():
        if name.endswith((".md", ".json")):
            continue
        assert text.isascii(), name
        assert not re.search(r"\b(malloc|calloc|realloc|free|alloca)\s*\(", text), name
        if name == "example_isr.c":  # the user's code: it holds the joint's state
            continue
        code = re.sub(r"/\*.*?\*/", "", text, flags=re.DOTALL)
        # file-scope data is only const tables; "static" only on functions
        for line in code.split("\n"):
            if line.startswith("static "):
                assert "(" in line, (name, line)
            if re.match(r"^[A-Za-z_][\w ]*\s+\w+\s*(\[.*\])?\s*(=|;)", line) and "(" not in line:
                assert line.startswith(("const ", "typedef", "extern const")), (name, line)
        # no function calls itself
        for match in re.finditer(r"^\S.*?\b(\w+)\(([^;{]*)\)\s*\n\{(.*?)\n\}", code, re.S | re.M):
            fname, body = match.group(1), match.group(3)
            assert not re.search(rf"\b{fname}\s*\(", body), (name, fname)


def test_every_equation_of_the_program_is_a_statement_in_order() -> None:
    """compute() and step() are the block description, equation by equation."""
    library = generate(knee_table(), check=False)
    for design in library.designs:
        par = ControllerParameters.of(design.rows[0].controller, IMPL)
        program = controller_program(par)
        code = library.files[f"srcdob_{design.tag}.c"]
        compute = code[code.index("static void compute") : code.index("static void match")]
        found = [m.group(1) for m in re.finditer(r"^    sig->(\w+) =", compute, re.M)]
        assert found == [eq.target for eq in program.signal_equations]
        step = code[code.index(f"srcdob_{design.tag}_step(") :]
        updated = [m.group(1) for m in re.finditer(r"s->x\.(\w+) =", step)]
        assert updated == [eq.target for eq in program.updates]


def test_generation_is_deterministic_and_takes_a_prefix(tmp_path: Path) -> None:
    table = knee_table()
    a, b = generate(table, check=False), generate(table, check=False)
    assert a.files == b.files
    knee = generate(table, prefix="knee", check=False)
    assert {"knee_src_srcdob.c", "knee_real.h"} <= set(knee.files)
    assert not re.search(r"\bsrcdob_|\bSRCDOB_", knee.files["knee_src_srcdob.c"].split("*/", 1)[1])
    Harness(knee.files, "src_srcdob", tmp_path, prefix="knee", scheduled=True)
    for bad in ("9x", "a-b", "x" * 40, ""):
        with pytest.raises(InputError, match="prefix"):
            generate(table, prefix=bad, check=False)


def test_the_designs_are_the_rows_and_the_baseline() -> None:
    designs = designs_of(knee_table())
    assert [d.controller for d in designs] == ["src+srcdob", "pid+dob"]
    own, base = designs
    assert [r.controller.omega_C for r in own.rows] == [ROBUST[0], BIN_1[0], BIN_2[0]]
    assert own.schedule is not None
    assert own.first_bin == 1
    assert base.rows[0].controller.omega_Q == PID_DOB[1]
    assert base.schedule is None
    assert base.rows[0].controller.nominal == KNEE


def test_a_row_whose_stored_blocks_disagree_is_refused() -> None:
    table = knee_table()
    row = table.rows[1]
    bad = dict(row.difference_equations)
    bad["Q"] = DifferenceEquation(b=(0.0, 0.5), a=(1.0, -0.5))
    broken = replace(table, rows=(table.rows[0], replace(row, difference_equations=bad),
                                  table.rows[2]))  # fmt: skip
    with pytest.raises(InputError, match=r"rows\[1\]\.difference_equations\.Q"):
        designs_of(broken)


# ---------------------------------------------------------------------------------------------
# the torque, against the Python controller and the analysed loop


@pytest.mark.parametrize("scenario", ["motor-step", "load-step", "tracking"])
@pytest.mark.parametrize("label", list(_controllers()))
def test_double_torque_is_the_python_controllers_bit_for_bit(
    scenario: str, label: str, harness_double: Harness, harness_pid: Harness
) -> None:
    tag, index, ctrl = _controllers()[label]
    sc = _scenario(scenario, 1.5 if scenario == "tracking" else 1.0)
    run = simulate(ctrl, KNEE.with_values(J_L=0.2), IMPL, sc)
    harness = harness_double if tag == "src_srcdob" else harness_pid
    got = harness.torques([f"row {index}", *steps(run.r, run.theta_M, run.theta_L)])
    want = np.array(DriveController(ctrl, IMPL).run(run.r, run.theta_M, run.theta_L))
    assert np.array_equal(got, want)
    # the analysed loop computes the same torque in another order (its state space): the
    # sampled torque applied one sample later agrees to rounding amplified by the controller's
    # integrators, largest for the high-gain bin on the tracking cycle (see the README)
    peak = np.max(np.abs(run.T_M))
    error = np.max(np.abs(got[:-1] - run.T_M[1:])) / peak
    assert error < (1e-5 if scenario == "tracking" else 2e-9), error


def _exact_program(
    ctrl: Controller, r: np.ndarray, th_M: np.ndarray, th_L: np.ndarray
) -> list[float]:
    """The torques of the block description evaluated with 50 significant digits (mpmath):
    the same numbers and inputs, without the rounding of double precision."""
    import mpmath

    program = controller_program(ControllerParameters.of(ctrl, IMPL))
    with mpmath.workdps(50):
        numbers = {name: mpmath.mpf(float(program.number(name))) for name in program.number_names()}
        state = dict.fromkeys(program.states, mpmath.mpf(0))
        out = []
        for a, b, c in zip(r, th_M, th_L, strict=True):
            inputs = {
                "r": mpmath.mpf(float(a)),
                "theta_M": mpmath.mpf(float(b)),
                "theta_L": mpmath.mpf(float(c)),
            }
            values: dict[str, Any] = {}

            def value(
                name: str,
                values: dict[str, Any] = values,
                inputs: dict[str, Any] = inputs,
                state: dict[str, Any] = state,
            ) -> Any:
                if name in values:
                    return values[name]
                return state[name] if name in state else inputs[name]

            for eq in program.signal_equations:
                values[eq.target] = eq.evaluate(value, numbers.__getitem__)
            out.append(float(values["T_M"]))
            state = {eq.target: eq.evaluate(value, numbers.__getitem__) for eq in program.updates}
    return out


@pytest.mark.parametrize("label", list(_controllers()))
def test_the_c_torque_is_closer_to_exact_arithmetic_than_the_analysed_loops(
    label: str, harness_double: Harness, harness_pid: Harness
) -> None:
    """On a load step, the C torque (the program's order) is within 1e-12 of the peak from
    the program evaluated with 50 digits (measured: 1e-15 to 7e-13, the high-gain bin the
    largest), and no farther than the state-space simulation's torque is (5e-14 to 1.4e-12)."""
    tag, index, ctrl = _controllers()[label]
    t = np.arange(600, dtype=float) * 1e-4
    sc = Scenario("short", t, np.zeros(t.size), np.zeros(t.size), np.where(t >= 0.01, 120.0, 0.0))
    run = simulate(ctrl, KNEE.with_values(J_L=0.2), IMPL, sc)
    harness = harness_double if tag == "src_srcdob" else harness_pid
    got = harness.torques([f"row {index}", *steps(run.r, run.theta_M, run.theta_L)])
    exact = np.array(_exact_program(ctrl, run.r, run.theta_M, run.theta_L))
    peak = np.max(np.abs(exact))
    c_error = np.max(np.abs(got - exact)) / peak
    loop_error = np.max(np.abs(run.T_M[1:] - exact[:-1])) / peak
    assert c_error < 1e-12
    assert c_error <= loop_error


def _step_response(ctrl: Controller, R: float, M: float, L: float, N: int) -> list[Fraction]:
    return _step_response_exact(ctrl, IMPL, (R, M, L), N)


def _step_response_with(
    ctrl: Controller, impl: Implementation, steps: tuple[float, float, float], N: int
) -> np.ndarray:
    return np.array([float(v) for v in _step_response_exact(ctrl, impl, steps, N)])


def _step_response_exact(
    ctrl: Controller, impl: Implementation, steps: tuple[float, float, float], N: int
) -> list[Fraction]:
    """The torque for steps r = R, θ_M = M, θ_L = L at k = 0 from rest, in closed form.

    Written from the README's equations, not from srcdob's code: with e_M = nR − M and
    e_L = R − L constant, the SRC integral is I_SRC[k] = T_s k (β e_M + δ e_L), so
    e[k] = E0 + E1 k (e = e_SRC = α e_M + γ e_L + I_SRC, or e_M for PID+DOB); the velocity
    estimates are (step)/T_s at k = 0 and 0 after, so the momentum is
    p[k] = (α M + γ L)/T_s·[k = 0] + β M + δ L (SRCDOB) or J_t M/T_s·[k = 0] (DOB).
    C_FB gives y[k] = k_p e[k] + k_i T_s Σ_{j<k} e[j] + k_d (e[k] − e[k−1])/T_s, and the
    velocity-form observer T = y/(1 − Q) − w p with 1 − Q = (1 − z⁻¹)/(1 − a z⁻¹) gives
    T[k] = S[k] − a S[k−1] − w p[k], S[k] = Σ_{j≤k} y[j], in sums of powers of k.
    """
    F = Fraction
    R, M, L = steps
    n, Ts = F(ctrl.nominal.n), F(impl.sample_time)
    kp, ki, kd = F(ctrl.kp), F(ctrl.ki), F(ctrl.kd)
    omega_Q = float(ctrl.omega_Q or 0.0)
    a = F(math.exp(-omega_Q * impl.sample_time))
    # the observer gain: ω_Q, or (1 − a)/T_s for the matched form (README)
    w = F(-math.expm1(-omega_Q * impl.sample_time) / impl.sample_time) if (
        impl.observer == "matched") else F(omega_Q)  # fmt: skip
    e_M, e_L = n * F(R) - F(M), F(R) - F(L)
    if ctrl.alpha is not None:
        al, be, ga, de = (
            F(float(x or 0.0)) for x in (ctrl.alpha, ctrl.beta, ctrl.gamma, ctrl.delta)
        )
        E0, E1 = al * e_M + ga * e_L, Ts * (be * e_M + de * e_L)
        p0, p1 = (al * F(M) + ga * F(L)) / Ts, be * F(M) + de * F(L)
    else:
        E0, E1 = e_M, F(0)
        p0, p1 = F(ctrl.nominal.rigid_inertia) * F(M) / Ts, F(0)

    def S(k: int) -> Fraction:  # Σ_{j=0..k} y[j]
        if k < 0:
            return F(0)
        sum_e = E0 * (k + 1) + E1 * F(k * (k + 1), 2)
        sum_I = Ts * (E0 * F(k * (k + 1), 2) + E1 * F((k + 1) * k * (k - 1), 6))
        return kp * sum_e + ki * sum_I + kd * (E0 + E1 * k) / Ts

    return [S(k) - a * S(k - 1) - w * (p0 * (k == 0) + p1) for k in range(N)]


@pytest.mark.parametrize(
    ("R", "M", "L"), [(1e-3, 0, 0), (0, 1e-2, 0), (0, 0, 1e-3), (2e-3, 0.1, 5e-4)],
    ids=["reference", "motor", "load", "all"],
)  # fmt: skip
@pytest.mark.parametrize("label", ["src_srcdob-0", "src_srcdob-2", "pid_dob-0"])
def test_step_responses_equal_the_closed_form(
    label: str, R: float, M: float, L: float, harness_double: Harness, *, harness_pid: Harness
) -> None:
    tag, index, ctrl = _controllers()[label]
    N = 3000
    harness = harness_double if tag == "src_srcdob" else harness_pid
    got = harness.torques([f"row {index}", *steps([R] * N, [M] * N, [L] * N)])
    exact = np.array([float(v) for v in _step_response(ctrl, R, M, L, N)])
    assert np.max(np.abs(got - exact)) <= 1e-12 * np.max(np.abs(exact))


# ---------------------------------------------------------------------------------------------
# single precision


@pytest.mark.parametrize("scenario", ["load-step", "tracking"])
@pytest.mark.parametrize("index", [0, 1])
def test_float_build_is_the_float32_controller_bit_for_bit(
    scenario: str, index: int, harness_single: Harness
) -> None:
    ctrl = _controllers()[f"src_srcdob-{index}"][2]
    run = simulate(ctrl, KNEE.with_values(J_L=0.1), IMPL, _scenario(scenario, 1.0))
    got = harness_single.torques([f"row {index}", *steps(run.r, run.theta_M, run.theta_L)])
    program = single_precision(controller_program(ControllerParameters.of(ctrl, IMPL)))
    want = DriveController(program, IMPL, real=np.float32).run(run.r, run.theta_M, run.theta_L)
    assert np.array_equal(got, np.array(want, dtype=float))


def _loop_script(index: int, plant: TwoInertiaParams, sc: Scenario) -> list[str]:
    pd = zoh(plant_ss(plant), IMPL.sample_time)
    return [
        f"row {index}",
        f"loop {sc.t.size}",
        hexes(*pd.A.ravel()),
        hexes(*pd.B.ravel()),
        *(hexes(a, b, c) for a, b, c in zip(sc.r, sc.d_M, sc.d_L, strict=True)),
    ]


def _loop(harness: Harness, script: list[str]) -> np.ndarray:
    return np.array([[float.fromhex(x) for x in line.split()] for line in harness.run(script)])


@pytest.mark.parametrize("scenario", ["load-step", "tracking"])
@pytest.mark.parametrize("index", [0, 1, 2])
def test_closed_loop_with_the_c_controller(
    scenario: str, index: int, harness_double: Harness, harness_single: Harness
) -> None:
    """The C controller in the loop (plant in double, the delay line of the library): in
    double it is the analysed loop; in float the load angle stays within 1 µrad of it and the
    tracking error statistics within 1 %."""
    ctrl = _controllers()[f"src_srcdob-{index}"][2]
    plant = KNEE.with_values(J_L=0.2)
    sc = _scenario(scenario, 1.5)
    ref = simulate(ctrl, plant, IMPL, sc)
    script = _loop_script(index, plant, sc)
    double, single = _loop(harness_double, script), _loop(harness_single, script)
    assert np.max(np.abs(double[:, 1] - ref.theta_L)) < 1e-12
    assert np.max(np.abs(double[:, 2] - ref.T_M)) < 1e-9 * np.max(np.abs(ref.T_M))
    assert np.max(np.abs(single[:, 1] - ref.theta_L)) < 1e-6
    rms = float(np.sqrt(np.mean((sc.r - single[:, 1]) ** 2)))
    assert rms == pytest.approx(ref.rms_error, rel=1e-2)
    emulated = simulate(ctrl, plant, IMPL, sc, single_precision=True)
    assert np.max(np.abs(emulated.theta_L - single[:, 1])) < 1e-6


# ---------------------------------------------------------------------------------------------
# switching, limits, start, schedules


def test_bin_switch_is_bumpless_and_the_python_switch(harness_double: Harness) -> None:
    """Bin 1 (ω_C = 713 rad/s) to bin 2 (ω_C = 57 rad/s) during the tracking cycle."""
    rows = [_controllers()[f"src_srcdob-{i}"][2] for i in range(3)]
    plant = KNEE.with_values(J_L=EDGE)
    sc = _scenario("tracking", 1.5)
    run = simulate(rows[1], plant, IMPL, sc, switches=[(1.0, rows[2])])
    k = int(np.searchsorted(sc.t, 1.0 - 0.5e-4))
    script = ["row 1", *steps(run.r[:k], run.theta_M[:k], run.theta_L[:k]), "switch-row 2"]
    script += steps(run.r[k:], run.theta_M[k:], run.theta_L[k:])
    got = harness_double.torques(script)
    assert np.array_equal(got[:-1], run.T_M[1:])  # the simulation's applied torque
    # continuity: at the switch the new gains give the old gains' torque
    old = harness_double.torques(["row 1", *steps(run.r[: k + 1], run.theta_M[: k + 1],
                                                  run.theta_L[: k + 1])])  # fmt: skip
    assert abs(got[k] - old[k]) <= 1e-12 * np.max(np.abs(got))
    assert abs(got[k] - got[k - 1]) < 3 * np.max(np.abs(np.diff(got[k - 50 : k])))


def test_switch_with_the_schedule_at_a_new_J_L(harness_double: Harness) -> None:
    design = scheduled_design({"scheduled": SCHEDULED}, "src+srcdob")
    assert design is not None
    study = study_of(knee_table())
    first, then = design.controller_at(study, 0.1), design.controller_at(study, 0.25)
    drive = DriveController(first, IMPL)
    sc = _scenario("tracking", 1.0)
    run = simulate(first, KNEE.with_values(J_L=0.25), IMPL, sc)
    k = 5000
    want = drive.run(run.r[:k], run.theta_M[:k], run.theta_L[:k])
    drive.switch(then)
    want += drive.run(run.r[k:], run.theta_M[k:], run.theta_L[k:])
    script = [f"sched {hexes(0.1)}", *steps(run.r[:k], run.theta_M[:k], run.theta_L[:k])]
    script += [f"switch-sched {hexes(0.25)}", *steps(run.r[k:], run.theta_M[k:], run.theta_L[k:])]
    assert np.array_equal(harness_double.torques(script), np.array(want))


@pytest.mark.parametrize("anti_windup", [True, False])
def test_saturating_run(anti_windup: bool, harness_double: Harness) -> None:
    """A load step needing 1.25 N·m against a 0.8 N·m limit for 0.3 s."""
    ctrl = _controllers()["src_srcdob-0"][2]
    limited = replace(IMPL, torque_limit=0.8)
    sc = _scenario("saturating", 1.5)
    run = simulate(ctrl, KNEE.with_values(J_L=0.2), limited, sc, anti_windup=anti_windup)
    script = ["row 0", f"limit {hexes(0.8)} {int(anti_windup)}"]
    got = harness_double.torques(script + steps(run.r, run.theta_M, run.theta_L))
    drive = DriveController(ctrl, limited, anti_windup=anti_windup)
    assert np.array_equal(got, np.array(drive.run(run.r, run.theta_M, run.theta_L)))
    assert np.max(np.abs(got)) == 0.8
    if not anti_windup:  # simulate's nonlinear path without the option: the state space
        assert np.max(np.abs(got[:-1] - run.T_M[1:])) < 1e-9
    else:  # the drive path of simulate, and the windup the option removes
        assert np.array_equal(got[:-1], run.T_M[1:])
        legacy = simulate(ctrl, KNEE.with_values(J_L=0.2), limited, sc)
        after = sc.t > 0.4
        assert np.max(np.abs(run.e_L[after])) < 0.2 * np.max(np.abs(legacy.e_L[after]))


def test_reset_starts_at_the_samples_without_a_kick(harness_double: Harness) -> None:
    ctrl = _controllers()["src_srcdob-0"][2]
    th_L, th_M, torque = 0.7, 0.7 * 120 + 0.01, 0.3
    script = ["row 0", f"reset {hexes(th_L, th_M, th_L, torque)}", *steps([th_L] * 5, [th_M] * 5,
                                                                         [th_L] * 5)]  # fmt: skip
    got = harness_double.torques(script)
    drive = DriveController(ctrl, IMPL)
    drive.reset(th_L, th_M, th_L, torque)
    want = drive.run([th_L] * 5, [th_M] * 5, [th_L] * 5)
    assert np.array_equal(got, np.array(want))
    assert got[0] == pytest.approx(torque, rel=1e-12)
    assert drive.signals["omega_M_hat"] == 0.0


def _gains(harness: Harness, command: str) -> dict[str, float]:
    lines = harness.run([command, "gains"])
    return {k: float.fromhex(v) for k, v in (line.split() for line in lines[:-1])}


def _python_gains(ctrl: Controller) -> dict[str, float]:
    program = controller_program(ControllerParameters.of(ctrl, IMPL))
    out = {
        k: float(program.number(k)) for k in program.number_names() if k not in ("n", "sample_time")
    }
    out |= {"omega_C": ctrl.omega_C, "J_L_nominal": ctrl.nominal.J_L}
    if ctrl.omega_Q is not None:
        out["omega_Q"] = ctrl.omega_Q
    return out


@pytest.mark.parametrize("J_L", [0.01, 0.05, 0.0731, 0.1, 0.1225, 0.2, 0.3, 0.9])
def test_interpolating_schedule_in_c_is_the_python_schedule(
    J_L: float, harness_double: Harness
) -> None:
    design = scheduled_design({"scheduled": SCHEDULED}, "src+srcdob")
    assert design is not None
    ctrl = design.controller_at(study_of(knee_table()), J_L)
    assert _gains(harness_double, f"sched {hexes(J_L)}") == _python_gains(ctrl)


def test_design_reproduces_every_row(harness_double: Harness, harness_pid: Harness) -> None:
    for label, (tag, index, ctrl) in _controllers().items():
        harness = harness_double if tag == "src_srcdob" else harness_pid
        stored = _gains(harness, f"row {index}")
        designed = _gains(
            harness, f"design {hexes(ctrl.omega_C, ctrl.omega_Q or 1.0, ctrl.nominal.J_L)}"
        )
        assert stored == designed == _python_gains(ctrl), label


def test_bin_selection_is_the_python_rule(harness_double: Harness) -> None:
    table = knee_table()
    ranges = [r.J_L_range for r in table.rows[1:]]
    rng = np.random.default_rng(7)
    script, want = [], []
    for _ in range(200):
        J = float(np.exp(rng.uniform(np.log(0.02), np.log(0.5))))
        current = int(rng.integers(-1, 4))
        h = float(rng.choice([0.0, 0.02, 0.2]))
        script.append(f"bin {hexes(J)} {current} {hexes(h)}")
        cur = current - 1 if 1 <= current <= len(ranges) else None
        want.append(1 + select_row(ranges, J, cur, h))
    assert [int(x) for x in harness_double.run(["row 0", *script])] == want


# ---------------------------------------------------------------------------------------------
# the command


def test_codegen_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gains = tmp_path / "gains.json"
    gains.write_text(to_json(knee_table()), encoding="utf-8")
    out = tmp_path / "code"
    assert main(["codegen", "--gains", str(gains), "--out", str(out), "--no-check"]) == 0
    written = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert written == sorted(generate(knee_table(), check=False, source="gains.json",
                                      digest=None).names())  # fmt: skip
    text = (out / "srcdob_src_srcdob.c").read_text()
    import hashlib

    assert hashlib.sha256(gains.read_bytes()).hexdigest() in text
    assert "src+srcdob: 3 gain sets" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--gains", "{missing}"], "--gains"),
        (["--gains", "{csv}"], "--gains"),
        (["--gains", "{json}", "--prefix", "1st"], "--prefix"),
    ],
)
def test_codegen_command_refuses_bad_input(
    args: list[str], field: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "gains.csv").write_text("J_L_lo,J_L_hi\n0.05,0.3\n")
    (tmp_path / "gains.json").write_text(to_json(knee_table()))
    paths = {"missing": tmp_path / "nope.json", "csv": tmp_path / "gains.csv",
             "json": tmp_path / "gains.json"}  # fmt: skip
    argv = [a.format(**paths) for a in args]
    out = tmp_path / "code"
    assert main(["codegen", *argv, "--out", str(out), "--no-check"]) == 2
    err = capsys.readouterr().err.strip().split("\n")
    assert len(err) == 1
    assert field in err[0]
    assert "Traceback" not in err[0]
    assert not out.exists()


def test_codegen_does_not_overwrite_a_foreign_folder(tmp_path: Path) -> None:
    (tmp_path / "gains.json").write_text(to_json(knee_table()))
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["codegen", "--gains", str(tmp_path / "gains.json"), "--out", str(out)]) == 2
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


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
    bin 3 → bin 4 switch (ω_C 717 → 57 rad/s), the interpolating schedule, codegen.json."""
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
                run = simulate(row.controller, plant, IMPL, builtin_scenario(name, 1e-4))
                got = harnesses[design.tag].torques(
                    [f"row {index}", *steps(run.r, run.theta_M, run.theta_L)]
                )
                want = DriveController(row.controller, IMPL).run(run.r, run.theta_M, run.theta_L)
                assert np.array_equal(got, np.array(want)), (design.tag, index, name)
                error = np.max(np.abs(got[:-1] - run.T_M[1:])) / np.max(np.abs(run.T_M))
                assert error < (2e-5 if name == "tracking" else 2e-9), (design.tag, index, name)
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


@pytest.mark.parametrize(
    ("meta", "field"),
    [
        ({"scheduled": {**SCHEDULED, "omega_C_coefficients": ["x"]}}, "omega_C_coefficients"),
        ({"scheduled": {**SCHEDULED, "center": -1.0}}, "meta.scheduled.center"),
        ({"scheduled": {**SCHEDULED, "omega_Q_coefficients": [1.0]}}, "omega_Q_coefficients"),
        ({"scheduled": {**SCHEDULED, "b_mn_zero": "yes"}}, "meta.scheduled.b_mn_zero"),
        (
            {
                "comparison": [
                    {
                        "label": "tuned pid+dob",
                        "controller": "pid+dob",
                        "omega_C": -3.0,
                        "omega_Q": 9.0,
                    }
                ]
            },
            "meta.comparison[0].omega_C",
        ),
    ],
)
def test_malformed_meta_is_an_error_naming_the_field(meta: dict[str, Any], field: str) -> None:
    table = knee_table()
    broken = replace(table, meta={**table.meta, **meta})
    with pytest.raises(InputError, match=re.escape(field)):
        designs_of(broken)


def test_an_infeasible_schedule_or_baseline_is_left_out() -> None:
    table = knee_table()
    meta = {**table.meta, "scheduled": {"infeasible": "no interpolating schedule: ..."},
            "comparison": [{"label": "tuned pid+dob", "controller": "pid+dob",
                            "infeasible": "best attempt ..."}]}  # fmt: skip
    (own,) = designs_of(replace(table, meta=meta))
    assert own.schedule is None


def test_stage_codegen_writes_a_folder_of_a_staged_output(tmp_path: Path) -> None:
    """As ``srcdob run`` would call it: DIR/codegen/, the gains file named by its digest."""
    import hashlib

    from srcdob.io import staged_output
    from srcdob.reports.codegen import stage_codegen

    table = knee_table()
    with staged_output(tmp_path / "run") as stage:
        stage.folder("tuning").write_text("gains.json", to_json(table))
        library = stage_codegen(stage.folder("codegen"), table, source="tuning/gains.json",
                                check=False)  # fmt: skip
    folder = tmp_path / "run" / "codegen"
    assert sorted(p.name for p in folder.iterdir() if p.name != ".srcdob-output") == sorted(
        library.about
    )
    digest = hashlib.sha256((tmp_path / "run" / "tuning" / "gains.json").read_bytes()).hexdigest()
    assert digest in (folder / "srcdob_study.h").read_text()
    assert "tuning/gains.json" in (folder / "README.md").read_text()
