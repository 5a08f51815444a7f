"""The paper's printed equations against the derivation."""

from __future__ import annotations

import pytest

from srcdob.symbolic.errata import errata

FOUND = {e.equation: e for e in errata()}

EXPECTED = {
    "1": "holds",
    "2": "holds",
    "3": "wrong",
    "4": "wrong",
    "5": "holds",
    "6": "convention",
    "7": "holds",
    "8": "holds",
    "10": "holds",
    "11": "holds",
    "14": "holds",
    "16": "holds",
    "17": "wrong",
    "19": "holds",
    "20": "holds",
    "II-B": "wrong",
    "IV, VI": "wrong",
    "V-B": "wrong",
    "III-A": "convention",
}


@pytest.mark.parametrize(("equation", "status"), EXPECTED.items(), ids=list(EXPECTED))
def test_status(equation: str, status: str) -> None:
    assert FOUND[equation].status == status, FOUND[equation].note


def test_every_printed_equation_is_listed() -> None:
    assert {str(i) for i in range(1, 22)} <= set(FOUND)


def test_wrong_entries_give_the_derived_form() -> None:
    for e in FOUND.values():
        assert e.printed
        assert e.derived
        if e.status == "wrong" and e.equation.isdigit():
            assert e.printed != e.derived


def test_erratum_17_names_the_differing_terms() -> None:
    note = FOUND["17"].note
    assert "T_M, d_M, d_L terms differ" in note
    assert "the corrected form: verified" in note
    # the diagnosis is computed: T_M term = −s × printed, d_M with s, d_L with n s, swaps harmless
    assert "−s times the printed one (checked" in note
    assert "holds with s for J_M s (checked)" in note
    assert "holds with n s for J_M s (checked)" in note
    assert "P_ML = P_LM (checked" in note
    assert "True" not in note
    assert "False" not in note


def test_resonance_numbers_from_table_one() -> None:
    note = FOUND["II-B"].note
    assert "67.0 Hz" in note
    assert "61.9 Hz" in note
