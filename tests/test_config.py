"""Tests of srcdob/optimise/config.py: the [tuning] table, its defaults and geometric bins."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from srcdob.errors import InputError
from srcdob.optimise.config import (
    TuningSpec,
    geometric_bins,
    geometric_points,
    max_decay_rate,
)
from srcdob.params import Implementation, default_study, parse_study
from srcdob.plant import plant_matrices

TWO_PI = 2 * math.pi


def test_empty_table_gives_the_defaults() -> None:
    spec = TuningSpec.from_mapping({})
    assert spec == TuningSpec()
    assert (spec.controller, spec.objective, spec.bins, spec.b_mn_zero) == (
        "src+srcdob",
        "goals",
        4,
        True,
    )
    assert_allclose(spec.omega_C_bounds, (TWO_PI * 5, TWO_PI * 200), rtol=1e-15)
    assert_allclose(spec.omega_Q_bounds, (TWO_PI * 10, TWO_PI * 1500), rtol=1e-15)


def test_default_study_is_accepted_with_its_timing() -> None:
    study = default_study()
    spec = TuningSpec.from_study(study)
    # the one setting the knee's scale changes: the torque-noise limit, 5 % of the 1 N·m step
    assert spec.max_torque_noise == pytest.approx(0.05, rel=1e-12)
    assert "max_torque_noise" in spec.derived
    assert dict(spec.derived_notes)["max_torque_noise"].startswith("5% of")
    assert replace(spec, max_torque_noise=math.inf) == TuningSpec()


def test_study_file_section_is_parsed() -> None:
    study = parse_study(
        {
            "plant": default_study().plant.as_dict(),
            "tuning": {
                "objective": "mix",
                "mix_weight": 0.25,
                "omega_Q_bounds": [100, 2000],
                "bins": 3,
                "max_Ms": 2,
            },
        }
    )
    spec = TuningSpec.from_study(study)
    assert (spec.objective, spec.mix_weight, spec.bins) == ("mix", 0.25, 3)
    assert spec.omega_Q_bounds == (100.0, 2000.0)
    assert isinstance(spec.max_Ms, float)


def test_paper_values_lie_inside_the_default_bounds() -> None:
    spec = TuningSpec()
    for omega_C in (50 * math.pi, 50 * TWO_PI, 30 * TWO_PI):  # SRC (IV), SRC (conclusion), PID
        assert spec.omega_C_bounds[0] <= omega_C <= spec.omega_C_bounds[1]
    for omega_Q in (600 * TWO_PI, 25 * TWO_PI):  # SRCDOB, DOB
        assert spec.omega_Q_bounds[0] <= omega_Q <= spec.omega_Q_bounds[1]


def test_robustness_defaults_give_the_documented_guarantees() -> None:
    """Ms ≤ 2 ⇒ GM ≥ 6 dB, PM ≥ 29°; α = 0.5 ⇒ gains in [0.6, 1.67], phase ±28° (docstring)."""
    spec = TuningSpec()
    Ms, alpha = spec.max_Ms, spec.min_disk_margin
    gm_dB = 20 * math.log10(Ms / (Ms - 1))
    pm_deg = math.degrees(2 * math.asin(1 / (2 * Ms)))
    assert_allclose([gm_dB, pm_deg], [6.02, 28.96], atol=0.01)
    disk_gains = [(2 - alpha) / (2 + alpha), (2 + alpha) / (2 - alpha)]
    assert_allclose(disk_gains, [0.6, 1.667], atol=1e-3)
    assert_allclose(math.degrees(2 * math.atan(alpha / 2)), 28.07, atol=0.01)
    assert alpha > 1 / (Ms + 0.5)  # Ms ≤ 2 alone gives only ‖S − ½‖∞ ≤ 2.5, α ≥ 0.4
    assert spec.min_gain_margin_dB <= gm_dB + 0.05
    assert spec.min_phase_margin_deg <= pm_deg + 1.1
    assert_allclose(spec.horizon, 5 / spec.min_decay_rate, rtol=1e-15)


@pytest.mark.parametrize("J_L", [0.05, 0.1, 0.3], ids=["half", "nominal", "triple"])
def test_decay_and_damping_defaults_leave_the_knee_resonance_feasible(J_L: float) -> None:
    """SRC keeps the plant's own resonance pair, so the defaults must admit it over the range."""
    A, _, _ = plant_matrices(default_study().plant.with_values(J_L=J_L))
    poles = np.linalg.eigvals(A)
    pair = poles[np.argmax(np.abs(poles.imag))]
    zeta = -pair.real / abs(pair)
    spec = TuningSpec()
    assert -pair.real > 2 * spec.min_decay_rate  # 11.0 1/s at 3 J_Ln
    assert zeta > 1.9 * spec.min_damping  # ζ = 0.040 at 3 J_Ln


