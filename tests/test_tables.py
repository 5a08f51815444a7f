"""Tests of srcdob/optimise/tables.py and srcdob/reports/gain_tables.py: gain rows, gains.json
round trip and the five writers (one file for both: the writers are only meaningful on tables)."""

from __future__ import annotations

import csv
import io
import json
import math
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from numpy.testing import assert_allclose

from srcdob.controllers import pid_gains
from srcdob.errors import InputError
from srcdob.optimise.config import geometric_bins
from srcdob.optimise.tables import (
    DifferenceEquation,
    GainRow,
    GainTable,
    from_json,
    gain_fields,
    to_json,
)
from srcdob.params import Implementation, knee_params
from srcdob.reports.gain_tables import to_c_header, to_csv, to_latex, to_markdown

TS = 1e-4
PLANT = knee_params()
J_L_RANGE = (0.05, 0.3)


def _blocks(omega_Q: float | None) -> dict[str, DifferenceEquation]:
    """The default implementation's blocks (docs/design.md), from their defining recursions."""
    blocks = {
        # ω̂[k] = (θ[k] − θ[k−1]) / T_s
        "velocity": DifferenceEquation(b=(1 / TS, -1 / TS), a=(1.0,)),
        # I[k+1] = I[k] + T_s e[k]
        "integrator": DifferenceEquation(b=(0.0, TS), a=(1.0, -1.0)),
    }
    if omega_Q is not None:
        a = math.exp(-omega_Q * TS)  # z[k+1] = a z[k] + (1 − a) v[k]
        blocks["q filter"] = DifferenceEquation(b=(0.0, 1 - a), a=(1.0, -a))
    return blocks


def _row(
    controller: str,
    J_L_range: tuple[float, float],
    omega_C: float,
    omega_Q: float | None,
    /,
    **changes: Any,
) -> GainRow:
    """A realistic row: SRC parameters of eq. (11) at the bin's geometric centre, β = 0."""
    lo, hi = J_L_range
    J_Ln = math.sqrt(lo * hi)
    src = controller in ("src", "src+srcdob")
    J = 1.0 if src else PLANT.J_M + J_Ln / PLANT.n**2
    kp, ki, kd = pid_gains(omega_C, J)
    a = None if omega_Q is None else math.exp(-omega_Q * TS)
    values: dict[str, Any] = {
        "J_L_range": J_L_range,
        "nominal_J_L": J_Ln,
        "b_mn_zero": True if src else None,
        "omega_C": omega_C,
        "omega_Q": omega_Q,
        "alpha": PLANT.J_M if src else None,
        "beta": 0.0 if src else None,
        "gamma": J_Ln / PLANT.n if src else None,
        "delta": PLANT.B_L / PLANT.n if src else None,
        "kp": kp,
        "ki": ki,
        "kd": kd,
        "q_pole": a,
        "q_gain": None if a is None else 1 - a,
        "stable": True,
        "objective": 1.25e-7,
        "worst_disk_margin": 0.61,
        "worst_disk_margin_J_L": hi,
        "worst_Ms": 1.83,
        "worst_Ms_J_L": hi,
        "worst_gain_margin_dB": math.inf,
        "worst_gain_margin_J_L": lo,
        "worst_phase_margin_deg": 41.5,
        "worst_phase_margin_J_L": J_Ln,
        "worst_decay_rate": 11.0,
        "worst_decay_rate_J_L": hi,
        "worst_damping": 0.04,
        "worst_damping_J_L": hi,
        "binding": "max_Ms",
        "binding_J_L": hi,
        "difference_equations": _blocks(omega_Q),
    }
    values.update(changes)
    return GainRow(**values)


def _table(controller: str = "src+srcdob", bins: int = 4) -> GainTable:
    observer = controller in ("src+srcdob", "pid+dob")
    omega_Q = 600 * 2 * math.pi if controller == "src+srcdob" else 25 * 2 * math.pi
    rows = [
        _row(
            controller,
            J_L_RANGE,
            50 * math.pi,
            omega_Q if observer else None,
            binding="omega_C_bounds.hi",
            binding_J_L=None,
        )
    ]
    for k, edges in enumerate(geometric_bins(*J_L_RANGE, bins)):
        rows.append(
            _row(
                controller,
                edges,
                50 * math.pi * (1 + 0.1 * k),
                omega_Q * (1 + 0.05 * k) if observer else None,
            )
        )
    return GainTable(
        plant=PLANT,
        uncertainty={"J_L": J_L_RANGE},
        implementation=Implementation(),
        controller=controller,
        rows=tuple(rows),
        meta={"objective": "disturbance", "paper": {"omega_C": 50 * math.pi}},
    )


