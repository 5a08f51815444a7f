"""Tests of the linear path's lifted recursion (srcdob.simulate._lifted) against a step-by-step
recursion written here, ``x[k+1] = A x[k] + B u[k]``, run in extended precision (numpy's
``longdouble``, 64-bit mantissa on x86-64) as the reference and in double precision as the
yardstick of what rounding alone costs; its fallback to the plain steps; and the nonlinear
path, which keeps its steps.

Equality to 1e-12 of each signal's peak is asked where double-precision steps reach it
themselves; where they do not (the torque and the motor speed in the tracking scenario, and the
torque in some load steps: the controllers form the torque from differences of motor angles of
up to ~100 rad, sampled at 0.1 ms and multiplied by large gains, so a double rounds it to ~1e-10
of its peak whichever way it is computed), the lifted path must stay within 4× the error of the
plain double steps.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from srcdob import simulate as simulate_module
from srcdob.controllers import paper_controllers
from srcdob.errors import CheckFailed
from srcdob.loops import closed_loop
from srcdob.params import Implementation, TwoInertiaParams, knee_params
from srcdob.plant import StateSpace, zoh
from srcdob.simulate import (
    SCENARIO_NAMES,
    Scenario,
    SimulationResult,
    builtin_scenario,
    simulate,
    simulate_continuous,
)

sys.path.insert(0, str(Path(__file__).parent))
from matrix_studies import KNEE, MATRIX

SIGNALS = ("theta_M", "theta_L", "omega_M", "omega_L", "T_M")
EXTENDED = np.finfo(np.longdouble).eps < 1e-18
needs_extended = pytest.mark.skipif(not EXTENDED, reason="numpy has no extended precision here")


def _study(name: str) -> tuple[TwoInertiaParams, Implementation]:
    if name == "knee":
        return knee_params(), Implementation(sample_time=1e-4, delay_samples=1)
    changes, sample_time, delay = MATRIX[name]
    plant = TwoInertiaParams(**(KNEE | changes))
    return plant, Implementation(sample_time=sample_time, delay_samples=delay)


def _recursion(system: StateSpace, U: np.ndarray, dtype: type) -> np.ndarray:
    """Outputs (N × outputs × runs) of ``x[k+1] = A x[k] + B u[k]``, ``y = C x + D u`` from
    ``x[0] = 0``, one step after the other, in ``dtype``; ``U``: N × inputs × runs."""
    return _steps(system.A, system.B, system.C, system.D, U, dtype=dtype)


def _steps(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, U: np.ndarray, *, dtype: type
) -> np.ndarray:
    A, B, C, D = (np.asarray(m, dtype=dtype) for m in (A, B, C, D))
    U = np.asarray(U, dtype=dtype)
    BU = np.einsum("ij,kjr->kir", B, U)
    X: np.ndarray = np.zeros((U.shape[0], A.shape[0], U.shape[2]), dtype=dtype)
    for k in range(U.shape[0] - 1):
        X[k + 1] = A @ X[k] + BU[k]
    Y: np.ndarray = np.einsum("ij,kjr->kir", C, X) + np.einsum("ij,kjr->kir", D, U)
    return Y


def _inputs(system: StateSpace, scenarios: list[Scenario]) -> np.ndarray:
    """The scenarios' r, d_M, d_L in the loop's input order, zero-padded to the longest."""
    N = max(sc.t.size for sc in scenarios)
    U = np.zeros((N, len(system.inputs), len(scenarios)))
    for j, sc in enumerate(scenarios):
        for name in ("r", "d_M", "d_L"):
            U[: sc.t.size, system.inputs.index(name), j] = getattr(sc, name)
    return U


def _error(signal: np.ndarray, reference: np.ndarray) -> float:
    """Largest difference relative to the reference's peak."""
    peak = float(np.abs(reference).max())
    return float(np.abs(np.asarray(signal, dtype=float) - reference).max() / peak)


def _check_against_references(
    runs: dict[str, SimulationResult], system: StateSpace, scenarios: list[Scenario]
) -> list[str]:
    """Every signal of every run against the extended-precision steps; the lines that fail."""
    U = _inputs(system, scenarios)
    exact = _recursion(system, U, np.longdouble)
    double = _recursion(system, U, np.float64)
    failures = []
    for j, sc in enumerate(scenarios):
        result = runs[sc.name]
        for name in SIGNALS:
            i = system.outputs.index(name)
            ref = exact[: sc.t.size, i, j]
            ours = _error(getattr(result, name), ref)
            plain = _error(double[: sc.t.size, i, j], ref)
            if ours > max(1e-12, 4 * plain):
                failures.append(f"{sc.name} {name}: {ours:.2e} (plain double steps {plain:.2e})")
    return failures


