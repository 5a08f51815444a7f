"""Tests of srcdob.reports.figures: structure (lines, styles, labels) and byte-identical output."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure
from numpy.typing import NDArray

from srcdob.analysis import BodeSet, Curve
from srcdob.errors import InputError
from srcdob.reports.figures import (
    FORMATS,
    bode_figure,
    figure_bytes,
    time_response_figure,
    tracking_error_figure,
    tracking_figure,
)
from srcdob.simulate import SimulationResult

W = np.geomspace(1.0, 1e4, 50)


def _complex(values: NDArray[np.complexfloating]) -> NDArray[np.complex128]:
    return np.asarray(values, dtype=np.complex128)


def _bode() -> BodeSet:
    s = 1j * W
    curves = (
        Curve("src+srcdob (continuous)", W, _complex(1 / (1 + 100 / s)), "src+srcdob", False),
        Curve("src+srcdob (digital)", W, _complex(1.1 / (1 + 100 / s)), "src+srcdob", True),
        Curve("pid+dob (continuous)", W, _complex(1 / (1 + 10 / s)), "pid+dob", False),
        Curve("pid+dob (digital)", W, _complex(1.1 / (1 + 10 / s)), "pid+dob", True),
    )
    return BodeSet("fig09_motor_sensitivity", "Motor-side sensitivity", "S_M", curves)


def _result(name: str, scale: float) -> SimulationResult:
    t = np.arange(200, dtype=np.float64) * 1e-3
    r = np.sin(t)
    theta = r - scale * 1e-3 * np.cos(5 * t)
    zero = np.zeros_like(t)
    return SimulationResult(
        "tracking", name, t, 120 * theta, theta, zero, zero, zero, r, zero, zero
    )


def test_bode_figure_structure() -> None:
    fig = bode_figure(_bode())
    assert isinstance(fig, Figure)
    ax_mag, ax_ph = fig.axes
    assert len(ax_mag.get_lines()) == 4
    assert len(ax_ph.get_lines()) == 4
    styles = {
        line.get_label(): (line.get_linestyle(), line.get_color()) for line in ax_mag.get_lines()
    }
    assert styles["src+srcdob (continuous)"][0] == "--"
    assert styles["src+srcdob (digital)"][0] == "-"
    assert styles["src+srcdob (digital)"][1] == styles["src+srcdob (continuous)"][1]
    assert styles["src+srcdob (digital)"][1] != styles["pid+dob (digital)"][1]
    assert ax_mag.get_xscale() == "log"
    assert "S_M" in ax_mag.get_ylabel()
    assert ax_ph.get_xlabel() == "frequency [Hz]"
    assert ax_mag.get_title() == "Motor-side sensitivity"
    legend = ax_mag.get_legend()
    assert legend is not None
    assert [t.get_text() for t in legend.get_texts()] == [c.label for c in _bode().curves]


def test_bode_phase_of_a_double_integrator_reads_minus_180() -> None:
    curve = Curve("1/s²", W, _complex(-1 / W**2 + 0j), "nominal", False)
    fig = bode_figure(BodeSet("k", "t", "P", (curve,)))
    phase = fig.axes[1].get_lines()[0].get_ydata()
    assert np.allclose(phase, -180.0)


def test_bode_xlim_zooms() -> None:
    fig = bode_figure(_bode(), xlim=(10.0, 100.0))
    assert fig.axes[0].get_xlim() == (10.0, 100.0)


def test_time_response_figure_structure() -> None:
    results = [_result("src+srcdob", 1.0), _result("pid+dob", 2.0)]
    fig = time_response_figure(results, "Load step")
    ax_theta, ax_torque = fig.axes
    assert len(ax_theta.get_lines()) == 2
    assert len(ax_torque.get_lines()) == 2
    assert r"$\theta_L$" in ax_theta.get_ylabel()  # mathtext
    assert "$T_M$" in ax_torque.get_ylabel()
    assert ax_theta.get_title() == "Load step"
    # mrad on the angle axis
    assert np.allclose(ax_theta.get_lines()[0].get_ydata(), 1e3 * results[0].theta_L)


def test_tracking_figures_structure() -> None:
    results = [_result("src+srcdob", 1.0), _result("pid+dob", 2.0)]
    fig = tracking_figure(results, "Tracking")
    (ax,) = fig.axes
    assert [line.get_label() for line in ax.get_lines()] == [
        r"reference $\theta_L^{\mathrm{ref}}$",
        "src+srcdob",
        "pid+dob",
    ]
    fig = tracking_error_figure(results, "Error")
    labels = [str(line.get_label()) for line in fig.axes[0].get_lines()]
    assert labels[0].startswith("src+srcdob (RMS ")
    assert "mrad" in labels[1]


def test_continuous_runs_are_dashed() -> None:
    results = [_result("pid+dob", 1.0), _result("pid+dob (continuous)", 1.0)]
    lines = time_response_figure(results, "x").axes[0].get_lines()
    assert [line.get_linestyle() for line in lines] == ["-", "--"]
    assert lines[0].get_color() == lines[1].get_color()


@pytest.mark.parametrize("fmt", FORMATS)
def test_output_is_byte_identical_on_rerun(fmt: str) -> None:
    first = figure_bytes(bode_figure(_bode()), fmt)
    second = figure_bytes(bode_figure(_bode()), fmt)
    assert first == second
    magic = {"png": b"\x89PNG", "svg": b"<?xml", "pdf": b"%PDF"}[fmt]
    assert first.startswith(magic)


def test_bad_format_and_empty_input() -> None:
    with pytest.raises(InputError, match="format"):
        figure_bytes(bode_figure(_bode()), "bmp")
    with pytest.raises(InputError):
        bode_figure(BodeSet("k", "t", "q", ()))
    with pytest.raises(InputError):
        time_response_figure([], "x")


def test_suggested_magnitude_range_is_used() -> None:
    data = _bode()
    fig = bode_figure(BodeSet(data.key, data.title, data.quantity, data.curves, (-30.0, 5.0)))
    assert fig.axes[0].get_ylim() == (-30.0, 5.0)


def test_sweep_figure_structure() -> None:
    import numpy as np

    from srcdob.reports.figures import SWEEP_METRICS, sweep_figure

    x = np.geomspace(0.05, 0.3, 5)
    metrics = {key: np.linspace(1.0, 2.0, 5) for key in SWEEP_METRICS}
    fig = sweep_figure("J_L", {"src+srcdob": x, "pid+dob": x}, {"src+srcdob": metrics,
                       "pid+dob": metrics}, {"Ms": 2.0})  # fmt: skip
    axes = fig.get_axes()
    assert len(axes) == len(SWEEP_METRICS)
    assert len(axes[0].get_lines()) == 3  # two controllers and the Ms limit
    assert all(len(ax.get_lines()) == 2 for ax in axes[1:])
    assert axes[0].get_ylabel() == "peak sensitivity Ms"
    assert axes[0].get_lines()[0].get_color() == "tab:red"
