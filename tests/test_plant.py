"""Tests of srcdob.plant: the two-inertia state space, ZOH, frequency grids."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from srcdob.errors import InputError
from srcdob.params import Implementation, TwoInertiaParams, knee_params
from srcdob.plant import (
    StateSpace,
    antiresonance,
    frequency_grid,
    plant_ss,
    resonance,
    zoh,
)

KNEE = knee_params()
SLOW = TwoInertiaParams(J_M=1.0, B_M=0.02, J_L=1.0, B_L=0.02, K=(0.4 * math.pi) ** 2 / 2, n=1.0)
FAST = TwoInertiaParams(
    J_M=1e-5, B_M=1e-4, J_L=1e-5, B_L=1e-4, K=(1200 * math.pi) ** 2 / 2 * 1e-5, n=1.0
)
PLANTS = {"knee": KNEE, "knee-2JL": KNEE.with_values(J_L=0.2), "0.2Hz": SLOW, "600Hz": FAST}


def _P_MM(p: TwoInertiaParams, s: np.ndarray) -> np.ndarray:
    """θ_M/T_M from the equations of motion, written out as polynomials."""
    load = p.J_L * s**2 + p.B_L * s + p.n**2 * p.K
    den = (p.J_M * s**2 + p.B_M * s + p.K) * load - p.n**2 * p.K**2
    return load / den


@pytest.mark.parametrize("p", PLANTS.values(), ids=PLANTS.keys())
def test_motor_transfer_matches_equations_of_motion(p: TwoInertiaParams) -> None:
    w = np.geomspace(resonance(p) / 100, resonance(p) * 100, 50)
    H = plant_ss(p).select(["T_M"], ["theta_M"]).freqresp(w)[0, 0]
    assert_allclose(H, _P_MM(p, 1j * w), rtol=1e-8)


def test_disturbances_oppose_the_drive() -> None:
    H = plant_ss(KNEE).freqresp([10.0])
    assert_allclose(H[:, 1], -H[:, 0], rtol=1e-12)  # d_M enters like −T_M
    # d_L: load side, seen at the motor through the gear as −d_L/n at low frequency
    low = plant_ss(KNEE).freqresp([1e-3])
    assert_allclose(low[0, 2, 0], low[0, 0, 0] / KNEE.n * -1, rtol=1e-3)


@pytest.mark.parametrize("dt", [None, 1e-4], ids=["continuous", "zoh-10kHz"])
@pytest.mark.parametrize("p", PLANTS.values(), ids=PLANTS.keys())
def test_freqresp_matches_python_control(p: TwoInertiaParams, dt: float | None) -> None:
    sys = plant_ss(p) if dt is None else zoh(plant_ss(p), dt)
    w = np.geomspace(resonance(p) / 100, min(resonance(p) * 10, math.pi / 1e-4), 200)
    ours = sys.freqresp(w)
    theirs = control.frequency_response(sys.to_control(), w).complex
    assert_allclose(ours, theirs, rtol=1e-6)


@pytest.mark.parametrize("p", PLANTS.values(), ids=PLANTS.keys())
def test_zoh_matches_sample_system(p: TwoInertiaParams) -> None:
    ours = zoh(plant_ss(p), 1e-4)
    theirs = control.sample_system(plant_ss(p).to_control(), 1e-4, method="zoh")
    assert_allclose(ours.A, theirs.A, rtol=1e-10, atol=1e-14)
    # python-control exponentiates the unbalanced matrix: its tiny θ_L entries of Γ are off by
    # ~5e-8 relative on the knee (see test_zoh_matches_high_precision for the reference)
    assert_allclose(ours.B, theirs.B, rtol=1e-7, atol=1e-18)
    assert ours.dt == 1e-4


@pytest.mark.parametrize("p", [KNEE, KNEE.with_values(J_L=0.3, B_L=0.0)], ids=["knee", "undamped"])
def test_zoh_matches_high_precision(p: TwoInertiaParams) -> None:
    """Every entry of Φ and Γ against a 50-digit mpmath matrix exponential."""
    import mpmath as mp

    s = plant_ss(p)
    nx, nu = s.B.shape
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx], M[:nx, nx:] = s.A, s.B
    with mp.workdps(50):
        E = mp.expm(mp.matrix((M * 1e-4).tolist()))
        reference = np.array([[float(E[i, j]) for j in range(nx + nu)] for i in range(nx)])
    ours = zoh(s, 1e-4)
    assert_allclose(np.hstack([ours.A, ours.B]), reference, rtol=1e-13, atol=0)


def test_knee_resonances_match_table_one() -> None:
    assert_allclose(antiresonance(KNEE) / (2 * math.pi), 61.9, atol=0.1)
    assert_allclose(resonance(KNEE) / (2 * math.pi), 67.0, atol=0.1)
    poles = plant_ss(KNEE).poles()
    assert_allclose(np.max(np.abs(poles.imag)), 417.5838, rtol=1e-6)


def test_stability_and_poles() -> None:
    assert not plant_ss(KNEE).is_stable()  # the rigid-body integrator θ = ∫ω
    one, zero = np.ones((1, 1)), np.zeros((1, 1))
    stable = StateSpace(-one, one, one, zero, None, ("u",), ("y",), ("x",))
    assert stable.is_stable()
    discrete = StateSpace(1.5 * one, one, one, zero, 0.1, ("u",), ("y",), ("x",))
    assert not discrete.is_stable()


def test_select_by_name_and_unknown_name() -> None:
    sub = plant_ss(KNEE).select(inputs=["d_L"], outputs=["theta_L", "omega_M"])
    assert sub.inputs == ("d_L",)
    assert sub.outputs == ("theta_L", "omega_M")
    assert_allclose(sub.C, [[0, 0, 1, 0], [0, 1, 0, 0]])
    with pytest.raises(InputError, match="outputs"):
        plant_ss(KNEE).select(outputs=["theta_X"])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"A": [[1.0, 0.0]]}, "A"),
        ({"dt": 0.0}, "dt"),
        ({"dt": -1e-3}, "dt"),
        ({"B": [[math.nan]]}, "B"),
        ({"states": ("x", "x")}, "A"),
    ],
    ids=["shape", "dt-zero", "dt-negative", "nan", "duplicate-names"],
)
def test_statespace_validation(kwargs: dict[str, object], field: str) -> None:
    args: dict[str, object] = {
        "A": [[0.0]],
        "B": [[1.0]],
        "C": [[1.0]],
        "D": [[0.0]],
        "dt": None,
        "inputs": ("u",),
        "outputs": ("y",),
        "states": ("x",),
    }
    args.update(kwargs)
    with pytest.raises(InputError) as err:
        StateSpace(**args)  # type: ignore[arg-type]
    assert err.value.field == field


def test_zoh_rejects_bad_sample_time() -> None:
    with pytest.raises(InputError, match="sample_time"):
        zoh(plant_ss(KNEE), 0.0)
    with pytest.raises(InputError, match="already discrete"):
        zoh(zoh(plant_ss(KNEE), 1e-4), 1e-4)


@pytest.mark.parametrize("p", [SLOW, FAST, KNEE], ids=["0.2Hz", "600Hz", "knee"])
def test_grid_resolves_the_resonance_peak(p: TwoInertiaParams) -> None:
    grid = frequency_grid(p)
    lo, hi = antiresonance(p) / 1.3, resonance(p) * 1.3
    fine = np.geomspace(lo, hi, 200_000)
    exact = np.abs(_P_MM(p, 1j * fine))
    band = (grid >= lo) & (grid <= hi)
    on_grid = np.abs(_P_MM(p, 1j * grid[band]))
    assert_allclose(np.max(on_grid), np.max(exact), rtol=0.02)  # resonance peak
    assert_allclose(np.min(on_grid), np.min(exact), rtol=0.02)  # anti-resonance dip
    assert grid[0] < antiresonance(p) / 500
    assert grid[-1] > resonance(p) * 50


def test_grid_stops_at_nyquist() -> None:
    impl = Implementation(sample_time=1e-3)
    grid = frequency_grid(KNEE, impl)
    assert_allclose(grid[-1], math.pi / 1e-3, rtol=1e-12)
    assert np.all(np.diff(grid) > 0)
    with pytest.raises(InputError, match="n"):
        frequency_grid(KNEE, n=3)


def test_sampled_plant_is_the_cached_zoh() -> None:
    from srcdob.plant import sampled_plant

    p = knee_params().with_values(J_L=0.2)
    cached = sampled_plant(p, 1e-4)
    assert sampled_plant(p.with_values(J_L=0.2), 1e-4) is cached  # same key, same object
    ref = zoh(plant_ss(p), 1e-4)
    assert_allclose(cached.A, ref.A, rtol=0, atol=0)
    assert not cached.A.flags.writeable
