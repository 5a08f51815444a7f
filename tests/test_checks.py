"""Every identity of the derivation holds, and a broken identity is reported as failing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from srcdob.symbolic import checks
from srcdob.symbolic.model import gen
from srcdob.symbolic.src import SRCParameters

ALL = checks.run_checks()


@pytest.mark.parametrize("check", ALL, ids=[c.id for c in ALL])
def test_check_holds(check: checks.Check) -> None:
    assert check.holds, check.detail


def test_ids_unique_and_equations_are_strings() -> None:
    assert len({c.id for c in ALL}) == len(ALL)
    assert all(isinstance(e, str) for c in ALL for e in c.equations)


def test_cancellation_10_through_20_covered() -> None:
    covered = {e for c in ALL for e in c.equations}
    assert {"10", "17", "19", "20", "III-C"} <= covered


def _wrong_parameters(b_mn_zero: bool = False) -> SRCParameters:
    # γ without the gear ratio: the resonance is no longer cancelled
    n = gen("n")
    return SRCParameters(gen("J_Mn"), gen("B_Mn"), gen("J_Ln"), gen("B_Ln") / n)


def test_a_wrong_identity_fails(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(checks, "design_parameters", _wrong_parameters)
    failing = {c.id for c in checks.run_checks() if not c.holds}
    assert {"src-plant-nominal", "src-robust-to-K", "srcdob-nominal"} <= failing


def test_verify_exits_1_when_a_check_fails(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from srcdob.cli import main

    monkeypatch.setattr(checks, "design_parameters", _wrong_parameters)
    assert main(["verify"]) == 1
    assert "src-plant-nominal" in capsys.readouterr().out


def test_fixed_modes_fails_on_a_zero_characteristic(monkeypatch: pytest.MonkeyPatch) -> None:
    """A zero determinant would 'divide' anything: the check must not pass on it."""
    from srcdob.symbolic.model import Plant
    from srcdob.symbolic.ratio import Ratio, poly_ring
    from srcdob.symbolic.src import LoopResponses, closed_loop

    def zero_characteristic(
        controller: str,
        true: Plant,
        params: SRCParameters | None = None,
        observer: bool = True,
        C: Ratio | None = None,
    ) -> LoopResponses:
        loop = closed_loop(controller, true, params, observer, C)
        return LoopResponses(loop.matrix, poly_ring().zero)

    monkeypatch.setattr(checks, "closed_loop", zero_characteristic)
    results = {c.id: c.holds for c in checks.run_checks()}
    assert results["fixed-modes"] is False


def test_the_shipped_outcome_is_what_the_proof_says() -> None:
    """``srcdob run`` takes the checks' outcome from srcdob/data/verification.json when it was
    made from this symbolic code: it must say exactly what proving them says now (a stale
    file, after a change to the symbolic code or to sympy, fails here: regenerate it)."""
    from srcdob.symbolic import proven
    from srcdob.symbolic.errata import errata

    known = proven.shipped()
    assert known is not None, (
        "srcdob/data/verification.json is not that of this symbolic code: run "
        'python -c "import srcdob.symbolic.proven as p; p.regenerate()"'
    )
    assert known == (tuple(ALL), tuple(errata()))


def test_the_outcome_of_other_code_is_not_reused(tmp_path: Path) -> None:
    from srcdob.symbolic import proven

    data = json.loads(proven.SHIPPED.read_text(encoding="utf-8"))
    other = tmp_path / "verification.json"
    other.write_text(json.dumps(data | {"digest": "0" * 64}), encoding="utf-8")
    assert proven.shipped(other) is None
    other.write_text("{not json", encoding="utf-8")
    assert proven.shipped(other) is None
    assert proven.shipped(tmp_path / "missing.json") is None


def test_run_reuses_the_proof_and_verify_proves(monkeypatch: pytest.MonkeyPatch) -> None:
    from srcdob.params import default_study
    from srcdob.pipeline import verify_study
    from srcdob.reports.outputs import verification_text

    reused = verify_study(default_study(), reuse=True)
    assert not reused.proven_now
    assert reused.checks == tuple(ALL)
    assert "`srcdob verify` proves every one again" in verification_text(reused)
    monkeypatch.setattr(checks, "design_parameters", _wrong_parameters)
    proved = verify_study(default_study())  # srcdob verify: proves, so sees the broken code
    assert proved.proven_now
    assert not proved.holds