CONTROLLERS = pytest.mark.parametrize(
    "controller", ["src+srcdob", "pid+dob", "src", "pid"], ids=lambda c: c.replace("+", "_")
)


@CONTROLLERS
def test_json_round_trip_is_exact(controller: str) -> None:
    table = _table(controller)
    text = to_json(table)
    again = from_json(text)
    assert again == table
    assert to_json(again) == text


def test_json_has_the_design_shape() -> None:
    data = json.loads(to_json(_table()))
    assert {"plant", "uncertainty", "implementation", "controller", "rows"} <= set(data)
    required = {
        "J_L_range",
        "omega_C",
        "omega_Q",
        "alpha",
        "beta",
        "gamma",
        "delta",
        "kp",
        "ki",
        "kd",
        "stable",
        "worst_disk_margin",
        "worst_Ms",
        "worst_gain_margin_dB",
        "worst_phase_margin_deg",
    }
    assert all(required <= set(row) for row in data["rows"])
    assert data["rows"][0]["worst_gain_margin_dB"] == "inf"  # srcdob.io convention
    assert data["rows"][1]["difference_equations"]["q filter"]["a"][0] == 1.0


def test_row_values_follow_the_formulas() -> None:
    """The paper's knee point: α = J_M, γ = J_Ln/n, δ = B_Ln/n, kp = 3ω_C² (J = 1)."""
    row = _row("src+srcdob", (0.1, 0.1), 50 * math.pi, 600 * 2 * math.pi)
    omega_C = 50 * math.pi
    src_terms = [v for v in (row.alpha, row.beta, row.gamma, row.delta) if v is not None]
    assert len(src_terms) == 4  # an SRC row has all four parameters of eq. (11)
    got = [*src_terms, row.kp, row.ki, row.kd]
    want = [4e-5, 0.0, 0.1 / 120, 10 / 120, 3 * omega_C**2, omega_C**3, 3 * omega_C]
    assert_allclose(got, want, rtol=1e-14)  # exact formulas, rounding only


@CONTROLLERS
def test_csv_parses_back(controller: str) -> None:
    table = _table(controller)
    reader = csv.reader(io.StringIO(to_csv(table)))
    head, *lines = list(reader)
    assert len(lines) == len(table.rows)
    assert all(len(line) == len(head) for line in lines)
    column = {name.split(" [")[0]: i for i, name in enumerate(head)}
    for line, row in zip(lines, table.rows, strict=True):
        assert float(line[column["J_L_lo"]]) == row.J_L_range[0]  # repr reads back exactly
        assert float(line[column["kp"]]) == row.kp
        assert float(line[column["worst_gain_margin_dB"]]) == row.worst_gain_margin_dB
        assert line[column["stable"]] == "true"
        assert float(line[column["integrator.b1"]]) == TS
    assert "kp [1/s^2]" in head if controller.startswith("src") else "kp [N*m/rad]" in head


