"""`srcdob run` on studies unlike the 10 kHz knee (issue 9, item 1): the matrix of
tests/matrix_studies.py, and random valid studies in the same ranges (hypothesis). Each run
ends with exit 0, or exit 1 with its reason on stderr, never a traceback or exit 2; every claim
of the gains.json it writes holds when re-evaluated (:func:`srcdob.pipeline.check_table`)."""

from __future__ import annotations

import json
import math
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from matrix_studies import EARLY_RUNS, MATRIX, Run

from srcdob.cli import main
from srcdob.optimise.tables import from_json
from srcdob.pipeline import check_table

# the exit code each study of the matrix gives, and why it is 1 where it is
EXPECTED: dict[str, tuple[int, str]] = {
    "knee-1kHz": (0, ""),
    "knee-100Hz": (0, ""),
    "knee-20kHz-no-delay": (0, ""),
    "knee-delay-3": (0, ""),
    "direct-drive-n1": (1, "infeasible"),
    "undamped": (1, "infeasible"),
    "resonance-2Hz": (0, ""),
    "resonance-500Hz": (0, ""),
    "resonance-1kHz-at-1kHz": (0, ""),
    "gear-200": (0, ""),
}


def _run(tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str]) -> tuple[int, str, Path]:
    config = tmp_path / "study.toml"
    config.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    code = main(["run", "--config", str(config), "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    return code, captured.err, out


def _claims_hold(out: Path) -> None:
    gains = out / "tuning" / "gains.json"
    if gains.exists():
        assert check_table(from_json(gains.read_text(encoding="utf-8"))) == []


# the case of the fast suite (a whole run, about 25 s); every other one is slow
FAST = ("knee-1kHz",)
CASES = [pytest.param(n, marks=[] if n in FAST else [pytest.mark.slow]) for n in sorted(MATRIX)]


def test_matrix_covers_the_issue() -> None:
    assert set(EXPECTED) == set(MATRIX)
    assert len(MATRIX) >= 8
    assert set(FAST) < set(MATRIX)


@pytest.fixture(scope="module")
def matrix_runs(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> dict[str, tuple[int, str, Path]]:
    """`srcdob run` on every study of the matrix that this session tests, two at a time (a
    process each: the runs are independent and the machine has two cores): name -> (exit code,
    stderr, output folder). The fast suite's runs were started when the session began
    (``tests/conftest.py``, on the second core while the other tests run); they are waited for
    here."""
    early = {run.name: run for run in request.config.stash.get(EARLY_RUNS, [])}
    root = tmp_path_factory.mktemp("matrix")
    selected = sorted(
        {
            str(item.callspec.params["name"])
            for item in request.session.items
            if isinstance(item, pytest.Function) and item.originalname == "test_matrix_study_runs"
        }
    )

    def one(name: str) -> tuple[int, str, Path]:
        run = early.get(name) or Run.start(name, root)
        code, stdout, stderr, out = run.result()
        assert "Traceback" not in stderr + stdout, stderr
        return code, stderr, out

    with ThreadPoolExecutor(max_workers=2) as pool:
        return dict(zip(selected, pool.map(one, selected), strict=True))


@pytest.mark.parametrize("name", CASES)
def test_matrix_study_runs(matrix_runs: dict[str, tuple[int, str, Path]], name: str) -> None:
    code, err, out = matrix_runs[name]
    expected, reason = EXPECTED[name]
    assert code == expected, err
    if code == 1:
        assert reason in err
    assert (out / "report.html").is_file()
    assert (out / "report.pdf").is_file()
    _claims_hold(out)
    summary = json.loads((out / "analysis" / "summary.json").read_text(encoding="utf-8"))
    if name == "knee-1kHz":  # the paper's gains are unstable at 1 kHz: the tuned ones are shown
        assert summary["label"] == "tuned"
        assert summary["controllers"]["src+srcdob"]["omega_C"] == pytest.approx(
            json.loads((out / "tuning" / "gains.json").read_text(encoding="utf-8"))["rows"][0][
                "omega_C"
            ]
        )
        # the analysed designs are the tuned ones: the margins tables list each once
        true, over = _report_table(out, "margins-true"), _report_table(out, "margins-range")
        pairs = [(str(r[0]), str(r[1])) for r in true]
        assert len(pairs) == len(set(pairs)) == 4, pairs
        names = [str(r[0]) for r in over]
        assert sorted(names) == ["['PID+DOB, tuned']", "['SRC+SRCDOB, tuned']"], names
    if name == "knee-20kHz-no-delay":  # the paper's gains fit: they are what is analysed
        assert "label" not in summary


def _report_table(out: Path, table_id: str) -> list[list[object]]:
    """The rows of the table ``table_id`` of the run's report data."""
    found: list[list[list[object]]] = []

    def walk(node: object) -> None:
        if isinstance(node, dict):
            if node.get("id") == table_id and "rows" in node:
                found.append(node["rows"])
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    walk(json.loads((out / "report" / "report.json").read_text(encoding="utf-8")))
    assert len(found) == 1, (table_id, len(found))
    return found[0]


def _random_study(  # noqa: PLR0917 (the six numbers of a study)
    fs: float, delay: int, n: float, f_r: float, zeta: float, r: float
) -> str:
    """A study with sampling ``fs`` Hz, resonance ``f_r`` Hz of damping ratio about ``zeta``,
    reflected load-to-motor inertia ratio ``r`` and gear ratio ``n``."""
    J_M = 4e-5
    J_L = r * n**2 * J_M
    w_r = 2 * math.pi * f_r
    K = w_r**2 * J_M / (1 + 1 / r)
    B_L = 2 * zeta * w_r * J_L
    B_M = 0.01 * 2 * zeta * w_r * J_M
    return (
        f'name = "random"\n[plant]\nJ_M = {J_M!r}\nB_M = {B_M!r}\nJ_L = {J_L!r}\n'
        f"B_L = {B_L!r}\nK = {K!r}\nn = {n!r}\n[uncertainty]\n"
        f"J_L = [{0.5 * J_L!r}, {3 * J_L!r}]\n[implementation]\n"
        f"sample_time = {1 / fs!r}\ndelay_samples = {delay}\n"
    )


def _log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(math.log(lo), math.log(hi)).map(lambda x: float(f"{math.exp(x):.4g}"))


@pytest.mark.slow
@settings(
    # one whole `srcdob run` per example: one in CI; SRCDOB_RANDOM_STUDIES=N for more
    max_examples=int(os.environ.get("SRCDOB_RANDOM_STUDIES", "1")),
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    fs=_log_uniform(100.0, 20000.0),
    delay=st.integers(0, 3),
    n=_log_uniform(1.0, 200.0),
    f_r=_log_uniform(2.0, 1000.0),
    zeta=st.one_of(st.just(0.0), _log_uniform(1e-3, 0.2)),
    r=_log_uniform(0.05, 5.0),
)
def test_random_studies_run(  # noqa: PLR0917 (hypothesis passes parameters by name)
    tmp_path_factory: pytest.TempPathFactory,
    capsys: pytest.CaptureFixture[str],
    fs: float,
    delay: int,
    n: float,
    f_r: float,
    zeta: float,
    r: float,
) -> None:
    tmp_path = tmp_path_factory.mktemp("random")
    code, err, out = _run(tmp_path, _random_study(fs, delay, n, f_r, zeta, r), capsys)
    assert code in (0, 1), err
    if code == 1:  # an honest account: a line saying what failed
        assert any(line.startswith("srcdob ") for line in err.splitlines()), err
    _claims_hold(out)
