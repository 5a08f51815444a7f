"""Tests of srcdob codegen: the generated C library, compiled and driven by tests/codegen_harness.c.

The C controller is compared with the Python controller (:class:`srcdob.runtime.DriveController`,
the block description stepped on numbers) on the sampled signals of srcdob's simulations, with
the analysed closed loop (:func:`srcdob.simulate.simulate`, the controller's state space), with
an independent closed form of the step responses (exact rational arithmetic, in
tests/codegen_support.py), and in single precision with the same controller in
``numpy.float32``: tests/test_codegen_torque.py, test_codegen_schedule.py (switches, limits,
reset, schedules) and test_codegen_studies.py (other studies). This file: the code itself, the
designs read from a gain table, and the command.
"""

from __future__ import annotations

import re
import subprocess
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from codegen_support import (
    BIN_1,
    BIN_2,
    CC,
    FLAGS,
    IMPL,
    KNEE,
    PID_DOB,
    ROBUST,
    SCHEDULED,
    Harness,
    _write,
    knee_table,
)

from srcdob.cli import main
from srcdob.digital import ControllerParameters, controller_program
from srcdob.errors import InputError
from srcdob.optimise.tables import DifferenceEquation, to_json
from srcdob.reports.codegen import designs_of, generate

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on this machine")


# ---------------------------------------------------------------------------------------------
# the code


def test_generated_files_compile_warning_free_in_double_and_float(tmp_path: Path) -> None:
    library = generate(knee_table(), check=False)
    _write(library.files, tmp_path)
    for name in library.names():
        if not name.endswith(".c"):
            continue
        for extra in ([], ["-DSRCDOB_USE_FLOAT"]):
            done = subprocess.run(
                [CC or "cc", *FLAGS, *extra, "-c", name, "-o", f"{name}.o"],
                cwd=tmp_path, capture_output=True, text=True, check=False,
            )  # fmt: skip
            assert done.returncode == 0, (name, extra, done.stderr)
    assert {"example_isr.c", "srcdob_src_srcdob.c", "srcdob_pid_dob_gains.c"} <= set(
        library.names()
    )


def test_generated_code_is_ascii_without_allocation_recursion_or_global_state() -> None:
    library = generate(knee_table(), check=False)
    for name, text in library.files.items():
        if name.endswith((".md", ".json")):
            continue
        assert text.isascii(), name
        assert not re.search(r"\b(malloc|calloc|realloc|free|alloca)\s*\(", text), name
        if name == "example_isr.c":  # the user's code: it holds the joint's state
            continue
        code = re.sub(r"/\*.*?\*/", "", text, flags=re.DOTALL)
        # file-scope data is only const tables; "static" only on functions
        for line in code.split("\n"):
            if line.startswith("static "):
                assert "(" in line, (name, line)
            if re.match(r"^[A-Za-z_][\w ]*\s+\w+\s*(\[.*\])?\s*(=|;)", line) and "(" not in line:
                assert line.startswith(("const ", "typedef", "extern const")), (name, line)
        # no function calls itself
        for match in re.finditer(r"^\S.*?\b(\w+)\(([^;{]*)\)\s*\n\{(.*?)\n\}", code, re.S | re.M):
            fname, body = match.group(1), match.group(3)
            assert not re.search(rf"\b{fname}\s*\(", body), (name, fname)


def test_every_equation_of_the_program_is_a_statement_in_order() -> None:
    """compute() and step() are the block description, equation by equation."""
    library = generate(knee_table(), check=False)
    for design in library.designs:
        par = ControllerParameters.of(design.rows[0].controller, IMPL)
        program = controller_program(par)
        code = library.files[f"srcdob_{design.tag}.c"]
        compute = code[code.index("static void compute") : code.index("static void match")]
        found = [m.group(1) for m in re.finditer(r"^    sig->(\w+) =", compute, re.M)]
        assert found == [eq.target for eq in program.signal_equations]
        step = code[code.index(f"srcdob_{design.tag}_step(") :]
        updated = [m.group(1) for m in re.finditer(r"s->x\.(\w+) =", step)]
        assert updated == [eq.target for eq in program.updates]


def test_generation_is_deterministic_and_takes_a_prefix(tmp_path: Path) -> None:
    table = knee_table()
    a, b = generate(table, check=False), generate(table, check=False)
    assert a.files == b.files
    knee = generate(table, prefix="knee", check=False)
    assert {"knee_src_srcdob.c", "knee_real.h"} <= set(knee.files)
    assert not re.search(r"\bsrcdob_|\bSRCDOB_", knee.files["knee_src_srcdob.c"].split("*/", 1)[1])
    Harness(knee.files, "src_srcdob", tmp_path, prefix="knee", scheduled=True)
    for bad in ("9x", "a-b", "x" * 40, ""):
        with pytest.raises(InputError, match="prefix"):
            generate(table, prefix=bad, check=False)


def test_the_designs_are_the_rows_and_the_baseline() -> None:
    designs = designs_of(knee_table())
    assert [d.controller for d in designs] == ["src+srcdob", "pid+dob"]
    own, base = designs
    assert [r.controller.omega_C for r in own.rows] == [ROBUST[0], BIN_1[0], BIN_2[0]]
    assert own.schedule is not None
    assert own.first_bin == 1
    assert base.rows[0].controller.omega_Q == PID_DOB[1]
    assert base.schedule is None
    assert base.rows[0].controller.nominal == KNEE