# stable closed loops (the paper's gains): the default knee, no delay at 20 kHz, three samples
# of delay, 1 kHz sampling (of a plant resonating at 1 kHz)
STABLE = [
    ("knee", "src+srcdob"),
    ("knee", "pid+dob"),
    ("knee-20kHz-no-delay", "src+srcdob"),
    ("knee-20kHz-no-delay", "pid+dob"),
    ("knee-delay-3", "pid+dob"),
    ("resonance-1kHz-at-1kHz", "pid+dob"),
]


# the 20 kHz loops take about 2 s each (40,000 steps in 80-bit arithmetic): whole suite only
CASES = [
    pytest.param(
        s, c, id=f"{s}-{c}", marks=[pytest.mark.slow] if s.startswith("knee-20kHz") else []
    )
    for s, c in STABLE
]


@needs_extended
@pytest.mark.parametrize(("study", "ctrl"), CASES)
def test_linear_path_matches_extended_precision_steps(study: str, ctrl: str) -> None:
    nominal, impl = _study(study)
    true = nominal.with_values(J_L=2 * nominal.J_L)
    controller = paper_controllers(nominal)[ctrl]
    system = closed_loop(controller, true, impl).system
    assert np.abs(np.linalg.eigvals(system.A)).max() < 1  # the lifted form, not the fallback
    scenarios = [builtin_scenario(name, impl.sample_time) for name in SCENARIO_NAMES]
    runs = {sc.name: simulate(controller, true, impl, sc) for sc in scenarios}
    assert not _check_against_references(runs, system, scenarios)
    again = simulate(controller, true, impl, scenarios[0])
    assert all(
        np.array_equal(getattr(again, s), getattr(runs[scenarios[0].name], s)) for s in SIGNALS
    )


@needs_extended
@pytest.mark.parametrize("ctrl", ["src+srcdob", "pid+dob"])
def test_continuous_loop_matches_extended_precision_steps(ctrl: str) -> None:
    nominal, impl = _study("knee")
    true = nominal.with_values(J_L=2 * nominal.J_L)
    controller = paper_controllers(nominal)[ctrl]
    scenarios = [builtin_scenario(name, impl.sample_time) for name in ("motor-step", "load-step")]
    system = zoh(closed_loop(controller, true, None).system, impl.sample_time)
    if "r_dot" in system.inputs:  # zero for these scenarios (r = 0)
        assert all(not sc.r.any() for sc in scenarios)
    runs = {sc.name: simulate_continuous(controller, true, sc) for sc in scenarios}
    assert not _check_against_references(runs, system, scenarios)


def test_a_short_run_is_stepped_and_exact() -> None:
    """Fewer samples than four blocks: the plain steps, the same numbers as the recursion."""
    nominal, impl = _study("knee")
    controller = paper_controllers(nominal)["pid+dob"]
    system = closed_loop(controller, nominal, impl).system
    sc = builtin_scenario("motor-step", impl.sample_time, duration=0.005)
    assert sc.t.size < simulate_module._LIFT_MIN_BLOCKS * simulate_module._LIFT_BLOCK
    run = simulate(controller, nominal, impl, sc)
    double = _recursion(system, _inputs(system, [sc]), np.float64)
    for name in SIGNALS:
        ref = double[:, system.outputs.index(name), 0]
        assert np.abs(getattr(run, name) - ref).max() <= 1e-14 * max(np.abs(ref).max(), 1e-300)


