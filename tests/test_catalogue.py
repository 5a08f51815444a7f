"""The catalogue of unusual and hostile inputs (issue 9): study fields, study files, command-line
flags, trajectories, gains files and output folders. For each: the exit code, exactly one line
on stderr naming the field or path, no traceback, and the output folder exactly as it was
before (compared file by file). ``python tests/test_catalogue.py`` prints the counts."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from catalogue_support import previous_results, snapshot

from srcdob.cli import main
from srcdob.io import MANIFEST

PLANT = {"J_M": "4e-5", "B_M": "1e-5", "J_L": "0.1", "B_L": "10.0", "K": "1.05", "n": "120"}
UNCERTAINTY = {"J_L": "[0.05, 0.3]"}
IMPLEMENTATION = {"sample_time": "1e-4", "delay_samples": "1"}


def study_text(
    plant: Mapping[str, str | None] | None = None,
    uncertainty: Mapping[str, str | None] | None = None,
    implementation: Mapping[str, str | None] | None = None,
    tuning: Mapping[str, str] | None = None,
    top: str = 'name = "catalogue"',
) -> str:
    """The knee study as TOML, with values replaced (``None`` removes a key); values are TOML
    literals, so a case can write ``"abc"``, ``nan`` or ``[1, 2]``."""

    def section(name: str, base: dict[str, str], changes: Mapping[str, str | None] | None) -> str:
        values: dict[str, str | None] = {**base, **(changes or {})}
        body = "".join(f"{k} = {v}\n" for k, v in values.items() if v is not None)
        return f"[{name}]\n{body}"

    text = (
        top
        + "\n"
        + section("plant", PLANT, plant)
        + section("uncertainty", UNCERTAINTY, uncertainty)
    )
    text += section("implementation", IMPLEMENTATION, implementation)
    if tuning:
        text += section("tuning", {}, dict(tuning))
    return text


@dataclass(frozen=True)
class Case:
    """``argv`` with ``{d}`` for the case's folder; ``files`` written there first (text or
    bytes); the expected exit code and a fragment of the one stderr line."""

    ident: str
    argv: tuple[str, ...]
    code: int
    needle: str
    files: dict[str, str | bytes] = field(default_factory=dict)
    setup: Callable[[Path], None] | None = None


def _run_study(ident: str, text: str | bytes, needle: str, code: int = 2) -> Case:
    return Case(
        ident,
        ("run", "--config", "{d}/study.toml", "--out", "{d}/out"),
        code,
        needle,
        {"study.toml": text},
    )


CASES: list[Case] = []

# --- study fields: every plant value, wrong in every way a file can be wrong -------------------
_BAD_LITERALS = {
    "negative": "-1.0",
    "nan": "nan",
    "inf": "inf",
    "string": '"abc"',
    "boolean": "true",
    "list": "[1, 2]",
    "table": "{ a = 1 }",
}
for _key in PLANT:
    for _kind, _literal in _BAD_LITERALS.items():
        CASES.append(
            _run_study(f"plant.{_key}-{_kind}", study_text({_key: _literal}), f"plant.{_key}")
        )
    CASES.append(_run_study(f"plant.{_key}-missing", study_text({_key: None}), _key))
for _key in ("J_M", "J_L", "K", "n"):  # zero is not physical here (B_M = B_L = 0 is allowed)
    CASES.append(_run_study(f"plant.{_key}-zero", study_text({_key: "0.0"}), f"plant.{_key}"))
CASES += [
    _run_study("plant-unknown-key", study_text({"J_m": "1.0"}), "J_m"),
    _run_study("plant-n-1e308", study_text({"n": "1e308"}), "plant"),
    _run_study("plant-J_M-1e-300", study_text({"J_M": "1e-300"}), "plant.J_M"),
    _run_study("plant-K-1e300", study_text({"K": "1e300"}), "plant"),
    _run_study(
        "plant-stiffness-too-soft-for-sampling",
        study_text({"K": "1e-9"}),
        "implementation.sample_time",
    ),
    _run_study(
        "plant-stiffness-too-stiff-for-sampling",
        study_text({"K": "1e14"}),
        "implementation.sample_time",
    ),
    _run_study("plant-not-a-table", 'name = "x"\nplant = 3\n', "plant"),
    _run_study("no-plant", 'name = "x"\n', "plant"),
]
# --- uncertainty ---------------------------------------------------------------------------
for _ident, _value, _needle in (
    ("inverted", "[0.3, 0.05]", "uncertainty.J_L"),
    ("scalar", "0.1", "uncertainty.J_L"),
    ("three", "[0.05, 0.1, 0.3]", "uncertainty.J_L"),
    ("negative", "[-0.1, 0.3]", "uncertainty.J_L"),
    ("zero", "[0.0, 0.3]", "uncertainty.J_L"),
    ("nan", "[nan, 0.3]", "uncertainty.J_L"),
    ("inf", "[0.05, inf]", "uncertainty.J_L"),
    ("strings", '["a", "b"]', "uncertainty.J_L"),
    ("empty", "[]", "uncertainty.J_L"),
):
    CASES.append(
        _run_study(f"uncertainty.J_L-{_ident}", study_text(uncertainty={"J_L": _value}), _needle)
    )
CASES += [
    _run_study("uncertainty-unknown-key", study_text(uncertainty={"J_X": "[1.0, 2.0]"}), "J_X"),
    _run_study(
        "uncertainty-K-negative", study_text(uncertainty={"K": "[-1.0, 2.0]"}), "uncertainty.K"
    ),
    _run_study("uncertainty-n-zero", study_text(uncertainty={"n": "[0.0, 2.0]"}), "uncertainty.n"),
]
# --- implementation ------------------------------------------------------------------------
for _ident, _changes, _needle in (
    ("sample_time-zero", {"sample_time": "0.0"}, "implementation.sample_time"),
    ("sample_time-negative", {"sample_time": "-1e-4"}, "implementation.sample_time"),
    ("sample_time-1e308", {"sample_time": "1e308"}, "implementation.sample_time"),
    ("sample_time-1e-300", {"sample_time": "1e-300"}, "implementation.sample_time"),
    ("sample_time-string", {"sample_time": '"fast"'}, "implementation.sample_time"),
    ("sample_time-nan", {"sample_time": "nan"}, "implementation.sample_time"),
    ("sample_time-1s", {"sample_time": "1.0"}, "implementation.sample_time"),
    ("delay-negative", {"delay_samples": "-1"}, "implementation.delay_samples"),
    ("delay-fraction", {"delay_samples": "1.5"}, "implementation.delay_samples"),
    ("delay-2000", {"delay_samples": "2000"}, "implementation.delay_samples"),
    ("delay-string", {"delay_samples": '"1"'}, "implementation.delay_samples"),
    ("delay-boolean", {"delay_samples": "true"}, "implementation.delay_samples"),
    ("unknown-key", {"sampletime": "1e-4"}, "sampletime"),
    ("torque_limit-negative", {"torque_limit": "-5.0"}, "implementation.torque_limit"),
    ("encoder-zero", {"motor_encoder_counts": "0"}, "implementation.motor_encoder_counts"),
    ("encoder-fraction", {"load_encoder_counts": "100.5"}, "implementation.load_encoder_counts"),
):
    CASES.append(
        _run_study(f"implementation.{_ident}", study_text(implementation=_changes), _needle)
    )
# --- [tuning] ------------------------------------------------------------------------------
for _ident, _changes, _needle in (
    ("horizon-1e6", {"horizon": "1e6"}, "tuning.horizon"),
    ("horizon-zero", {"horizon": "0.0"}, "tuning.horizon"),
    ("horizon-tiny", {"horizon": "1e-6"}, "tuning.horizon"),
    ("grid_points-100000", {"grid_points": "100000"}, "tuning.grid_points"),
    ("grid_points-1", {"grid_points": "1"}, "tuning.grid_points"),
    ("multistart-1000000", {"multistart": "1000000"}, "tuning.multistart"),
    ("multistart-zero", {"multistart": "0"}, "tuning.multistart"),
    ("bins-1000", {"bins": "1000"}, "tuning.bins"),
    ("bins-fraction", {"bins": "2.5"}, "tuning.bins"),
    ("max_Ms-1", {"max_Ms": "1.0"}, "tuning.max_Ms"),
    ("max_Ms-string", {"max_Ms": '"2"'}, "tuning.max_Ms"),
    ("disk-2", {"min_disk_margin": "2.0"}, "tuning.min_disk_margin"),
    ("gain-margin-negative", {"min_gain_margin_dB": "-1.0"}, "tuning.min_gain_margin_dB"),
    ("phase-margin-180", {"min_phase_margin_deg": "180.0"}, "tuning.min_phase_margin_deg"),
    ("decay-zero", {"min_decay_rate": "0.0"}, "tuning.min_decay_rate"),
    ("decay-above-sampling", {"min_decay_rate": "1e5"}, "tuning.min_decay_rate"),
    ("damping-1", {"min_damping": "1.0"}, "tuning.min_damping"),
    ("controller-unknown", {"controller": '"lqr"'}, "tuning.controller"),
    ("objective-unknown", {"objective": '"speed"'}, "tuning.objective"),
    ("mix_weight-2", {"mix_weight": "2.0"}, "tuning.mix_weight"),
    ("motor_weight-negative", {"motor_weight": "-1.0"}, "tuning.motor_weight"),
    ("bounds-above-nyquist", {"omega_Q_bounds": "[10.0, 40000.0]"}, "tuning.omega_Q_bounds"),
    ("bounds-inverted", {"omega_C_bounds": "[100.0, 10.0]"}, "tuning.omega_C_bounds"),
    ("bounds-negative", {"omega_C_bounds": "[-1.0, 10.0]"}, "tuning.omega_C_bounds"),
    ("bounds-scalar", {"omega_C_bounds": "100.0"}, "tuning.omega_C_bounds"),
    ("b_mn_zero-string", {"b_mn_zero": '"yes"'}, "tuning.b_mn_zero"),
    ("unknown-key", {"max_ms": "1.6"}, "max_Ms"),
):
    CASES.append(_run_study(f"tuning.{_ident}", study_text(tuning=_changes), _needle))
# --- the file itself -----------------------------------------------------------------------
CASES += [
    _run_study("name-empty", study_text(top='name = ""'), "name"),
    _run_study("name-number", study_text(top="name = 5"), "name"),
    _run_study("top-level-unknown-key", study_text(top='name = "x"\ncolour = "red"'), "colour"),
    _run_study("not-utf8", study_text().encode("utf-8") + "# é\n".encode("latin-1"), "not UTF-8"),
    _run_study("utf16", study_text().encode("utf-16"), "not UTF-8"),
    _run_study("toml-syntax", "name = \n[plant", "not valid TOML"),
    _run_study("toml-5000-deep", "a = " + "[" * 5000 + "]" * 5000 + "\n", "--config"),
    _run_study("empty-file", "", "plant"),
    _run_study("binary", bytes(range(256)), "--config"),
    _run_study("too-large", "# " + "x" * (2 << 20) + "\n" + study_text(), "larger than"),
    Case(
        "config-missing", ("run", "--config", "{d}/nope.toml", "--out", "{d}/out"), 2, "nope.toml"
    ),
    Case("config-is-folder", ("run", "--config", "{d}", "--out", "{d}/out"), 2, "--config"),
    Case("config-dev-zero", ("run", "--config", "/dev/zero", "--out", "{d}/out"), 2, "/dev/zero"),
]
# --- command-line flags --------------------------------------------------------------------
_OUT = ("--out", "{d}/out")
CASES += [
    Case("flag-unknown", ("run", "--colour", "red", *_OUT), 2, "unrecognized arguments"),
    Case("flag-skip-unknown", ("run", "--skip", "everything", *_OUT), 2, "--skip"),
    Case("command-unknown", ("frobnicate",), 2, "invalid choice"),
    Case("analyse-omega-C-negative", ("analyse", "--omega-C", "-1", *_OUT), 2, "--omega-C"),
    Case("analyse-omega-Q-nan", ("analyse", "--omega-Q", "nan", *_OUT), 2, "--omega-Q"),
    Case("analyse-omega-C-inf", ("analyse", "--omega-C", "inf", *_OUT), 2, "--omega-C"),
    Case("analyse-omega-text", ("analyse", "--pid-omega-C", "fast", *_OUT), 2, "--pid-omega-C"),
    Case("analyse-sweep-points-1", ("analyse", "--sweep-points", "1", *_OUT), 2, "--sweep-points"),
    Case(
        "analyse-true-JL-zero", ("analyse", "--true-JL-factor", "0", *_OUT), 2, "--true-JL-factor"
    ),
    Case("analyse-formats-bad", ("analyse", "--formats", "gif", *_OUT), 2, "--formats"),
    Case("analyse-formats-empty", ("analyse", "--formats", "", *_OUT), 2, "--formats"),
    Case(
        "simulate-torque-limit-negative",
        ("simulate", "--torque-limit", "-1", *_OUT),
        2,
        "--torque-limit",
    ),
    Case(
        "simulate-encoder-zero",
        ("simulate", "--motor-encoder-counts", "0", *_OUT),
        2,
        "--motor-encoder-counts",
    ),
    Case("simulate-scenario-unknown", ("simulate", "--scenario", "jump", *_OUT), 2, "--scenario"),
    Case(
        "simulate-trajectory-without-tracking",
        ("simulate", "--scenario", "load-step", "--trajectory", "{d}/t.csv", *_OUT),
        2,
        "--trajectory",
        {"t.csv": "t,theta_L_ref\n0,0\n"},
    ),
    Case("tune-controller-unknown", ("tune", "--controller", "lqr", *_OUT), 2, "--controller"),
    Case("derive-without-out", ("derive",), 2, "--out"),
    Case("certify-loop-unknown", ("certify", "--loop", "quantum", *_OUT), 2, "--loop"),
    Case("report-from-missing", ("report", "--from", "{d}/nothing"), 2, "nothing"),
    Case(
        "report-from-and-config", ("report", "--from", "{d}", "--config", "{d}/s.toml"), 2, "--from"
    ),
]
# --- trajectories (simulate --trajectory) ----------------------------------------------------
_TRAJ = ("simulate", "--scenario", "tracking", "--trajectory", "{d}/t.csv", *_OUT)


def _rows(values: list[tuple[str, str]], header: str = "t,theta_L_ref") -> str:
    return header + "\n" + "".join(f"{t},{r}\n" for t, r in values)


_UNIFORM = [(f"{k * 1e-4:.4f}", "0.0") for k in range(50)]
for _ident, _text, _needle in (
    ("empty", "", "empty"),
    ("header-only", "t,theta_L_ref\n", "at least two samples"),
    ("missing-column", _rows(_UNIFORM, "t,theta"), "theta_L_ref"),
    ("text-value", _rows([*_UNIFORM[:5], ("0.0005", "up")]), "theta_L_ref"),
    ("nan", _rows([*_UNIFORM[:5], ("0.0005", "nan")]), "theta_L_ref"),
    ("inf-time", _rows([*_UNIFORM[:5], ("inf", "0")]), "t"),
    ("huge-angle", _rows([*_UNIFORM[:5], ("0.0005", "1e300")]), "theta_L_ref"),
    ("time-backwards", _rows([("0.0", "0"), ("0.0002", "0"), ("0.0001", "0")]), "t"),
    ("wrong-rate", _rows([(f"{k * 1e-3:.3f}", "0") for k in range(50)]), "sample"),
    ("non-uniform", _rows([("0.0", "0"), ("0.0001", "0"), ("0.0003", "0"), ("0.0004", "0")]), "t"),
):
    CASES.append(Case(f"trajectory-{_ident}", _TRAJ, 2, _needle, {"t.csv": _text}))
CASES += [
    Case("trajectory-not-utf8", _TRAJ, 2, "not UTF-8", {"t.csv": b"t,theta_L_ref\n0,\xff\n"}),
    Case("trajectory-missing", _TRAJ, 2, "t.csv"),
    Case(
        "trajectory-dev-zero",
        ("simulate", "--scenario", "tracking", "--trajectory", "/dev/zero", *_OUT),
        2,
        "/dev/zero",
    ),
]
# --- gains files (certify --gains) -----------------------------------------------------------
_GAINS = ("certify", "--gains", "{d}/gains.json", *_OUT)
for _ident, _text, _needle in (
    ("empty", "", "--gains"),
    ("not-json", "rows = 3", "not a gains.json"),
    ("json-list", "[]", "not a gains.json"),
    ("empty-object", "{}", "not a gains.json"),
    ("rows-not-list", json.dumps({"rows": 3}), "--gains"),
    ("json-100000-deep", "[" * 100000 + "]" * 100000, "nested too deeply"),
    ("nan-literal", '{"rows": [NaN]}', "--gains"),
):
    CASES.append(Case(f"gains-{_ident}", _GAINS, 2, _needle, {"gains.json": _text}))
CASES += [
    Case("gains-not-utf8", _GAINS, 2, "not UTF-8", {"gains.json": b'{"rows": "\xfe"}'}),
    Case("gains-missing", _GAINS, 2, "gains.json"),
]


# --- output folders --------------------------------------------------------------------------
def _read_only(d: Path) -> None:
    (d / "ro").mkdir()
    (d / "ro").chmod(0o500)


CASES += [
    Case("out-is-file", ("derive", "--out", "{d}/file"), 2, "is not a folder", {"file": "mine\n"}),
    Case("out-dev-null", ("derive", "--out", "/dev/null"), 2, "/dev/null"),
    Case("out-under-file", ("derive", "--out", "{d}/file/sub"), 2, "not a folder", {"file": "x"}),
    Case(
        "out-foreign-folder",
        ("derive", "--out", "{d}/mine"),
        2,
        "did not write",
        {"mine/notes.txt": "my notes\n"},
    ),
    Case("run-out-is-file", ("run", "--out", "{d}/file"), 2, "is not a folder", {"file": "x"}),
    Case(
        "tune-out-foreign",
        ("tune", "--out", "{d}/mine"),
        2,
        "did not write",
        {"mine/gains.md": "keep me\n"},
    ),
]


# --- what srcdob did not write is never replaced (issue 16): the earlier run's folder
def _add_notes(d: Path) -> None:
    (d / "out" / "my-notes.txt").write_text("mine\n", encoding="utf-8")


def _edit_output(d: Path) -> None:
    (d / "out" / "summary.json").write_text('{"edited": true}\n', encoding="utf-8")


def _stray_manifest(d: Path) -> None:
    home = d / "home"
    home.mkdir()
    (home / ".bashrc").write_text("alias ll='ls -l'\n", encoding="utf-8")
    (home / "work.txt").write_text("mine\n", encoding="utf-8")
    (home / MANIFEST).write_text(".bashrc\nwork.txt\n", encoding="utf-8")


def _fifo(d: Path) -> None:
    os.mkfifo(d / "fifo.toml")


def _fifo_out(d: Path) -> None:
    os.mkfifo(d / "fifo.csv")


CASES += [
    Case(
        "out-user-file-added", ("derive", "--out", "{d}/out"), 2, "my-notes.txt", setup=_add_notes
    ),
    Case(
        "out-output-edited", ("derive", "--out", "{d}/out"), 2, "changed since", setup=_edit_output
    ),
    Case(
        "out-stray-manifest",
        ("derive", "--out", "{d}/home"),
        2,
        "did not write",
        setup=_stray_manifest,
    ),
    Case(
        "tune-out-user-file-added",
        ("tune", "--out", "{d}/out"),
        2,
        "my-notes.txt",
        setup=_add_notes,
    ),
    Case(
        "synth-out-folder",
        ("synth", "frf", "--out", "{d}/folder"),
        2,
        "over a file",
        {"folder/x": "x"},
    ),
    Case("synth-out-device", ("synth", "frf", "--out", "/dev/null"), 2, "over a file"),
    Case(
        "synth-out-fifo",
        ("synth", "frf", "--out", "{d}/fifo.csv"),
        2,
        "over a file",
        setup=_fifo_out,
    ),
    Case(
        "config-fifo-no-writer",
        ("verify", "--config", "{d}/fifo.toml"),
        2,
        "nobody writes",
        setup=_fifo,
    ),
    Case("config-dev-null", ("verify", "--config", "/dev/null"), 2, "is empty"),
    Case(
        "config-too-many-keys",
        ("verify", "--config", "{d}/keys.toml"),
        2,
        "more than 10000 keys",
        {"keys.toml": "".join(f"k{i:x}.a = 1\n" for i in range(20000))},
    ),
    Case(
        "sweep-scheduler-garbage",
        ("sweep", "--grid", "max_Ms=1.5", "--scheduler", "garbage", *_OUT),
        2,
        "--scheduler",
    ),
    Case(
        "sweep-scheduler-empty",
        ("sweep", "--grid", "max_Ms=1.5", "--scheduler", "", *_OUT),
        2,
        "--scheduler",
    ),
    Case(
        "sweep-scheduler-http",
        ("sweep", "--grid", "max_Ms=1.5", "--scheduler", "http://127.0.0.1:8787", *_OUT),
        2,
        "dashboard",
    ),
]

if os.geteuid() != 0:  # root writes into read-only folders
    CASES.append(
        Case("out-read-only", ("derive", "--out", "{d}/ro/out"), 2, "ro", setup=_read_only)
    )


@pytest.mark.parametrize("case", CASES, ids=[c.ident for c in CASES])
def test_catalogue(tmp_path: Path, capsys: pytest.CaptureFixture[str], case: Case) -> None:
    for name, content in case.files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")
    previous_results(tmp_path)
    if case.setup is not None:
        case.setup(tmp_path)
    before = snapshot(tmp_path)
    argv = [a.replace("{d}", str(tmp_path)) for a in case.argv]
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse's own errors
        code = int(exit_.code or 0)
    captured = capsys.readouterr()
    err = captured.err
    assert code == case.code, err
    assert "Traceback" not in err + captured.out
    lines = [line for line in err.splitlines() if line.strip()]
    problem = [
        line for line in lines if not line.startswith("usage:") and not line.startswith("  ")
    ]
    assert len(problem) == 1, err  # argparse prints its usage lines before the one error line
    assert case.needle in problem[0], err
    assert snapshot(tmp_path) == before  # nothing written, nothing removed


def category(case: Case) -> str:
    """The kind of input a case is about."""
    ident = case.ident
    if "-out" in ident or ident.startswith("out-"):
        return "output folders"
    for prefix, name in (("trajectory", "trajectories"), ("gains", "gains files")):
        if ident.startswith(prefix):
            return name
    if ident.startswith(("plant", "uncertainty", "implementation", "tuning", "name", "top")):
        return "study fields"
    if case.argv[1:3] == ("--config", "{d}/study.toml") or ident.startswith(("config", "no-")):
        return "study files"
    return "command-line flags"


def counts() -> dict[str, int]:
    """How many cases of each kind, and by exit code."""
    out: dict[str, int] = {"cases": len(CASES)}
    for case in CASES:
        kind = category(case)
        out[kind] = out.get(kind, 0) + 1
        out[f"exit {case.code}"] = out.get(f"exit {case.code}", 0) + 1
    return out


if __name__ == "__main__":
    json.dump(counts(), sys.stdout, indent=1)
    print()