@pytest.mark.parametrize("delay", [1, 2, 3, 5], ids=lambda d: f"d{d}")
def test_decay_bound_is_the_smallest_radius_of_a_delayed_gain_loop(delay: int) -> None:
    """max spectral radius of z^d (z − 1) + g over g is smallest, d/(d+1), at the double root."""
    ts = 1e-4
    gains = np.linspace(1e-4, 1.0, 4001)
    radius = [max(abs(np.roots([1.0, -1.0, *[0.0] * (delay - 1), g]))) for g in gains]
    assert_allclose(min(radius), delay / (delay + 1), atol=2e-3)  # grid of g, 2.5e-4 apart
    assert_allclose(max_decay_rate(ts, delay), -math.log(delay / (delay + 1)) / ts, rtol=1e-12)


def test_decay_bound_without_delay_is_nyquist() -> None:
    assert_allclose(max_decay_rate(1e-4, 0), math.pi / 1e-4, rtol=1e-15)


BAD = [
    ("unknown key", {"max_ms": 2.0}, "tuning.max_ms", "did you mean 'max_Ms'"),
    ("unknown key far", {"colour": 1}, "tuning.colour", "allowed"),
    ("controller", {"controller": "lqr"}, "tuning.controller", "src+srcdob"),
    ("objective", {"objective": "iae"}, "tuning.objective", "disturbance"),
    ("omega_C zero", {"omega_C_bounds": [0, 100]}, "tuning.omega_C_bounds", "> 0"),
    ("omega_Q negative", {"omega_Q_bounds": [-1, 100]}, "tuning.omega_Q_bounds", "> 0"),
    ("inverted", {"omega_C_bounds": [500, 100]}, "tuning.omega_C_bounds", "exceeds"),
    ("not a range", {"omega_C_bounds": 100}, "tuning.omega_C_bounds", "range"),
    ("three ends", {"omega_Q_bounds": [1, 2, 3]}, "tuning.omega_Q_bounds", "range"),
    ("bins float", {"bins": 4.0}, "tuning.bins", "integer"),
    ("bins zero", {"bins": 0}, "tuning.bins", ">= 1"),
    ("grid one", {"grid_points": 1}, "tuning.grid_points", ">= 2"),
    ("multistart bool", {"multistart": True}, "tuning.multistart", "integer"),
    ("motor weight", {"motor_weight": -0.1}, "tuning.motor_weight", ">= 0"),
    ("mix weight", {"mix_weight": 1.5}, "tuning.mix_weight", "[0, 1]"),
    ("mix weight negative", {"mix_weight": -0.5}, "tuning.mix_weight", "[0, 1]"),
    ("horizon", {"horizon": 0}, "tuning.horizon", "> 0"),
    ("Ms one", {"max_Ms": 1.0}, "tuning.max_Ms", "> 1"),
    ("Ms text", {"max_Ms": "2"}, "tuning.max_Ms", "number"),
    ("disk two", {"min_disk_margin": 2.0}, "tuning.min_disk_margin", "[0, 2)"),
    ("gain margin", {"min_gain_margin_dB": -3}, "tuning.min_gain_margin_dB", ">= 0"),
    ("phase margin", {"min_phase_margin_deg": 180}, "tuning.min_phase_margin_deg", "180"),
    ("decay zero", {"min_decay_rate": 0}, "tuning.min_decay_rate", "> 0"),
    ("damping one", {"min_damping": 1.0}, "tuning.min_damping", "[0, 1)"),
    ("nan", {"max_Ms": math.nan}, "tuning.max_Ms", "finite"),
    ("b_mn_zero", {"b_mn_zero": 0}, "tuning.b_mn_zero", "true or false"),
]


@pytest.mark.parametrize(
    ("mapping", "field", "text"), [b[1:] for b in BAD], ids=[b[0] for b in BAD]
)
def test_bad_tuning_values_name_the_key(mapping: dict[str, Any], field: str, text: str) -> None:
    with pytest.raises(InputError) as err:
        TuningSpec.from_mapping(mapping)
    assert err.value.field == field
    assert text in err.value.problem


TIMING = [
    ("decay beyond sampling", {"min_decay_rate": 7000.0}, "tuning.min_decay_rate", "6931.47"),
    ("omega_Q above Nyquist", {"omega_Q_bounds": [100, 40000]}, "tuning.omega_Q_bounds", "Nyquist"),
    ("omega_C above Nyquist", {"omega_C_bounds": [100, 31416]}, "tuning.omega_C_bounds", "Nyquist"),
    ("horizon of a few samples", {"horizon": 5e-4}, "tuning.horizon", "10 sample times"),
]


