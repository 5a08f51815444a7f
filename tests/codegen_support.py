"""The test data and the C harness of the codegen tests (tests/test_codegen*.py).

Gain tables built here (their robustness fields from srcdob.margins at the ends of each range),
the generated library compiled with tests/codegen_harness.c (:class:`Harness`), the knee's
designs, the test scenarios, and an independent closed form of the step responses (exact
rational arithmetic) the C torque is held to.
"""

from __future__ import annotations

import functools
import math
import shutil
import subprocess
from collections.abc import Iterable, Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from srcdob.controllers import Controller, make_controller
from srcdob.digital import ControllerParameters, controller_program, difference_equations
from srcdob.loops import closed_loop
from srcdob.margins import margins
from srcdob.optimise.tables import DifferenceEquation, GainRow, GainTable, gain_fields
from srcdob.params import Implementation, TwoInertiaParams, knee_params
from srcdob.reports.codegen import designs_of, generate
from srcdob.simulate import Scenario, builtin_scenario

CC = shutil.which("cc")
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
HARNESS = Path(__file__).with_name("codegen_harness.c")
KNEE = knee_params()
IMPL = Implementation()
# designs of the knee fixed here (those of `srcdob tune` under the classical objective
# "disturbance"): a robust design, two schedule bins far apart (a switch between them is a hard
# case) and a PID+DOB baseline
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
# an independent reference: the step responses in closed form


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


# ---------------------------------------------------------------------------------------------
# the numbers a controller holds, from the C library and from the block description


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
