"""``srcdob fit`` on data from an independent generator (``tests/fit_cases.py``, no srcdob code):
the cases of issue 19 (delay, linear bins, a resonance near Nyquist, closed loop, friction) and
the data of issue 16 that no two-inertia model explains. Each fit is right within J_M, J_L,
K 3 %, B_L 25 % with the truth within ±3 standard errors, or exits 1 with its reason and no
study file."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import fit_cases as fc
import numpy as np
import pytest

from srcdob import identify
from srcdob.cli import main
from srcdob.identify import FIT_KEYS, FrequencyData, TimeLog
from srcdob.optimise.fit import FitResult, fit_frequency_response
from srcdob.params import TwoInertiaParams, load_study

T = 1e-4
PD = (
    (fc.KNEE.J_M + fc.KNEE.J_L / fc.KNEE.n**2) * (2 * math.pi * 10) ** 2,
    2 * 0.7 * (2 * math.pi * 10) * (fc.KNEE.J_M + fc.KNEE.J_L / fc.KNEE.n**2),
)  # a PD position loop of about 10 Hz on the knee


def _errors(result: FitResult, joint: fc.Joint) -> dict[str, float]:
    return {k: float(getattr(result.estimate, k)) / getattr(joint, k) - 1 for k in FIT_KEYS}


def _within_bounds(result: FitResult, joint: fc.Joint, se_keys: tuple[str, ...] = FIT_KEYS) -> None:
    err = _errors(result, joint)
    for key in ("J_M", "J_L", "K"):
        assert abs(err[key]) < 0.03, (key, err)
    assert abs(err["B_L"]) < 0.25, err
    for key in se_keys:  # the truth inside the reported ±3 standard errors
        true, est = getattr(joint, key), float(getattr(result.estimate, key))
        assert abs(est - true) <= 3 * result.standard_error[key], (key, est, true, err)
    assert result.check.passed, [o.detail for o in result.check.failures]


def _log_data(log: fc.Log, excitation: bool = False) -> tuple[FrequencyData, TimeLog]:
    tl = TimeLog(
        log.t, log.T_M, log.theta_M, log.theta_L, "<test>", log.excitation if excitation else None
    )
    return identify.select_band(identify.h1_estimate(tl), min_coherence=0.5), tl


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


# ---------------------------------------------------------------------------------------------
# issue 19: the delay, sampled data, closed loop, friction


@pytest.mark.slow  # a long log fitted (about 3 s)
def test_multisine_log_with_one_sample_of_delay(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # the log that gave delay 5 samples, J_M → 0, K +38,000 % with exit 0
    u = fc.multisine(T, 10.0, (1.0, 1000.0), 0.2, seed=3)
    log = fc.simulate(fc.KNEE, u, T=T, delay=1, counts=65536)
    path = tmp_path / "multisine.csv"
    path.write_text(log.text(), "utf-8")
    out = tmp_path / "fit"
    code, _, err = _run(["fit", str(path), "--gear-ratio", "120", "--out", str(out),
                         "--formats", "png"], capsys)  # fmt: skip
    assert code == 0, err
    study = load_study(out / "study.toml")
    assert study.implementation.sample_time == T  # the log's t column
    assert study.implementation.delay_samples == 1
    lo, hi = study.uncertainty["J_L"]
    assert lo < fc.KNEE.J_L < hi
    data, _ = _log_data(log)
    result = fit_frequency_response(data, fc.KNEE.n)
    assert result.sample_time == T
    assert result.delay == pytest.approx(T, rel=0.02)
    _within_bounds(result, fc.KNEE)
    profile = result.delay_profile
    assert profile is not None
    assert profile.delay_s[0] == 0.0
    assert profile.bound_s > 4 * T
    best = int(np.argmin(profile.criterion))
    assert abs(profile.delay_s[best] - T) <= profile.delay_s[1]  # the profile's lowest point


def _linear_bins(top: float) -> np.ndarray:
    return np.arange(1.0, top + 0.5, 1.0)


@pytest.mark.parametrize("top", [1000.0, 1630.0, 2287.0, 2865.0, 3500.0, 4500.0])
def test_exact_sampled_frf_on_linear_bins(top: float) -> None:
    # the knee on a 10 kHz drive with one sample of delay, measured up to `top`
    f = _linear_bins(top)
    H = fc.frf(fc.KNEE, f, delay=T, sample_time=T)
    result = fit_frequency_response(FrequencyData(f, H), fc.KNEE.n, sample_time=T)
    assert max(abs(e) for e in _errors(result, fc.KNEE).values()) < 1e-6
    assert result.delay == pytest.approx(T, rel=1e-6)
    assert result.check.passed


@pytest.mark.parametrize("top", [1000.0, 2287.0, 4500.0])
def test_exact_continuous_frf_with_a_delay_on_linear_bins(top: float) -> None:
    f = _linear_bins(top)
    H = fc.frf(fc.KNEE, f, delay=1.5 * T)
    result = fit_frequency_response(FrequencyData(f, H), fc.KNEE.n)
    assert max(abs(e) for e in _errors(result, fc.KNEE).values()) < 1e-9
    assert result.delay == pytest.approx(1.5 * T, rel=1e-9)
    assert result.check.passed


@pytest.mark.parametrize("spacing", ["log", "linear"])
@pytest.mark.slow  # two long fits
def test_resonance_at_400_hz_on_a_1_khz_drive(
    spacing: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    joint = fc.joint_with_resonance(400.0)
    f = np.geomspace(1.0, 450.0, 400) if spacing == "log" else np.arange(1.0, 450.5, 1.0)
    H = fc.noisy(fc.frf(joint, f, delay=1e-3, sample_time=1e-3), 2.0, 2.0, seed=4)
    result = fit_frequency_response(FrequencyData(f, H), joint.n, sample_time=1e-3)
    _within_bounds(result, joint, ("J_M", "J_L", "B_L", "K"))
    # without the drive's sample time the continuous model cannot fit it: exit 1, and why
    path = tmp_path / "fast.csv"
    path.write_text(fc.frf_text(f, H), "utf-8")
    out = tmp_path / "fit"
    code, _, err = _run(["fit", str(path), "--gear-ratio", "50", "--out", str(out),
                         "--formats", "png"], capsys)  # fmt: skip
    assert code == 1, err
    assert "--sample-time" in err
    assert not (out / "study.toml").exists()
    assert (out / "fit.json").exists()
    code, _, err = _run(["fit", str(path), "--gear-ratio", "50", "--out", str(out),
                         "--sample-time", "1e-3", "--formats", "png"], capsys)  # fmt: skip
    assert code == 0, err
    assert load_study(out / "study.toml").implementation.sample_time == 1e-3


def test_closed_loop_log_with_the_excitation_column() -> None:
    u = fc.multisine(T, 10.0, (1.0, 1000.0), 0.2, seed=4)
    log = fc.simulate(fc.KNEE, u, T=T, delay=1, angle_noise=2e-4, pd=PD, seed=5)
    data, _ = _log_data(log, excitation=True)
    assert data.estimator.startswith("instrumental variable")
    result = fit_frequency_response(data, fc.KNEE.n)
    _within_bounds(result, fc.KNEE, ("J_M", "J_L", "B_L", "K"))


@pytest.mark.parametrize(
    "band",
    [
        pytest.param(None, marks=pytest.mark.slow, id="whole"),
        pytest.param((1.0, 1000.0), id="band"),
    ],
)
def test_closed_loop_log_without_it_is_exit_1_naming_feedback(
    band: tuple[float, float] | None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    u = fc.multisine(T, 10.0, (1.0, 1000.0), 0.2, seed=4)
    log = fc.simulate(fc.KNEE, u, T=T, delay=1, angle_noise=2e-4, pd=PD, seed=5)
    path = tmp_path / "closed.csv"
    path.write_text(log.text(), "utf-8")
    out = tmp_path / "fit"
    extra = [] if band is None else ["--band", str(band[0]), str(band[1])]
    code, _, err = _run(["fit", str(path), "--gear-ratio", "120", "--out", str(out),
                         "--formats", "png", *extra], capsys)  # fmt: skip
    assert code == 1, err
    assert "'excitation'" in err
    assert not (out / "study.toml").exists()
    if band is not None:  # the H1 above the band is the controller's, not the plant's
        assert "closed-loop" in err


@pytest.mark.parametrize("loop", ["open", "closed"])
def test_coulomb_friction_is_estimated_beside_the_plant(loop: str) -> None:
    u = fc.multisine(T, 10.0, (1.0, 1000.0), 0.2, seed=6)
    pd = None if loop == "open" else PD
    noise = 0.0 if loop == "open" else 2e-4
    log = fc.simulate(fc.KNEE, u, T=T, delay=1, coulomb=0.002, pd=pd, angle_noise=noise, seed=7)
    data, _ = _log_data(log, excitation=loop == "closed")
    result = fit_frequency_response(data, fc.KNEE.n)
    _within_bounds(result, fc.KNEE)  # B_M too: viscous damping, not friction
    assert result.friction is not None
    assert result.standard_error.friction is not None
    assert abs(result.friction - 0.002) <= 3 * result.standard_error.friction
    assert any(w.startswith("Coulomb friction") for w in result.warnings)


def test_a_cubic_torque_term_the_data_do_not_show_is_left_out() -> None:
    """A linear drive: the free cubic term is not significant, so the plant is fitted again
    without it (a = 0, not among the estimated quantities) and is right."""
    u = fc.multisine(T, 4.0, (1.0, 1000.0), 0.2, seed=8)
    data, _ = _log_data(fc.simulate(fc.KNEE, u, T=T, delay=1))
    result = fit_frequency_response(data, fc.KNEE.n)
    assert result.cubic == 0.0
    assert result.cubic_free is not None
    value, error = result.cubic_free
    assert abs(value) <= 3 * error or abs(value) <= 0.01
    assert "cubic" not in result.names
    assert result.standard_error.cubic is None
    _within_bounds(result, fc.KNEE, ("J_M", "J_L", "K"))
    (linear,) = [o for o in result.check.outcomes if o.name == "linear torque"]
    assert linear.passed
    assert "fitted again with a = 0" in linear.detail


def test_a_cubic_torque_term_the_data_show_is_kept_and_fails_the_check() -> None:
    data, _ = _log_data(_clipped_log())
    result = fit_frequency_response(data, fc.KNEE.n)
    assert result.cubic_free is None
    assert result.cubic is not None
    assert result.standard_error.cubic is not None
    assert abs(result.cubic) > 3 * result.standard_error.cubic
    assert "cubic" in result.names
    assert "linear torque" in [o.name for o in result.check.failures]


@pytest.mark.parametrize("kind", ["log", "frf"])
def test_correlations_are_a_correlation_matrix(kind: str) -> None:
    if kind == "log":
        u = fc.chirp(T, 4.0, (2.0, 1000.0), 0.2)
        data, _ = _log_data(fc.simulate(fc.KNEE, u, T=T, delay=1))
    else:
        f = np.geomspace(1.0, 1000.0, 300)
        data = FrequencyData(f, fc.noisy(_knee_frf(f), 1.0, 1.0, seed=3))
    result = fit_frequency_response(data, fc.KNEE.n)
    C = result.correlation.matrix
    assert C.shape == (len(result.names), len(result.names))
    np.testing.assert_allclose(np.diag(C), 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(C, C.T, rtol=0, atol=1e-12)
    assert np.all(np.abs(C) <= 1.0)
    assert np.linalg.eigvalsh(C).min() > -1e-9  # positive semi-definite, as a correlation is


# ---------------------------------------------------------------------------------------------
# issue 16: data no two-inertia model explains are exit 1, never a proposed study


def _knee_frf(f: np.ndarray) -> np.ndarray:
    return fc.frf(fc.KNEE, f)


def _clipped_log() -> fc.Log:
    u = fc.multisine(T, 4.0, (1.0, 1000.0), 0.2, seed=8)
    return fc.simulate(fc.KNEE, u, T=T, delay=1, clip=0.25)


@pytest.mark.parametrize(
    "case", ["random noise", "constant response", "phase in radians", "clipped torque"]
)
def test_data_the_model_cannot_explain_is_exit_1_without_a_study(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rng = np.random.default_rng(11)
    f = np.geomspace(1.0, 1000.0, 300)
    if case == "random noise":
        H = 10 ** (rng.normal(-20, 35, f.size) / 20) * np.exp(
            1j * rng.uniform(-np.pi, np.pi, f.size)
        )
        text = fc.frf_text(f, H)
    elif case == "constant response":
        text = fc.frf_text(f, np.full(f.size, 10 ** (33.5 / 20), dtype=complex))
    elif case == "phase in radians":
        text = fc.frf_text(f, fc.noisy(_knee_frf(f), 1.0, 1.0, seed=2), phase_unit="rad")
    else:
        text = _clipped_log().text()
    path = tmp_path / "bad.csv"
    path.write_text(text, "utf-8")
    out = tmp_path / "fit"
    code, stdout, err = _run(["fit", str(path), "--gear-ratio", "120", "--out", str(out),
                              "--formats", "png"], capsys)  # fmt: skip
    assert code == 1, (stdout, err)
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("srcdob fit: the fitted model does not explain the data"), last
    assert "try:" in last
    assert not (out / "study.toml").exists()
    assert "rejected" in (out / "fit.json").read_text("utf-8")


@pytest.mark.parametrize(
    ("rows", "extra", "needle"),
    [
        ("zero torque", [], "T_M = 0.0: the column is constant"),
        ("frf", ["--gear-ratio", "1e308"], "--gear-ratio = 1e+308: must be a finite number in"),
        ("1e5 dB", [], "mag_dB = 100000.0: must be within ±600 dB"),
    ],
)
def test_hostile_values_are_exit_2_naming_the_field(
    rows: str, extra: list[str], needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    f = np.geomspace(1.0, 1000.0, 50)
    if rows == "zero torque":
        t = np.arange(2000) * T
        text = "t,T_M,theta_M\n" + "".join(f"{float(x)!r},0.0,{math.sin(x)!r}\n" for x in t)
    else:
        text = fc.frf_text(f, _knee_frf(f))
        if rows == "1e5 dB":
            lines = text.splitlines()
            cells = lines[5].split(",")
            lines[5] = ",".join([cells[0], "100000.0", cells[2]])
            text = "\n".join(lines) + "\n"
    path = tmp_path / "data.csv"
    path.write_text(text, "utf-8")
    out = tmp_path / "fit"
    args = ["fit", str(path), "--out", str(out), *(extra or ["--gear-ratio", "120"])]
    code, _, err = _run(args, capsys)
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert needle in err, err
    assert not out.exists()


# a backslash is refused in a study's name (srcdob.params.check_name), so --name cannot
# give one a study.toml would keep
_GOOD_NAMES = ["knee fit", "Knie – links", 'a "quoted" name']
_BAD_NAMES = [
    "",
    "   ",
    "two\nlines",
    "tab\there",
    "del\x7f",
    'quote"\nnewline',
    "nul\x00",
    "sep\u2028",
]


def _knee_file(tmp_path: Path, name: str = "knee.csv") -> Path:
    f = np.geomspace(1.0, 1000.0, 200)
    path = tmp_path / name
    path.write_text(fc.frf_text(f, fc.noisy(_knee_frf(f), 1.0, 1.0, seed=3)), "utf-8")
    return path


@pytest.mark.parametrize("name", _BAD_NAMES)
def test_a_name_with_control_characters_is_exit_2(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "fit"
    args = ["fit", str(_knee_file(tmp_path)), "--gear-ratio", "120", "--name", name,
            "--out", str(out)]  # fmt: skip
    code, _, err = _run(args, capsys)
    assert code == 2, err
    assert err.startswith("srcdob fit: error: --name = "), err
    assert len(err.strip().splitlines()) == 1, err
    assert not out.exists()


@pytest.mark.parametrize("name", _GOOD_NAMES)
def test_every_study_written_loads_back_with_its_name(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "fit"
    data = _knee_file(tmp_path, 'odd\nname "x".csv')  # a data file whose name holds a newline
    args = ["fit", str(data), "--gear-ratio", "120", "--name", name, "--out", str(out),
            "--formats", "png"]  # fmt: skip
    code, _, err = _run(args, capsys)
    assert code == 0, err
    text = (out / "study.toml").read_text("utf-8")
    study = load_study(out / "study.toml")
    assert study.name == name
    assert study.source["data"] == 'odd\nname "x".csv'
    assert tomllib.loads(text)["source"]["data"] == study.source["data"]
    assert all(line.startswith("#") or "odd" not in line or "=" in line
               for line in text.splitlines())  # fmt: skip


def test_library_errors_name_the_python_parameters() -> None:
    f = np.geomspace(1.0, 1000.0, 50)
    data = FrequencyData(f, _knee_frf(f))
    from srcdob.errors import InputError

    for kwargs, field in (
        ({"n": -1.0}, "n"),
        ({"n": 1e308}, "n"),
        ({"n": 120.0, "delay": -1.0}, "delay"),
        ({"n": 120.0, "sample_time": 0.0}, "sample_time"),
        ({"n": 120.0, "sample_time": 1e-3}, "sample_time"),  # the data reach beyond Nyquist
        ({"n": 120.0, "point_weight": np.zeros(f.size)}, "point_weight"),
    ):
        with pytest.raises(InputError) as info:
            fit_frequency_response(data, **kwargs)
        assert info.value.field == field, (kwargs, str(info.value))
    with pytest.raises(InputError) as info:
        identify.select_band(data, band=(2000.0, 3000.0))
    assert info.value.field == "band"
    t = np.arange(2000, dtype=float) * T
    log = TimeLog(t, np.sin(np.arange(2000.0)), np.cos(np.arange(2000.0)))
    with pytest.raises(InputError) as info:
        identify.h1_estimate(log, segment=10)
    assert info.value.field == "segment"


@pytest.mark.slow  # ten fits
def test_standard_errors_are_calibrated_over_ten_seeds() -> None:
    # 2 % and 2° on the knee's response: the truth inside ±3 SE in each of ten noisy seeds, and
    # the errors' spread in units of the SE about one (neither over- nor under-confident)
    f = np.geomspace(1.0, 1000.0, 500)
    exact = fc.frf(fc.KNEE, f)
    z = []
    for seed in range(10):
        result = fit_frequency_response(
            FrequencyData(f, fc.noisy(exact, 2.0, 2.0, seed=100 + seed)), fc.KNEE.n
        )
        _within_bounds(result, fc.KNEE)
        z += [
            (float(getattr(result.estimate, k)) - getattr(fc.KNEE, k)) / result.standard_error[k]
            for k in ("J_M", "J_L", "K", "B_L")
        ]
    assert 0.6 < float(np.sqrt(np.mean(np.square(z)))) < 1.5, z


@pytest.mark.parametrize("delay", [1e-3, 2e-2])
def test_a_long_delay_is_found_from_the_phase(delay: float) -> None:
    # 2π and 40π rad of delay at the top frequency: the search's bound is read from the phase
    f = np.geomspace(1.0, 1000.0, 500)
    H = fc.noisy(fc.frf(fc.KNEE, f, delay=delay), 2.0, 2.0, seed=1)
    result = fit_frequency_response(FrequencyData(f, H), fc.KNEE.n)
    _within_bounds(result, fc.KNEE)
    assert result.delay == pytest.approx(delay, rel=1e-3)
    assert result.delay_profile is not None
    assert result.delay_profile.bound_s > delay


# ---------------------------------------------------------------------------------------------
# a log's coherence holds its own |H|²: weights and the selection without it


def _welch(log: fc.Log) -> dict[str, np.ndarray]:
    """The log's spectra computed here with scipy (the settings of an eighth of the log)."""
    import scipy.signal

    nper = 2 ** round(math.log2(log.t.size / 8))
    opts = {"fs": 1 / T, "nperseg": nper, "noverlap": nper // 2, "detrend": "linear"}
    f, Suu = scipy.signal.welch(log.T_M, **opts)
    _, Syy = scipy.signal.welch(log.theta_M, **opts)
    _, Suy = scipy.signal.csd(log.T_M, log.theta_M, **opts)
    return {"f": f, "Suu": Suu, "Syy": Syy, "Suy": Suy}


def test_coherence_weights_take_the_models_response_not_the_datas() -> None:
    """At the true plant the weight is ``|H_true|² S_uu/S_vv`` (``S_vv = S_yy − |S_uy|²/S_uu``,
    spectra and response computed here): no longer the data's ``|H|²``, which the noise
    raises where it weighs more; and the fit weighs by it."""
    from srcdob.optimise.fit_problem import CUBIC, FitProblem
    from srcdob.optimise.fit_weights import coherence_weight, model_coherence_weight

    u = fc.multisine(T, 4.0, (1.0, 1000.0), 0.2, seed=8)
    log = fc.simulate(fc.KNEE, u, T=T, delay=1, angle_noise=1e-3, seed=9)
    data, _ = _log_data(log)
    s = _welch(log)
    at = np.searchsorted(s["f"], data.freq_Hz)
    np.testing.assert_allclose(s["f"][at], data.freq_Hz, rtol=1e-12)
    Suu, Syy, Suy = s["Suu"][at], s["Syy"][at], s["Suy"][at]
    H_true = fc.frf(fc.KNEE, data.freq_Hz, delay=T, sample_time=T)
    expected = np.minimum(np.abs(H_true) ** 2 * Suu / (Syy - np.abs(Suy) ** 2 / Suu), 100.0)
    expected /= expected.mean()
    problem = FitProblem(data, n=fc.KNEE.n, sample_time=T, delay_scale=T, friction_scale=1.0)
    x = problem.start(TwoInertiaParams(**{k: getattr(fc.KNEE, k) for k in (*FIT_KEYS, "n")}), T)
    assert data.coherence is not None
    w = model_coherence_weight(problem, x, data.coherence)
    np.testing.assert_allclose(w, expected, rtol=1e-6)
    # the fit's weights are these at its estimate (computed at the search's, a step before:
    # to 5 %), not the data's own, which differ from them by |H_m/H|² (tens of per cent here)
    result = fit_frequency_response(data, fc.KNEE.n)
    x_fit = problem.start(result.estimate, result.delay, result.friction or 0.0)
    x_fit[CUBIC] = result.cubic or 0.0
    at_fit = model_coherence_weight(problem, x_fit, data.coherence)
    used = result.weights[0] > 0
    assert used.sum() > 0.9 * used.size
    np.testing.assert_allclose(result.weights[0][used], at_fit[used], rtol=0.05)
    own = coherence_weight(data)
    assert own is not None
    assert np.max(np.abs(own[used] / at_fit[used] - 1)) > 0.2


def test_the_coherence_selection_does_not_see_a_points_own_error() -> None:
    """A point's |H| raised 1.5× (its coherence as an analyser computes it from the same
    spectra: ``γ²/(1 − γ²)`` 2.25× larger): the measure the selection uses stays the same."""
    f = np.geomspace(1.0, 1000.0, 200)
    H = fc.frf(fc.KNEE, f)
    ratio = np.full(f.size, 1.5)  # γ² = 0.6
    before = FrequencyData(f, H, ratio / (1 + ratio))
    k = 120
    H2, r2 = H.copy(), ratio.copy()
    H2[k] *= 1.5
    r2[k] *= 2.25
    after = FrequencyData(f, H2, r2 / (1 + r2))
    assert after.coherence is not None
    assert after.coherence[k] > 0.75  # its own: 0.6 → 0.77
    assert identify.local_coherence(after)[k] == pytest.approx(
        identify.local_coherence(before)[k], rel=1e-12
    )
    # select_band goes by it: points 160–180 (260–520 Hz, where |H| is smooth) below the
    # threshold (γ² = 0.47), and point 170's |H| raised 1.5× by its noise, lifting its own γ²
    # to 0.67: left out all the same
    j = 170
    low = ratio.copy()
    low[160:181] = 0.9
    lifted, H3 = low.copy(), H.copy()
    lifted[j] *= 2.25
    H3[j] *= 1.5
    block = list(range(160, 181))
    others = [i for i in block if i not in (j - 2, j + 2)]
    for r, h, out in ((low, H, block), (lifted, H3, others)):
        chosen = identify.select_band(FrequencyData(f, h, r / (1 + r)), min_coherence=0.5)
        assert f[j] not in chosen.freq_Hz
        # the whole block left out; with point 170 raised, 168 and 172 are kept: their measure
        # interpolates its |H| (its error moves its neighbours' selection, not its own)
        assert set(f) - set(chosen.freq_Hz) == set(f[out])
    # ... unless the coherence was computed apart from the response: then as it is
    apart = FrequencyData(f, H3, lifted / (1 + lifted), coherence_apart=True)
    assert f[j] in identify.select_band(apart, min_coherence=0.5).freq_Hz
    # the last three points unexcited (γ² = 0.02, a band's edge): dropped, their neighbours kept
    edge = ratio.copy()
    edge[-3:] = 0.02
    kept = identify.select_band(FrequencyData(f, H, edge / (1 + edge)), min_coherence=0.5)
    assert kept.freq_Hz.size == f.size - 3


@pytest.mark.slow  # eight logs simulated and fitted (about 20 s)
def test_angle_noise_does_not_bias_a_logs_fit() -> None:
    """Eight multisine logs with 1 mrad of white angle noise and a 16-bit encoder: J_M's
    errors average within 0.1 % of the truth (the data's own coherence for weights and
    selection put it 0.34 % low, several times the spread of that mean), and J_M, J_L, K
    each lie within ±3 reported standard errors."""
    u = fc.multisine(T, 10.0, (1.0, 1000.0), 0.2, seed=4)
    errors = []
    for seed in range(1, 9):
        log = fc.simulate(fc.KNEE, u, T=T, delay=1, angle_noise=1e-3, seed=seed)
        data, _ = _log_data(log)
        result = fit_frequency_response(data, fc.KNEE.n)
        for key in ("J_M", "J_L", "K"):
            true, est = getattr(fc.KNEE, key), float(getattr(result.estimate, key))
            assert abs(est - true) <= 3 * result.standard_error[key], (seed, key, est)
        errors.append(float(result.estimate.J_M) / fc.KNEE.J_M - 1)
    assert abs(float(np.mean(errors))) < 1e-3, errors