@pytest.mark.parametrize(
    ("mapping", "field", "text"), [t[1:] for t in TIMING], ids=[t[0] for t in TIMING]
)
def test_timing_limits_need_the_implementation(
    mapping: dict[str, Any], field: str, text: str
) -> None:
    TuningSpec.from_mapping(mapping)  # without the implementation nothing to compare with
    with pytest.raises(InputError) as err:
        TuningSpec.from_mapping(mapping, Implementation(sample_time=1e-4, delay_samples=1))
    assert err.value.field == field
    assert text in err.value.problem


def test_slower_sampling_lowers_the_decay_limit() -> None:
    mapping = {"min_decay_rate": 1000.0, "omega_Q_bounds": [10.0, 1000.0]}
    TuningSpec.from_mapping(mapping, Implementation(sample_time=1e-4))
    with pytest.raises(InputError, match="min_decay_rate"):
        TuningSpec.from_mapping(mapping, Implementation(sample_time=1e-3))


def test_motor_weight_defaults_to_load_referred_units() -> None:
    assert_allclose(TuningSpec().effective_motor_weight(120.0), 1 / 120**2, rtol=1e-15)
    assert TuningSpec(motor_weight=0.3).effective_motor_weight(120.0) == 0.3


def test_as_dict_reads_back() -> None:
    spec = TuningSpec.from_mapping({"omega_C_bounds": [50, 900], "motor_weight": 2.0})
    data = spec.as_dict()
    assert data["omega_C_bounds"] == [50.0, 900.0]
    assert TuningSpec.from_mapping(data) == spec


MEETS = {
    "worst_Ms": 1.9,
    "worst_disk_margin": 0.55,
    "worst_gain_margin_dB": math.inf,
    "worst_phase_margin_deg": 35.0,
    "worst_decay_rate": 11.0,
    "worst_damping": 0.04,
}


@pytest.mark.parametrize(
    ("changes", "broken"),
    [
        ({}, []),
        ({"worst_Ms": 2.0 * (1 + 1e-12)}, []),
        ({"worst_Ms": 2.01}, ["max_Ms"]),
        ({"worst_disk_margin": 0.49}, ["min_disk_margin"]),
        ({"worst_gain_margin_dB": 5.9}, ["min_gain_margin_dB"]),
        ({"worst_phase_margin_deg": 29.0}, ["min_phase_margin_deg"]),
        ({"worst_decay_rate": 4.0, "worst_damping": 0.01}, ["min_decay_rate", "min_damping"]),
        ({"worst_Ms": math.nan}, ["max_Ms"]),
    ],
    ids=["all met", "Ms at limit", "Ms", "disk", "gain", "phase", "decay and damping", "nan"],
)
def test_violated_lists_the_broken_constraints(
    changes: dict[str, float], broken: list[str]
) -> None:
    assert TuningSpec().violated({**MEETS, **changes}) == broken


def test_geometric_bins_of_the_knee_range() -> None:
    bins = geometric_bins(0.05, 0.3, 4)
    ratios = [hi / lo for lo, hi in bins]
    assert_allclose(ratios, [6**0.25] * 4, rtol=1e-12)
    assert bins[0][0] == 0.05
    assert bins[-1][1] == 0.3


@given(
    lo=st.floats(1e-6, 1e3),
    ratio=st.floats(1.0, 1e4),
    count=st.integers(1, 12),
)
def test_geometric_bins_tile_the_range(lo: float, ratio: float, count: int) -> None:
    hi = lo * ratio
    bins = geometric_bins(lo, hi, count)
    assert len(bins) == count
    assert (bins[0][0], bins[-1][1]) == (lo, hi)
    assert all(a[1] == b[0] for a, b in itertools.pairwise(bins))  # no gaps
    assert_allclose([b / a for a, b in bins], [ratio ** (1 / count)] * count, rtol=1e-9)


def test_geometric_points() -> None:
    assert_allclose(geometric_points(0.05, 0.3, 9)[4], math.sqrt(0.05 * 0.3), rtol=1e-12)
    assert geometric_points(0.1, 0.1, 3) == [0.1, 0.1, 0.1]
    assert_allclose(geometric_points(1.0, 9.0, 1), [3.0], rtol=1e-15)


@pytest.mark.parametrize(
    ("args", "field"),
    [
        ((0.0, 1.0, 2), "low"),
        ((2.0, 1.0, 2), "range"),
        ((1.0, 2.0, 0), "count"),
        ((1.0, 2.0, 2.0), "count"),
    ],
    ids=["zero low", "inverted", "no bins", "float count"],
)
def test_geometric_bins_reject_bad_ranges(args: tuple[Any, ...], field: str) -> None:
    with pytest.raises(InputError) as err:
        geometric_bins(*args)
    assert err.value.field == field