def test_markdown_shape() -> None:
    table = _table()
    lines = to_markdown(table).splitlines()
    pipe = [line for line in lines if line.startswith("|")]
    assert len(pipe) == 2 * (len(table.rows) + 2)  # two tables: head, rule, one line per row
    tables = [pipe[: len(pipe) // 2], pipe[len(pipe) // 2 :]]
    for part in tables:
        widths = {line.count("|") for line in part}
        assert len(widths) == 1, "every line of a table has the same number of cells"
        assert set(part[1].replace("|", "")) == {"-"}
    assert "max_Ms @ J_L = 0.3" in "\n".join(lines)


def test_markdown_omits_src_columns_for_pid() -> None:
    text = to_markdown(_table("pid+dob"))
    assert "α" not in text
    assert "k_p (N·m/rad)" in text


def test_latex_booktabs_and_escaping() -> None:
    text = to_latex(_table())
    for command in (r"\toprule", r"\midrule", r"\bottomrule"):
        assert text.count(command) == 2
    assert r"$\omega_C$" in text
    assert r"$\alpha$" in text
    assert r"max\_Ms" in text
    assert r"$4\times 10^{-5}$" in text
    assert r"$\infty$" in text
    assert "_Ms" not in text.replace(r"\_Ms", "")  # every underscore of text escaped
    row_lines = [line for line in text.splitlines() if line.endswith(r"\\")]
    assert {line.count("&") for line in row_lines[:6]} == {row_lines[0].count("&")}


@pytest.mark.parametrize("controller", ["src+srcdob", "pid+dob"], ids=["src_srcdob", "pid_dob"])
def test_c_header_compiles_and_round_trips(controller: str, tmp_path: Path) -> None:
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine")
    table = _table(controller)
    header = to_c_header(table)
    (tmp_path / "gains.h").write_text(header, encoding="utf-8")
    program = tmp_path / "main.c"
    program.write_text(
        '#include <stdio.h>\n#include "gains.h"\n#include "gains.h"\n'  # twice: include guard
        "int main(void) {\n"
        "    int k;\n"
        "    for (k = 0; k < SRCDOB_GAINS_ROWS; ++k) {\n"
        '        printf("%.17g %.17g %d %s %.17g\\n", srcdob_gains_kp[k], '
        "srcdob_gains_q_pole[k], srcdob_gains_stable[k], srcdob_gains_binding[k], "
        "srcdob_gains_q_filter_a[k][1]);\n"
        "    }\n    return 0;\n}\n",
        encoding="utf-8",
    )
    flags = ["-std=c99", "-Wall", "-Werror", "-Wextra", "-pedantic"]
    subprocess.run(
        [cc, *flags, "-c", str(program), "-o", str(tmp_path / "main.o")], check=True, cwd=tmp_path
    )
    subprocess.run([cc, str(tmp_path / "main.o"), "-o", str(tmp_path / "main")], check=True)
    out = subprocess.run([str(tmp_path / "main")], check=True, capture_output=True, text=True)
    lines = out.stdout.splitlines()
    assert len(lines) == len(table.rows)
    for line, row in zip(lines, table.rows, strict=True):
        kp, pole, stable, binding, q_a1 = line.split()
        assert float(kp) == row.kp  # %.17g round trip is exact
        assert float(pole) == row.q_pole
        assert float(q_a1) == row.difference_equations["q filter"].a[1]
        assert int(stable) == 1
        assert binding == row.binding


def test_c_header_layout() -> None:
    header = to_c_header(_table("pid+dob"), prefix="knee")
    assert header.startswith("/*")
    assert "#ifndef KNEE_H\n#define KNEE_H" in header
    assert "#define KNEE_ROWS 5" in header
    assert "static const double knee_kp[KNEE_ROWS]" in header
    assert "knee_alpha" not in header  # no SRC error in PID+DOB
    assert "[N*m/rad]" in header
    assert "INFINITY" in header
    assert "#include <math.h>" in header
    assert header.isascii()


@pytest.mark.parametrize("prefix", ["1gains", "_gains", "gains-h", ""], ids=str)
def test_c_header_rejects_bad_prefix(prefix: str) -> None:
    with pytest.raises(InputError, match="prefix"):
        to_c_header(_table(), prefix=prefix)


@pytest.mark.parametrize(
    "writer",
    [to_json, to_csv, to_markdown, to_latex, to_c_header],
    ids=["json", "csv", "markdown", "latex", "c"],
)
def test_writers_are_deterministic(writer: Any) -> None:
    first, second = writer(_table()), writer(_table())
    assert first == second
    assert first.endswith("\n")


BAD_ROWS = [
    ("inverted range", {"J_L_range": (0.3, 0.05)}, "J_L_range"),
    ("zero omega_C", {"omega_C": 0.0}, "omega_C"),
    ("q_gain mismatch", {"q_gain": 0.5}, "q_gain"),
    ("q_pole out of (0,1)", {"q_pole": 1.5, "q_gain": -0.5}, "q_pole"),
    ("worst outside range", {"worst_Ms_J_L": 0.31}, "worst_Ms_J_L"),
    ("stable with nan Ms", {"worst_Ms": math.nan}, "worst_Ms"),
    ("Ms below one", {"worst_Ms": 0.9}, "worst_Ms"),
    ("stable not bool", {"stable": 1}, "stable"),
    ("empty binding", {"binding": " "}, "binding"),
    ("bad block", {"difference_equations": {"q": {"b": [1.0]}}}, "difference_equations.q"),
    ("a0 zero", {"difference_equations": {"q": {"b": [1.0], "a": [0.0]}}}, "a"),
    ("text number", {"kp": "3"}, "kp"),
]


@pytest.mark.parametrize(
    ("changes", "field"), [(c, f) for _, c, f in BAD_ROWS], ids=[i for i, _, _ in BAD_ROWS]
)
def test_bad_row_is_named(changes: dict[str, Any], field: str) -> None:
    with pytest.raises(InputError) as err:
        _row("src+srcdob", J_L_RANGE, 50 * math.pi, 600 * 2 * math.pi, **changes)
    assert err.value.field == field


def test_unstable_row_may_have_nan_margins() -> None:
    row = _row(
        "src+srcdob",
        J_L_RANGE,
        50 * math.pi,
        600 * 2 * math.pi,
        stable=False,
        worst_Ms=math.nan,
        worst_Ms_J_L=math.nan,
        objective=math.inf,
    )
    assert math.isnan(row.worst_Ms_J_L)
    assert math.isnan(from_json(to_json(replace(_table(), rows=(row,)))).rows[0].worst_Ms)


BAD_TABLES = [
    ("controller name", {"controller": "lqr"}, "controller"),
    ("row outside uncertainty", {"uncertainty": {"J_L": (0.1, 0.3)}}, "rows[0].J_L_range"),
    ("q_pole for other Ts", {"implementation": Implementation(sample_time=2e-4)}, "rows[0].q_pole"),
    ("no rows", {"rows": ()}, "rows"),
    ("meta not JSON", {"meta": {"x": object()}}, "meta"),
    ("src design for pid", {"controller": "pid+dob"}, "rows[0].b_mn_zero"),
    ("observer for src", {"controller": "src"}, "rows[0].omega_Q"),
]


@pytest.mark.parametrize(
    ("changes", "field"), [(c, f) for _, c, f in BAD_TABLES], ids=[i for i, _, _ in BAD_TABLES]
)
def test_bad_table_is_named(changes: dict[str, Any], field: str) -> None:
    with pytest.raises(InputError) as err:
        replace(_table(), **changes)
    assert err.value.field == field


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"kp": 1.0}, "kp"),
        ({"gamma": 0.1 / 120}, "gamma"),
        ({"beta": 1e-5}, "beta"),
        ({"alpha": None}, "alpha"),
        ({"nominal_J_L": 0.2}, "gamma"),
    ],
    ids=["kp", "gamma of another J_Ln", "beta with B_Mn = 0", "missing alpha", "other J_Ln"],
)
def test_gains_must_match_the_design_formulas(changes: dict[str, Any], field: str) -> None:
    table = _table()
    with pytest.raises(InputError) as err:
        replace(table, rows=(replace(table.rows[0], **changes),))
    assert err.value.field == f"rows[0].{field}"