def _random_system(
    eigen_blocks: list[np.ndarray], seed: int, coupling: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A, B and inputs U (a sine and a step, 20,001 samples) of a system whose A is the block
    diagonal of ``eigen_blocks`` plus ``coupling`` on the superdiagonal, in a random
    orthonormal basis."""
    rng = np.random.default_rng(seed)
    n = sum(b.shape[0] for b in eigen_blocks)
    J = np.zeros((n, n))
    at = 0
    for b in eigen_blocks:
        J[at : at + b.shape[0], at : at + b.shape[0]] = b
        at += b.shape[0]
    J += coupling * np.diag(np.ones(n - 1), 1)
    Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    A = Q @ J @ Q.T
    B = rng.standard_normal((n, 2))
    k = np.arange(20_001)
    U = np.column_stack([np.sin(2e-3 * k), (k >= 5_000).astype(float)])
    return A, B, U


def _rotation(radius: float, angle: float) -> np.ndarray:
    c, s = radius * np.cos(angle), radius * np.sin(angle)
    return np.array([[c, -s], [s, c]])


def _states_lifted(A: np.ndarray, B: np.ndarray, U: np.ndarray) -> np.ndarray | None:
    n = A.shape[0]
    Y = simulate_module._lifted(A, B, np.eye(n), np.zeros((n, U.shape[1])), U)
    return None if Y is None else Y.T


def _states_reference(A: np.ndarray, B: np.ndarray, U: np.ndarray, dtype: type) -> np.ndarray:
    C, D = np.eye(A.shape[0]), np.zeros((A.shape[0], U.shape[1]))
    return _steps(A, B, C, D, U[:, :, None], dtype=dtype)[:, :, 0]


@needs_extended
def test_lightly_damped_and_repeated_modes_need_nothing_special() -> None:
    """The same lightly damped pair twice (ζ ≈ 1e-4 at 100 Hz, sampled at 10 kHz), a defective
    double pole at z = 0.999 and a Jordan block at z = 0 (a delay line): lifted, and as
    accurate as the plain steps."""
    w = 2 * np.pi * 100 * 1e-4
    pair = _rotation(np.exp(-1e-4 * w), w)
    jordan = np.array([[0.999, 1e-3], [0.0, 0.999]])
    shift = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    A, B, U = _random_system([pair, pair, jordan, shift], seed=3)
    X = _states_lifted(A, B, U)
    assert X is not None
    exact = _states_reference(A, B, U, np.longdouble)
    double = _states_reference(A, B, U, np.float64)
    for i in range(A.shape[0]):
        ours, plain = _error(X[:, i], exact[:, i]), _error(double[:, i], exact[:, i])
        assert ours <= max(1e-12, 4 * plain), (i, ours, plain)


@needs_extended
def test_an_ill_conditioned_lifted_form_falls_back_to_the_steps(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A stable but strongly non-normal A (a Jordan chain at 0.99 with coupling 10 in a random
    basis: ‖A^i‖ grows to ~10^6 before it decays): A^32 rounds badly, the blocks' defects
    show it, and the plain steps are used.  Without the check the lifted states would be off
    by more than a hundred times the plain steps' error."""
    A, B, U = _random_system([np.full((1, 1), 0.99)] * 4, seed=1, coupling=10.0)
    assert np.abs(np.linalg.eigvals(A)).max() < 1
    assert _states_lifted(A, B, U) is None
    C, D = np.eye(4), np.zeros((4, 2))
    stepped = simulate_module._stepped(A, B, U)
    assert np.array_equal(simulate_module._linear_outputs(A, B, C, D, list(U.T)), C @ stepped.T)
    exact = _states_reference(A, B, U, np.longdouble)
    monkeypatch.setattr(simulate_module, "_LIFT_DEFECT_LIMIT", np.inf)
    unchecked = _states_lifted(A, B, U)
    assert unchecked is not None
    assert _error(unchecked, exact) > 100 * _error(stepped, exact)


@pytest.mark.parametrize(
    ("study", "diverges"),
    [("knee-delay-3", False), ("knee-1kHz", True)],
    ids=["growing", "overflowing"],
)
def test_an_unstable_loop_is_stepped(study: str, diverges: bool) -> None:
    """SRC + SRCDOB with the paper's gains is unstable with three samples of delay (|z| = 1.02:
    the run grows to ~1e170 and stays finite) and at 1 kHz (|z| = 1.8: it overflows).  Both
    are stepped: the same numbers as the plain recursion, the overflow at the same sample."""
    nominal, impl = _study(study)
    true = nominal.with_values(J_L=2 * nominal.J_L)
    controller = paper_controllers(nominal)["src+srcdob"]
    system = closed_loop(controller, true, impl).system
    sc = builtin_scenario("motor-step", impl.sample_time)
    U = _inputs(system, [sc])[:, :, 0]
    assert simulate_module._lifted(system.A, system.B, system.C, system.D, U) is None
    with np.errstate(over="ignore", invalid="ignore"):
        double = _recursion(system, U[:, :, None], np.float64)[:, :, 0]
    rows = [system.outputs.index(name) for name in SIGNALS]
    if diverges:
        bad = ~np.isfinite(double[:, rows]).all(axis=1)
        t_bad = sc.t[int(np.flatnonzero(bad)[0])]
        with pytest.raises(CheckFailed, match=f"overflow at t = {t_bad:.4g} s"):
            simulate(controller, true, impl, sc)
        return
    run = simulate(controller, true, impl, sc)
    for name, i in zip(SIGNALS, rows, strict=True):
        assert _error(getattr(run, name), double[:, i]) < 1e-12


def test_the_nonlinear_path_keeps_its_steps(monkeypatch: pytest.MonkeyPatch) -> None:
    """Saturation, quantisation and a forced step-by-step run never use the lifted form."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("the lifted recursion was used")

    monkeypatch.setattr(simulate_module, "_lifted", refuse)
    nominal, impl = _study("knee")
    true = nominal.with_values(J_L=2 * nominal.J_L)
    controller = paper_controllers(nominal)["src+srcdob"]
    sc = builtin_scenario("load-step", impl.sample_time, duration=0.6)
    for variant in (
        replace(impl, torque_limit=1.0),
        replace(impl, motor_encoder_counts=2**12),
        replace(impl, load_encoder_counts=2**14),
    ):
        assert np.isfinite(simulate(controller, true, variant, sc).theta_L).all()
    assert np.isfinite(simulate(controller, true, impl, sc, step_by_step=True).T_M).all()