def test_a_row_whose_stored_blocks_disagree_is_refused() -> None:
    table = knee_table()
    row = table.rows[1]
    bad = dict(row.difference_equations)
    bad["Q"] = DifferenceEquation(b=(0.0, 0.5), a=(1.0, -0.5))
    broken = replace(table, rows=(table.rows[0], replace(row, difference_equations=bad),
                                  table.rows[2]))  # fmt: skip
    with pytest.raises(InputError, match=r"rows\[1\]\.difference_equations\.Q"):
        designs_of(broken)


# ---------------------------------------------------------------------------------------------
# the command


def test_codegen_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    gains = tmp_path / "gains.json"
    gains.write_text(to_json(knee_table()), encoding="utf-8")
    out = tmp_path / "code"
    assert main(["codegen", "--gains", str(gains), "--out", str(out), "--no-check"]) == 0
    written = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert written == sorted(generate(knee_table(), check=False, source="gains.json",
                                      digest=None).names())  # fmt: skip
    text = (out / "srcdob_src_srcdob.c").read_text()
    import hashlib

    assert hashlib.sha256(gains.read_bytes()).hexdigest() in text
    assert "src+srcdob: 3 gain sets" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--gains", "{missing}"], "--gains"),
        (["--gains", "{csv}"], "--gains"),
        (["--gains", "{json}", "--prefix", "1st"], "--prefix"),
    ],
)
def test_codegen_command_refuses_bad_input(
    args: list[str], field: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "gains.csv").write_text("J_L_lo,J_L_hi\n0.05,0.3\n")
    (tmp_path / "gains.json").write_text(to_json(knee_table()))
    paths = {"missing": tmp_path / "nope.json", "csv": tmp_path / "gains.csv",
             "json": tmp_path / "gains.json"}  # fmt: skip
    argv = [a.format(**paths) for a in args]
    out = tmp_path / "code"
    assert main(["codegen", *argv, "--out", str(out), "--no-check"]) == 2
    err = capsys.readouterr().err.strip().split("\n")
    assert len(err) == 1
    assert field in err[0]
    assert "Traceback" not in err[0]
    assert not out.exists()


def test_codegen_does_not_overwrite_a_foreign_folder(tmp_path: Path) -> None:
    (tmp_path / "gains.json").write_text(to_json(knee_table()))
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["codegen", "--gains", str(tmp_path / "gains.json"), "--out", str(out)]) == 2
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize(
    ("meta", "field"),
    [
        ({"scheduled": {**SCHEDULED, "omega_C_coefficients": ["x"]}}, "omega_C_coefficients"),
        ({"scheduled": {**SCHEDULED, "center": -1.0}}, "meta.scheduled.center"),
        ({"scheduled": {**SCHEDULED, "omega_Q_coefficients": [1.0]}}, "omega_Q_coefficients"),
        ({"scheduled": {**SCHEDULED, "b_mn_zero": "yes"}}, "meta.scheduled.b_mn_zero"),
        (
            {
                "comparison": [
                    {
                        "label": "tuned pid+dob",
                        "controller": "pid+dob",
                        "omega_C": -3.0,
                        "omega_Q": 9.0,
                    }
                ]
            },
            "meta.comparison[0].omega_C",
        ),
    ],
)
def test_malformed_meta_is_an_error_naming_the_field(meta: dict[str, Any], field: str) -> None:
    table = knee_table()
    broken = replace(table, meta={**table.meta, **meta})
    with pytest.raises(InputError, match=re.escape(field)):
        designs_of(broken)


def test_an_infeasible_schedule_or_baseline_is_left_out() -> None:
    table = knee_table()
    meta = {**table.meta, "scheduled": {"infeasible": "no interpolating schedule: ..."},
            "comparison": [{"label": "tuned pid+dob", "controller": "pid+dob",
                            "infeasible": "best attempt ..."}]}  # fmt: skip
    (own,) = designs_of(replace(table, meta=meta))
    assert own.schedule is None


def test_stage_codegen_writes_a_folder_of_a_staged_output(tmp_path: Path) -> None:
    """As ``srcdob run`` would call it: DIR/codegen/, the gains file named by its digest."""
    import hashlib

    from srcdob.io import staged_output
    from srcdob.reports.codegen import stage_codegen

    table = knee_table()
    with staged_output(tmp_path / "run") as stage:
        stage.folder("tuning").write_text("gains.json", to_json(table))
        library = stage_codegen(stage.folder("codegen"), table, source="tuning/gains.json",
                                check=False)  # fmt: skip
    folder = tmp_path / "run" / "codegen"
    assert sorted(p.name for p in folder.iterdir() if p.name != ".srcdob-output") == sorted(
        library.about
    )
    digest = hashlib.sha256((tmp_path / "run" / "tuning" / "gains.json").read_bytes()).hexdigest()
    assert digest in (folder / "srcdob_study.h").read_text()
    assert "tuning/gains.json" in (folder / "README.md").read_text()