def test_pid_row_with_src_parameters_is_refused() -> None:
    table = _table("pid+dob")
    with pytest.raises(InputError) as err:
        replace(table, rows=(replace(table.rows[0], alpha=4e-5),))
    assert err.value.field == "rows[0].alpha"


@CONTROLLERS
def test_controller_of_rebuilds_the_row(controller: str) -> None:
    table = from_json(to_json(_table(controller)))
    for row in table.rows:
        ctrl = table.controller_of(row)
        assert ctrl.name == controller
        fields = gain_fields(ctrl, table.implementation.sample_time)
        assert replace(row, **fields) == row  # nothing changes: the row is the design


def test_rows_must_share_blocks() -> None:
    table = _table()
    odd = replace(table.rows[1], difference_equations={})
    with pytest.raises(InputError, match=r"rows\[1\]\.difference_equations"):
        replace(table, rows=(table.rows[0], odd))


@pytest.mark.parametrize(
    ("edit", "field"),
    [
        (lambda d: d.pop("rows"), "rows"),
        (lambda d: d.update(extra=1), "extra"),
        (lambda d: d["rows"][0].update(colour="red"), "rows[0].colour"),
        (lambda d: d["rows"][2].pop("kd"), "rows[2].kd"),
        (lambda d: d["rows"][1].update(omega_C=-1.0), "rows[1].omega_C"),
        (lambda d: d["plant"].update(J_M=-1.0), "plant.J_M"),
    ],
    ids=[
        "no rows",
        "unknown top key",
        "unknown row key",
        "missing row key",
        "bad value",
        "bad plant",
    ],
)
def test_from_json_names_the_bad_field(edit: Any, field: str) -> None:
    data = json.loads(to_json(_table()))
    edit(data)
    with pytest.raises(InputError) as err:
        from_json(json.dumps(data))
    assert err.value.field == field


def test_from_json_rejects_non_json() -> None:
    with pytest.raises(InputError, match="not valid JSON"):
        from_json("{rows: ")


def test_c_header_refuses_colliding_block_names() -> None:
    table = _table()
    blocks = {
        "q filter": DifferenceEquation(b=(1.0,), a=(1.0,)),
        "q-filter": DifferenceEquation(b=(1.0,), a=(1.0,)),
    }
    rows = tuple(replace(row, difference_equations=blocks) for row in table.rows)
    with pytest.raises(InputError, match="C identifiers"):
        to_c_header(replace(table, rows=rows))
