"""``srcdob fit`` and ``srcdob synth`` (issue 10): accuracy with fixed seeds, bad input, outputs."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from srcdob import identify
from srcdob.cli import main
from srcdob.errors import InputError
from srcdob.identify import FIT_KEYS, FrequencyData
from srcdob.optimise.fit import FitResult, fit_frequency_response
from srcdob.params import TwoInertiaParams, knee_params, load_study, parse_study

KNEE = knee_params()


def _frf(  # noqa: PLR0917
    p: TwoInertiaParams,
    lo: float = 1.0,
    hi: float = 1000.0,
    points: int = 500,
    noise: tuple[float, float] = (0.0, 0.0),
    seed: int = 1,
    gravity: float = 0.0,
) -> FrequencyData:
    f = np.geomspace(lo, hi, points)
    H = identify.response(p, 2 * np.pi * f, gravity=gravity)
    rng = np.random.default_rng(seed)
    H = H * (1 + noise[0] / 100 * rng.standard_normal(points))
    H = H * np.exp(1j * np.deg2rad(noise[1]) * rng.standard_normal(points))
    return FrequencyData(f, H)


def _errors(result: FitResult, p: TwoInertiaParams) -> dict[str, float]:
    return {k: float(getattr(result.estimate, k)) / float(getattr(p, k)) - 1 for k in FIT_KEYS}


def _check_noisy(result: FitResult, p: TwoInertiaParams) -> None:
    err = _errors(result, p)
    for key in ("J_M", "J_L", "K"):
        assert abs(err[key]) < 0.03, (key, err)
    assert abs(err["B_L"]) < 0.25, err
    for key in FIT_KEYS:  # the truth inside the reported ±3 standard errors
        true, est = float(getattr(p, key)), float(getattr(result.estimate, key))
        assert abs(est - true) <= 3 * result.standard_error[key], (key, est, true)


# ---------------------------------------------------------------------------------------------
# the model


def test_alias_model_is_the_exact_zoh_response() -> None:
    w = 2 * np.pi * np.geomspace(1.0, 2000.0, 300)
    exact = identify.response(KNEE, w, delay=1e-4, sample_time=1e-4)
    model = identify.model_response(KNEE, w, 1e-4, 1e-4)
    assert np.max(np.abs(model / exact - 1)) < 1e-5


def test_coefficients_round_trip() -> None:
    num, den = identify.coefficients(KNEE)
    assert den[0] == 0.0  # the free integrator
    est = identify.physical_from_coefficients(num[1:] / num[0], den[1:] / num[0], KNEE.n)
    assert est is not None
    for key in FIT_KEYS:
        assert est[key] == pytest.approx(getattr(KNEE, key), rel=1e-12)


# ---------------------------------------------------------------------------------------------
# accuracy


def test_noise_free_knee_every_parameter_within_0_1_percent() -> None:
    result = fit_frequency_response(_frf(KNEE), KNEE.n)
    err = _errors(result, KNEE)
    assert max(abs(e) for e in err.values()) < 1e-3, err
    assert abs(result.delay) < 1e-9
    assert result.warnings == ()


def test_noisy_knee_within_the_issue_bounds_and_b_m_flagged() -> None:
    result = fit_frequency_response(_frf(KNEE, noise=(2.0, 2.0)), KNEE.n)
    _check_noisy(result, KNEE)
    # the knee's B_M is ~1 % of the damping seen at the motor: barely determined, and said so
    assert result.relative_error("B_M") > 0.3
    assert any(w.startswith("B_M is not determined") for w in result.warnings)
    assert not any(w.startswith(("J_M", "J_L", "K ", "B_L")) for w in result.warnings)
    assert result.residuals.rms_phase_deg == pytest.approx(2.0, rel=0.15)


def test_time_log_chirp_with_quantisation_and_one_sample_delay() -> None:
    Ts, counts = 1e-4, 65536
    amplitude = KNEE.J_M * (2 * math.pi * 670) ** 2 * 100 * 2 * math.pi / counts
    log = identify.synth_log(
        KNEE, sample_time=Ts, duration=10.0, band_Hz=(6.2, 670.0), amplitude=amplitude,
        delay_samples=1, encoder_counts=counts, seed=1,
    )  # fmt: skip
    step = 2 * np.pi / counts
    assert np.allclose(log.theta_M / step, np.round(log.theta_M / step))  # quantised
    data = identify.select_band(identify.h1_estimate(log), min_coherence=0.5)
    result = fit_frequency_response(data, KNEE.n)
    err = _errors(result, KNEE)
    for key in ("J_M", "J_L", "K"):
        assert abs(err[key]) < 0.05, (key, err)
    assert result.delay == pytest.approx(Ts, rel=0.05)  # one sample (the hold is modelled)


def _joint(n: float, f_res: float) -> TwoInertiaParams:
    """A joint with its resonance at ``f_res`` Hz: J_L/n² = 2 J_M, modal damping ~5 %."""
    J_M = 1e-4
    JL = 2 * J_M
    w_a = 2 * math.pi * f_res / math.sqrt(3.0)
    K = w_a**2 * JL
    return TwoInertiaParams(
        J_M=J_M, B_M=0.02 * J_M * w_a, J_L=JL * n**2, B_L=0.1 * JL * w_a * n**2, K=K, n=n
    )


@pytest.mark.parametrize(("n", "f_res"), [(1.0, 5.0), (160.0, 5.0), (1.0, 500.0), (160.0, 500.0)])
def test_joints_unlike_the_knee(n: float, f_res: float) -> None:
    p = _joint(n, f_res)
    data = _frf(p, f_res / 30, f_res * 20, noise=(2.0, 2.0), seed=3)
    result = fit_frequency_response(data, n)
    _check_noisy(result, p)


def test_gravity_below_5_hz_excluded_by_band_gives_the_same_accuracy() -> None:
    # a gravity-like stiffness at the joint: the rigid body becomes a pendulum at ~1 Hz
    k_g = (2 * math.pi * 1.0) ** 2 * (KNEE.J_L + KNEE.n**2 * KNEE.J_M)
    distorted = _frf(KNEE, noise=(2.0, 2.0), gravity=k_g)
    clean = fit_frequency_response(
        identify.select_band(_frf(KNEE, noise=(2.0, 2.0)), (5.0, 1000.0)), KNEE.n
    )
    excluded = fit_frequency_response(identify.select_band(distorted, (5.0, 1000.0)), KNEE.n)
    _check_noisy(excluded, KNEE)
    for key in ("J_M", "J_L", "K"):
        assert abs(_errors(excluded, KNEE)[key]) < 0.03
        assert abs(_errors(clean, KNEE)[key]) < 0.03
    # kept in the data, the distortion matters: over the whole band J_L and K are off by > 3 %
    whole = fit_frequency_response(distorted, KNEE.n)
    assert min(abs(_errors(whole, KNEE)[key]) for key in ("J_L", "K")) > 0.03


def test_sampled_frf_with_the_delay_given_or_estimated() -> None:
    f = np.geomspace(1.0, 1000.0, 400)
    H = identify.response(KNEE, 2 * np.pi * f, delay=2e-4, sample_time=1e-4)
    data = FrequencyData(f, H)
    for delay in (None, 2e-4):
        result = fit_frequency_response(data, KNEE.n, delay=delay, sample_time=1e-4)
        assert max(abs(e) for e in _errors(result, KNEE).values()) < 1e-3
        assert result.delay == pytest.approx(2e-4, rel=1e-3)


def test_no_resonance_in_the_band_is_a_warning_naming_the_parameters() -> None:
    # only the band above the resonance: the motor inertia shows, the load side does not
    result = fit_frequency_response(_frf(KNEE, 150.0, 1000.0, noise=(1.0, 1.0)), KNEE.n)
    undetermined = {w.split()[0] for w in result.warnings if "not determined" in w}
    assert {"J_L", "K", "B_L"} <= undetermined
    assert "J_M" not in undetermined
    assert abs(_errors(result, KNEE)["J_M"]) < 0.01


# ---------------------------------------------------------------------------------------------
# the commands


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out, err = capsys.readouterr()
    return code, out, err


def test_synth_then_fit_writes_a_study_the_other_commands_load(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = tmp_path / "knee.csv"
    code, _, _ = _run(
        ["synth", "frf", "--out", str(data), "--noise", "2", "2", "--seed", "7"], capsys
    )
    assert code == 0
    again = tmp_path / "again.csv"
    assert (
        _run(["synth", "frf", "--out", str(again), "--noise", "2", "2", "--seed", "7"], capsys)[0]
        == 0
    )
    assert again.read_bytes() == data.read_bytes()  # deterministic with the seed
    out = tmp_path / "fit"
    code, text, err = _run(["fit", str(data), "--gear-ratio", "120", "--out", str(out)], capsys)
    assert code == 0, err
    assert "J_L" in text
    assert "warning: B_M is not determined" in err
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        ".srcdob-output", "fit.json", "fit.pdf", "fit.png", "fit.svg", "study.toml",
    ]  # fmt: skip
    study = load_study(out / "study.toml")
    assert study.source["kind"] == "fit"
    assert study.source["data"] == "knee.csv"
    lo, hi = study.uncertainty["J_L"]
    assert lo < study.plant.J_L < hi
    assert pytest.approx(KNEE.J_L, rel=0.03) == study.plant.J_L
    record = json.loads((out / "fit.json").read_text("utf-8"))
    assert set(record["standard_error"]) == {*FIT_KEYS, "delay"}
    assert record["correlation"]["names"] == [*FIT_KEYS, "delay"]
    assert record["settings"]["gear_ratio"] == 120.0
    # byte-identical when run again
    out2 = tmp_path / "fit2"
    assert _run(["fit", str(data), "--gear-ratio", "120", "--out", str(out2)], capsys)[0] == 0
    for name in names:
        assert (out / name).read_bytes() == (out2 / name).read_bytes(), name


def test_synth_log_then_fit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = tmp_path / "log.csv"
    assert _run(["synth", "log", "--out", str(data), "--duration", "4"], capsys)[0] == 0
    out = tmp_path / "fit"
    args = ["fit", str(data), "--gear-ratio", "120", "--out", str(out), "--formats", "png"]
    code, _, err = _run(args, capsys)
    assert code == 0, err
    study = load_study(out / "study.toml")
    assert study.implementation.sample_time == 1e-4
    assert study.implementation.delay_samples == 1
    for key in ("J_M", "J_L", "K"):
        assert getattr(study.plant, key) == pytest.approx(getattr(KNEE, key), rel=0.05)


def test_the_report_shows_the_fit(tmp_path: Path) -> None:
    from srcdob.pipeline import run_study
    from srcdob.reports import report as rep

    text = (
        'name = "fitted"\n[plant]\nJ_M = 4e-5\nB_M = 1e-5\nJ_L = 0.1\nB_L = 10.0\nK = 1.05\n'
        "n = 120\n[uncertainty]\nJ_L = [0.09, 0.11]\n[source]\n"
        'kind = "fit"\ndata = "knee.csv"\nfit = "fit.json"\npoints = 500\n'
        "band_Hz = [1.0, 1000.0]\nrms_mag_dB = 0.16\nrms_phase_deg = 2.1\n"
        "relative_standard_error = { J_M = 0.001, B_M = 4.5, J_L = 0.008, B_L = 0.02, K = 0.009 }\n"
        'warnings = ["B_M is not determined by the data"]\n'
    )
    study = parse_study(tomllib.loads(text))
    results = run_study(study, skip=("derive", "analyse", "simulate", "tune", "certify"))
    html = rep.render_html(rep.roundtrip(rep.report_data(results, study_text=text)))
    assert "Identified from measurements." in html
    assert "knee.csv" in html
    assert "500 points" in html
    assert "B_M is not determined by the data" in html or "is not determined by the data" in html


def test_study_source_is_checked() -> None:
    base = {"plant": KNEE.as_dict()}
    assert parse_study(base).source == {}
    with pytest.raises(InputError, match=r"source\.kind"):
        parse_study({**base, "source": {"kind": "guess"}})
    with pytest.raises(InputError, match="unknown key"):
        parse_study({**base, "source": {"kinds": "fit"}})
    with pytest.raises(InputError, match=r"source\.points"):
        parse_study({**base, "source": {"points": 0}})


def _frf_text(rows: list[str], header: str = "freq_Hz,mag_dB,phase_deg") -> str:
    return header + "\n" + "\n".join(rows) + "\n"


def _good_rows(count: int = 20) -> list[str]:
    f = np.geomspace(1, 1000, count)
    H = identify.response(KNEE, 2 * np.pi * f)
    return [
        f"{float(a)!r},{float(20 * np.log10(abs(h)))!r},{float(np.rad2deg(np.angle(h)))!r}"
        for a, h in zip(f, H, strict=True)
    ]


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (_frf_text(_good_rows(5)), "5 frequency points; at least 10 needed"),
        (_frf_text(["0,1,2", *_good_rows()[1:]]), "freq_Hz = 0.0: must be > 0"),
        (
            _frf_text([*_good_rows()[:3], _good_rows()[1], *_good_rows()[4:]]),
            "must increase strictly",
        ),
        (
            _frf_text([*_good_rows()[:3], "5,nan,0", *_good_rows()[4:]]),
            "mag_dB = 'nan': not finite",
        ),
        (_frf_text(_good_rows(), "freq_Hz,mag_db,phase_deg"), "did you mean 'mag_dB'"),
        (_frf_text(_good_rows(), "freq_Hz,mag_dB"), "needs columns mag_dB and phase_deg"),
    ],
)
def test_bad_frequency_data_is_exit_2_naming_the_problem(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, needle: str
) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text, "utf-8")
    code, _, err = _run(
        ["fit", str(path), "--gear-ratio", "120", "--out", str(tmp_path / "o")], capsys
    )
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert needle in err, err
    assert not (tmp_path / "o").exists()


def test_bad_options_are_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "ok.csv"
    path.write_text(_frf_text(_good_rows()), "utf-8")
    out = ["--out", str(tmp_path / "o")]
    for extra, needle in (
        (["--gear-ratio", "0"], "--gear-ratio = 0.0: must be a finite number in [0.001, 1e+06]"),
        (["--gear-ratio", "-3"], "--gear-ratio = -3.0"),
        (
            ["--gear-ratio", "120", "--band", "2000", "3000"],
            "--band = [2000.0, 3000.0]: 0 frequency points left",
        ),
        (
            ["--gear-ratio", "120", "--exclude", "0", "5000"],
            "--exclude = [0.0, 5000.0]: 0 frequency points left",
        ),
    ):
        code, _, err = _run(["fit", str(path), *extra, *out], capsys)
        assert code == 2, err
        assert needle in err, (extra, err)


def test_a_log_with_nonuniform_times_is_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    t = np.arange(2000) * 1e-4
    t[1000:] += 0.5e-4  # a dropped half sample
    rows = [f"{float(a)!r},{math.sin(a)!r},{math.cos(a)!r}" for a in t]
    path = tmp_path / "log.csv"
    path.write_text("t,T_M,theta_M\n" + "\n".join(rows) + "\n", "utf-8")
    code, _, err = _run(
        ["fit", str(path), "--gear-ratio", "120", "--out", str(tmp_path / "o")], capsys
    )
    assert code == 2, err
    assert "sample times not uniform at data row 1001" in err, err


def test_gravity_band_down_weighted_from_the_command_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    k_g = (2 * math.pi * 1.0) ** 2 * (KNEE.J_L + KNEE.n**2 * KNEE.J_M)
    data = tmp_path / "gravity.csv"
    synth = ["synth", "frf", "--out", str(data), "--noise", "2", "2", "--gravity", repr(k_g)]
    assert _run(synth, capsys)[0] == 0
    fit = ["fit", str(data), "--gear-ratio", "120", "--formats", "png"]
    out = tmp_path / "fit"
    code, _, err = _run([*fit, "--down-weight", "0", "5", "0.001", "--out", str(out)], capsys)
    assert code == 0, err
    study = load_study(out / "study.toml")
    for key in ("J_M", "J_L", "K"):
        assert getattr(study.plant, key) == pytest.approx(getattr(KNEE, key), rel=0.03), key
    record = json.loads((out / "fit.json").read_text("utf-8"))
    assert record["settings"]["down_weight"] == [[0.0, 5.0, 0.001]]
    code, _, err = _run([*fit, "--down-weight", "0", "5", "0", "--out", str(out)], capsys)
    assert code == 2
    assert "FACTOR must be in (0, 1]" in err


def test_real_imag_and_coherence_columns(tmp_path: Path) -> None:
    f = np.geomspace(1.0, 1000.0, 300)
    H = identify.response(KNEE, 2 * np.pi * f)
    coherence = np.full(f.size, 0.98)
    coherence[:30] = 0.3  # below --min-coherence 0.5: left out
    rows = [
        f"{float(a)!r},{float(h.real)!r},{float(h.imag)!r},{float(c)!r}"
        for a, h, c in zip(f, H, coherence, strict=True)
    ]
    path = tmp_path / "ri.csv"
    path.write_text("# a comment\nfreq_Hz,real,imag,coherence\n" + "\n".join(rows) + "\n", "utf-8")
    data = identify.load_data(path)
    assert data.kind == "frf"
    assert np.allclose(data.H, H, rtol=1e-15)
    chosen = identify.select_band(data, min_coherence=0.5)
    assert chosen.freq_Hz.size == 270
    assert chosen.freq_Hz[0] == f[30]
    result = fit_frequency_response(chosen, KNEE.n)
    assert max(abs(e) for e in _errors(result, KNEE).values()) < 1e-3


def test_coherence_apart_is_used_as_given_and_recorded(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--coherence-apart``: a frequency response's coherence column taken as it is (the
    selection by the point's own coherence, the fit's weights from it), recorded in fit.json;
    exit 2 for a log (its coherence is computed from the log) and for data without one."""
    f = np.geomspace(1.0, 1000.0, 300)
    H = identify.response(KNEE, 2 * np.pi * f)
    coherence = np.full(f.size, 0.98)
    coherence[:30] = 0.3
    rows = [f"{float(a)!r},{float(h.real)!r},{float(h.imag)!r},{float(c)!r}"
            for a, h, c in zip(f, H, coherence, strict=True)]  # fmt: skip
    path = tmp_path / "ri.csv"
    path.write_text("freq_Hz,real,imag,coherence\n" + "\n".join(rows) + "\n", "utf-8")
    fit = ["fit", str(path), "--gear-ratio", "120", "--formats", "png"]
    code, _, err = _run([*fit, "--coherence-apart", "--out", str(tmp_path / "a")], capsys)
    assert code == 0, err
    record = json.loads((tmp_path / "a" / "fit.json").read_text("utf-8"))
    assert record["settings"]["coherence_apart"] is True
    code, _, err = _run([*fit, "--out", str(tmp_path / "b")], capsys)
    assert code == 0, err
    record = json.loads((tmp_path / "b" / "fit.json").read_text("utf-8"))
    assert record["settings"]["coherence_apart"] is False
    bare = tmp_path / "bare.csv"
    bare.write_text("\n".join(line.rsplit(",", 1)[0] for line in
                              path.read_text("utf-8").splitlines()) + "\n", "utf-8")  # fmt: skip
    code, _, err = _run(["fit", str(bare), "--gear-ratio", "120", "--coherence-apart",
                         "--out", str(tmp_path / "c")], capsys)  # fmt: skip
    assert code == 2
    assert "--coherence-apart" in err
    assert "has none" in err
    assert "Traceback" not in err
    log = tmp_path / "log.csv"
    assert main(["synth", "log", "--out", str(log), "--duration", "1"]) == 0
    capsys.readouterr()
    code, _, err = _run(["fit", str(log), "--gear-ratio", "120", "--coherence-apart",
                         "--out", str(tmp_path / "d")], capsys)  # fmt: skip
    assert code == 2
    assert "computed from the log" in err
    assert not (tmp_path / "d").exists()
