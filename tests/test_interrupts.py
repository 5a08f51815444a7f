"""The user is obeyed (issue 16): Ctrl-C and SIGTERM stop a command within a second or two
with exit 130 or 143 and the previous results intact, the study is read once, and no worker,
forkserver or resource tracker outlives a sweep however it ends."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from srcdob import interrupt
from srcdob.cli import main

STUDY = """name = "tiny"
[plant]
J_M = 4e-5
B_M = 1e-5
J_L = 0.1
B_L = 10.0
K = 1.05
n = 120
[uncertainty]
J_L = [0.08, 0.12]
[implementation]
sample_time = 1e-4
delay_samples = 1
[tuning]
multistart = 2
grid_points = 3
"""


def _tree(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def test_check_raises_once_a_signal_was_recorded() -> None:
    with interrupt.handled():
        interrupt.check()
        with pytest.raises(interrupt.Interrupted) as err:
            signal.raise_signal(signal.SIGTERM)  # the handler runs at once
        assert err.value.exit_code == 143
        with pytest.raises(interrupt.Interrupted):  # a solver swallowing it changes nothing
            interrupt.check()
    interrupt.check()  # outside the block: nothing pending
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def _swig_call() -> None:
    """A signal arriving inside C code called through SWIG: the handler's exception comes back
    as a SystemError."""
    try:
        signal.raise_signal(signal.SIGTERM)
    except KeyboardInterrupt as cause:
        raise SystemError("returned a result with an exception set") from cause


def _not_a_signal() -> None:
    raise ValueError("no signal")


def test_an_error_a_signal_caused_inside_a_c_extension_is_the_interrupt() -> None:
    """The handler's exception raised while casadi's C code runs comes back as a SystemError
    ("returned a result with an exception set", seen in CI); with the signal recorded, the
    block ends as interrupted (exit 143 here), not with the SystemError's traceback."""
    with interrupt.handled(), pytest.raises(SystemError):
        _swig_call()  # inside the block the error is the SystemError ...
    with pytest.raises(interrupt.Interrupted) as err, interrupt.handled():
        _swig_call()
    assert err.value.exit_code == 143  # ... and it leaves the block as the interrupt
    assert isinstance(err.value.__cause__, SystemError)
    with pytest.raises(ValueError, match="no signal"), interrupt.handled():
        _not_a_signal()  # without a signal: the error itself


def test_a_solve_that_swallows_ctrl_c_is_not_a_result(monkeypatch: pytest.MonkeyPatch) -> None:
    """IPOPT returns from an interrupted solve as if it had finished; the tuner does not go on
    with that point."""
    from srcdob.optimise import problem, tune
    from srcdob.params import default_study
    from srcdob.pipeline import tuning_spec

    study = default_study()
    calls = []
    real = problem.Problem.solve

    def interrupted_solve(self: problem.Problem, s: object, calibrate: bool = True) -> object:
        calls.append(s)
        interrupt._pending.append(signal.SIGINT)  # what the handler records; IPOPT "returns"
        return real(self, s, calibrate)

    monkeypatch.setattr(problem.Problem, "solve", interrupted_solve)
    try:
        with pytest.raises(interrupt.Interrupted):
            tune.tune_range(study, tuning_spec(study))
    finally:
        interrupt._pending.clear()
    assert len(calls) == 1  # stopped at the first solve


@pytest.mark.slow
@pytest.mark.parametrize(
    ("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)], ids=["SIGINT", "SIGTERM"]
)
def test_tune_stops_within_two_seconds_and_keeps_the_previous_set(
    tmp_path: Path, sig: signal.Signals, code: int
) -> None:
    out = tmp_path / "out"
    assert main(["tune", "--out", str(out)]) == 0
    before = _tree(out)
    for delay in (1.5, 3.0, 4.5):
        run = subprocess.Popen(
            [sys.executable, "-m", "srcdob.cli", "tune", "--out", str(out)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "MPLBACKEND": "Agg"},
        )
        time.sleep(delay)
        sent = time.perf_counter()
        run.send_signal(sig)
        _, err = run.communicate(timeout=60)
        took = time.perf_counter() - sent
        if run.returncode == 0:  # finished before the signal: nothing to check
            continue
        assert run.returncode == code, err
        assert took < 2.0, f"{took:.2f} s after the signal"
        assert err.strip().splitlines()[-1].endswith("previous results left as they were")
        assert "Traceback" not in err
        assert _tree(out) == before


def test_the_study_is_read_once(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Edited while the study runs, the report still shows the file that was run."""
    from srcdob.pipeline import run as stages

    study = tmp_path / "study.toml"
    study.write_text(STUDY, encoding="utf-8")
    real = stages.verify_study  # type: ignore[attr-defined]

    def edit_then_verify(arg: object, **options: object) -> object:
        study.write_text(STUDY.replace('name = "tiny"', 'name = "edited"'), encoding="utf-8")
        return real(arg, **options)  # type: ignore[arg-type]

    monkeypatch.setattr(stages, "verify_study", edit_then_verify)
    skips = [a for s in ("derive", "analyse", "simulate", "tune", "certify") for a in ("--skip", s)]
    out = tmp_path / "out"
    assert main(["run", "--config", str(study), "--out", str(out), "--quiet", *skips]) in (0, 1)
    data = json.loads((out / "report" / "report.json").read_text(encoding="utf-8"))
    text = json.dumps(data)
    assert hashlib.sha256(STUDY.encode()).hexdigest() in text
    assert hashlib.sha256(study.read_bytes()).hexdigest() not in text


def _survivors(tag: str) -> list[str]:
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            environ = Path(f"/proc/{pid}/environ").read_bytes()
        except OSError:
            continue
        if tag.encode() in environ:
            found.append(pid)
    return found


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/environ").exists(), reason="needs /proc")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_no_process_of_a_sweep_outlives_it(tmp_path: Path, sig: signal.Signals) -> None:
    study = tmp_path / "study.toml"
    study.write_text(STUDY, encoding="utf-8")
    tag = f"SRCDOB_SURVIVOR_TEST_{uuid.uuid4().hex}"
    argv = [sys.executable, "-m", "srcdob.cli", "sweep", "--config", str(study)]
    argv += ["--grid", "max_Ms=1.2:2.0:12", "--out", str(tmp_path / "out"), "--workers", "2"]
    run = subprocess.Popen(
        [*argv, "--quiet"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, tag: "1", "MPLBACKEND": "Agg"},
    )
    deadline = time.monotonic() + 60
    while len(_survivors(tag)) < 4 and time.monotonic() < deadline:  # workers started
        time.sleep(0.2)
    assert len(_survivors(tag)) >= 4, "the sweep's pool never started"
    run.send_signal(sig)
    run.wait(timeout=60)
    if sig != signal.SIGKILL:
        assert run.returncode == 128 + sig
    deadline = time.monotonic() + 10
    while _survivors(tag) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _survivors(tag) == []
