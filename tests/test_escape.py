"""User strings reach every format only as text (srcdob.reports.escape, srcdob.reports.sanitise
and the checks of names; issue 16, item 4): each escaper against the format's own reader (a C
compiler, tomllib, html5lib, typst, GFM's table rule), then hostile names through every writer
of a real study and robot, and the files read back.

Names that no format can show (line breaks, control characters, backslashes) are refused when
the file is parsed (tests/test_catalogue_hostile.py); the backslash is still tested here, since
other user strings (file names, labels read from a gains file) may hold one."""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from srcdob.cli import main
from srcdob.controllers import pid_gains
from srcdob.errors import InputError
from srcdob.optimise.tables import DifferenceEquation, GainRow, GainTable, from_json, to_json
from srcdob.params import Implementation, check_name, knee_params, parse_study
from srcdob.reports import escape, sanitise
from srcdob.reports.sanitise import sanitise_svg

HOSTILE = [
    "knee \"quoted\" 'single'",
    "knee */ #error injected /* x",
    "a | b || c",
    "<script>alert(1)</script>",
    "$x$ and $$y$$",
    "#set page(width: 1pt)",
    "`tick` ``two``",
    "*bold* _em_ __strong__ ~~strike~~",
    "[link](javascript:alert(1)) ![img](x.png)",
    "&amp; &lt; &#x41;",
    "what??/ trigraph ??= ??'",
    "50% {braces} ^caret ~tilde &amp",
    "Kniegelenk ü θ_L 膝 🦿",
    "# heading",
    "-- --- -> <!-- -->",
]
WITH_BACKSLASH = ["\\input{x}", "C:\\joints\\knee", "trailing \\"]
ALL = HOSTILE + WITH_BACKSLASH
CC_FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]


def _cc() -> str:
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine")
    return cc


def _cells(line: str) -> list[str]:
    """The cells of a GFM table line: split at every "|" not escaped by a backslash."""
    inner = line.strip()
    assert inner.startswith("|"), line
    assert inner.endswith("|"), line
    assert not inner.endswith("\\|"), line
    return re.split(r"(?<!\\)\|", inner[1:-1])


def _tables(markdown: str) -> list[list[list[str]]]:
    """Every pipe table of a Markdown text, as rows of cells."""
    tables: list[list[list[str]]] = []
    current: list[list[str]] = []
    for line in [*markdown.splitlines(), ""]:
        if line.startswith("|"):
            current.append(_cells(line))
        elif current:
            tables.append(current)
            current = []
    return tables


def _one_width(markdown: str, *, exact: bool = True) -> None:
    """Every table's rows have the header's cells (``exact=False``: at most as many, which GFM
    pads); its second row is the delimiter row."""
    tables = _tables(markdown)
    assert tables
    for table in tables:
        width = len(table[0])
        assert len(table[1]) == width, table[1]
        assert set("".join(table[1])) <= set("-: "), table[1]
        for row in table:
            assert len(row) == width if exact else len(row) <= width, (row, width)


def _parse_html(text: str) -> Any:
    import html5lib

    return html5lib.HTMLParser(strict=True, namespaceHTMLElements=False).parse(text)


def _no_active_content(doc: Any) -> None:
    for element in doc.iter():
        if not isinstance(element.tag, str):
            continue
        local = element.tag.split("}")[-1].lower()
        assert local not in ("script", "foreignobject", "iframe", "object", "embed"), local
        for attr, value in element.attrib.items():
            name = attr.split("}")[-1].lower()
            assert not name.startswith("on"), (local, attr)
            if name in ("href", "src"):
                assert value.startswith(("#", "data:image/")), value


# ---------------------------------------------------------------------------------------------
# each escaper against its format's own reader


def test_c_comment_and_string_compile_and_read_back(tmp_path: Path) -> None:
    cc = _cc()
    texts = [*ALL, "line\nbreak", "cr\rx", "tab\tx", "nul\x00x", "del\x7fx", "*\\\n/", "/*/"]
    lines = ["#include <stdio.h>", "#include <string.h>"]
    for k, text in enumerate(texts):
        comment = escape.c_comment(text)
        assert "\n" not in comment
        assert "*/" not in comment
        assert "\\" not in comment
        lines.append(f"/* {comment} */")
        lines.append(f"static const char s{k}[] = {escape.c_string(text)};")
    lines.append("int main(void) {")
    for k in range(len(texts)):
        lines.append(f"    fwrite(s{k}, 1, sizeof s{k} - 1, stdout); fputc(0x1e, stdout);")
    lines.append("    return 0;\n}")
    source = tmp_path / "names.c"
    source.write_text("\n".join(lines) + "\n", encoding="ascii")  # every byte escaped
    subprocess.run([cc, *CC_FLAGS, str(source), "-o", str(tmp_path / "names")], check=True)
    out = subprocess.run([str(tmp_path / "names")], check=True, capture_output=True).stdout
    assert out.split(b"\x1e")[:-1] == [t.encode("utf-8") for t in texts]


@given(st.text())
@settings(max_examples=300)
def test_toml_string_reads_back(text: str) -> None:
    expected = "".join("\ufffd" if 0xD800 <= ord(c) <= 0xDFFF else c for c in text)
    assert tomllib.loads(f"name = {escape.toml_string(text)}\n") == {"name": expected}


@given(st.text(st.characters(exclude_categories=["Cs"])))
@settings(max_examples=300)
def test_markdown_cell_stays_one_cell(text: str) -> None:
    cell = escape.md_text(text)
    assert "\n" not in cell
    assert "\r" not in cell
    assert len(_cells(f"| a | {cell} | b |")) == 3
    # read as GFM reads it: a backslash escapes the next character; what is left unescaped
    # holds no character that starts markup
    tokens = re.findall(r"\\.|.", cell, flags=re.S)
    assert not [t for t in tokens if t in tuple("`*[]<>#|!&$~\\")], cell
    shown = "".join(t[-1] for t in tokens)
    one_line = "".join(c if c.isprintable() else " " for c in re.sub(r"\r\n|[\n\r]", " ", text))
    assert shown == one_line


def test_latex_text_has_no_active_character() -> None:
    for text in ALL:
        out = escape.latex_text(text)
        # every special character is escaped or inside a command the escaper wrote
        bare = re.sub(r"\\(textbackslash|textasciitilde|textasciicircum|textless|"
                      r"textgreater|textbar)\{\}|\\[&%$#_{}]", "", out)  # fmt: skip
        assert not set(bare) & set("\\&%$#_{}~^<>|"), (text, out)


def test_html_text_parses_to_the_text() -> None:
    for text in ALL:
        doc = _parse_html(f"<!DOCTYPE html><title>t</title><p title=\"{escape.html_text(text)}\">"
                          f"{escape.html_text(text)}</p>")  # fmt: skip
        p = doc.find(".//p")
        assert p.text == text
        assert p.get("title") == text


def test_typst_string_is_shown_verbatim(tmp_path: Path) -> None:
    typst = pytest.importorskip("typst")
    pypdf = pytest.importorskip("pypdf")
    body = "\n\n".join(f"#{escape.typst_string(t)}" for t in ALL)
    (tmp_path / "t.typ").write_text('#set page(width: 20cm)\n#set text(font: "DejaVu Sans Mono")\n'
                                    + body + "\n", encoding="utf-8")  # fmt: skip
    pdf = typst.compile(str(tmp_path / "t.typ"), format="pdf", ignore_system_fonts=True)
    reader = pypdf.PdfReader(io.BytesIO(pdf))
    assert all(float(p.mediabox.width) > 500 for p in reader.pages)  # "#set page" not obeyed
    text = "".join(p.extract_text() for p in reader.pages).replace("\n", "")
    for part in ("#set page(width: 1pt)", "\\input{x}", "<script>alert(1)</script>", "$x$"):
        assert part in text, part


# ---------------------------------------------------------------------------------------------
# names: what is accepted, and that the writers hold everything accepted


def test_accepted_hostile_names_pass_the_check() -> None:
    for name in HOSTILE:
        assert check_name("name", name) == name
    for name in WITH_BACKSLASH:
        with pytest.raises(ValueError, match="backslash"):
            check_name("name", name)


def _row(binding: str) -> GainRow:
    plant, ts, omega_C, omega_Q = knee_params(), 1e-4, 50 * math.pi, 1200 * math.pi
    kp, ki, kd = pid_gains(omega_C, 1.0)
    a = math.exp(-omega_Q * ts)
    return GainRow(
        J_L_range=(0.05, 0.3), nominal_J_L=0.1, b_mn_zero=True, omega_C=omega_C,
        omega_Q=omega_Q, alpha=plant.J_M, beta=0.0, gamma=0.1 / plant.n, delta=plant.B_L / plant.n,
        kp=kp, ki=ki, kd=kd, q_pole=a, q_gain=1 - a, stable=True, objective=1e-10,
        worst_disk_margin=0.6, worst_disk_margin_J_L=0.3, worst_Ms=1.8, worst_Ms_J_L=0.3,
        worst_gain_margin_dB=10.0, worst_gain_margin_J_L=0.05, worst_phase_margin_deg=40.0,
        worst_phase_margin_J_L=0.1, worst_decay_rate=11.0, worst_decay_rate_J_L=0.3,
        worst_damping=0.04, worst_damping_J_L=0.3, binding=binding, binding_J_L=None,
        difference_equations={
            name: DifferenceEquation(b=(0.0, 1 - a), a=(1.0, -a))
            for name in ("q filter", "*/ #error x /*", "ü??/")
        },
    )  # fmt: skip


def _table(bindings: list[str]) -> GainTable:
    return GainTable(
        plant=knee_params(),
        uncertainty={"J_L": (0.05, 0.3)},
        implementation=Implementation(),
        controller="src+srcdob",
        rows=tuple(_row(b) for b in bindings),
        meta={"study": ALL[0]},
    )


def test_gain_table_writers_hold_hostile_text(tmp_path: Path) -> None:
    """A gains.json read by certify may hold any label: every writer keeps it text."""
    from srcdob.reports.gain_tables import to_c_header, to_csv, to_latex, to_markdown

    cc = _cc()
    table = _table(ALL)
    header = to_c_header(table)
    code = re.sub(r'/\*.*?\*/|"(?:[^"\\]|\\.)*"', "", header, flags=re.S)  # comments, strings
    assert "#error" not in code
    (tmp_path / "gains.h").write_text(header, encoding="utf-8")
    program = (
        '#include <stdio.h>\n#include "gains.h"\nint main(void) {\n    int k;\n'
        "    for (k = 0; k < SRCDOB_GAINS_ROWS; ++k)\n"
        '        printf("%s%c", srcdob_gains_binding[k], 0x1e);\n    return 0;\n}\n'
    )
    (tmp_path / "main.c").write_text(program, encoding="utf-8")
    subprocess.run([cc, *CC_FLAGS, "-I", str(tmp_path), str(tmp_path / "main.c"),
                    "-o", str(tmp_path / "main")], check=True)  # fmt: skip
    out = subprocess.run([str(tmp_path / "main")], check=True, capture_output=True).stdout
    assert out.decode("utf-8").split("\x1e")[:-1] == ALL
    _one_width(to_markdown(table))
    latex = to_latex(table)
    assert "\\input" not in latex
    assert "#error" not in latex.replace("\\#error", "")
    rows = list(__import__("csv").reader(io.StringIO(to_csv(table))))
    assert [r[rows[0].index("binding [text]")] for r in rows[1:]] == ALL
    assert from_json(to_json(table)) == table


def test_markdown_writers_keep_their_columns() -> None:
    from srcdob.reports.outputs import certificates_markdown, comparison_markdown
    from srcdob.reports.robot import robot_markdown

    joint = {
        "name": "knee", "exit_code": 1, "resonance_Hz": 67.0, "J_L_range": [0.05, 0.3],
        "J_L_from_posture": False, "omega_C": 65.5, "omega_Q": None, "worst_Ms": 1.1,
        "worst_disk_margin": 1.0, "certificates": "all | 2 proven", "notes": ALL,
        "warnings": ["a\nb | c"], "failures": {"tune": "x | y\nsecond line"},
    }  # fmt: skip
    for name in ALL:
        text = robot_markdown({"robot": name, "exit_code": 1, "joints": [joint, joint]})
        _one_width(text)
        assert text.splitlines()[0].startswith("# Robot ")
        assert "<script>" not in text
    _one_width(
        comparison_markdown([{"label": n, "controller": n, "infeasible": n} for n in ALL], "goals"),
        exact=False,
    )
    _one_width(
        comparison_markdown(
            [{"label": n, "controller": n, "omega_C": 1.0, "violated": [n]} for n in ALL],
            "disturbance",
        )
    )

    class _Certs:
        def as_dict(self) -> dict[str, Any]:
            return {"certificates": [
                {"design": n, "method": "digital", "J_L_range": [0.05, 0.3], "proven": True,
                 "decay_rate": None, "verdict": n, "assumptions": n} for n in ALL]}  # fmt: skip

    _one_width(certificates_markdown(_Certs()))  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------
# the report: SVG sanitised, report.json validated, --from byte for byte


_EVIL_SVG = (
    '<?xml version="1.0"?>\n<svg xmlns="http://www.w3.org/2000/svg" '
    'xmlns:xlink="http://www.w3.org/1999/xlink" onload="alert(1)" viewBox="0 0 10 10">'
    "<script>alert(2)</script><foreignObject><p>x</p></foreignObject>"
    '<a xlink:href="javascript:alert(3)"><path d="M 0 0"/></a>'
    '<use xlink:href="http://evil.example/x.svg#a"/><use xlink:href="#ok"/>'
    '<image xlink:href="data:image/svg+xml;base64,PHN2Zz4="/>'
    '<path id="ok" d="M 0 0 L 1 1" style="fill: url(http://evil.example/); stroke: #000000" '
    'onclick="alert(4)" clip-path="url(javascript:x)" transform="translate(1 2)"/>'
    "<style>@import url(http://evil.example/s.css);</style>"
    "<text>&lt;script&gt;alert(5)&lt;/script&gt;<![CDATA[</text><script>alert(6)</script>]]>"
    "</text><?pi <script>alert(7)</script> ?><!-- <script>alert(8)</script> -->"
    "<title>&lt;img src=x onerror=alert(9)&gt;</title>"
    '<desc><img xmlns="http://www.w3.org/1999/xhtml" src="x" onerror="alert(10)"/></desc></svg>'
)


def test_sanitised_svg_is_inert_and_idempotent() -> None:
    clean = sanitise_svg(_EVIL_SVG)
    # idempotent when parsed and written again (not only because the result is kept)
    assert sanitise._sanitise(clean, "svg") == clean
    assert sanitise._sanitise(_EVIL_SVG, "svg") == clean
    assert sanitise_svg(clean) == clean
    doc = _parse_html(f"<!DOCTYPE html><title>t</title><body>{clean}</body>")
    _no_active_content(doc)
    assert 'transform="translate(1 2)"' in clean
    assert 'xlink:href="#ok"' in clean
    assert "stroke: #000000" in clean
    assert "evil" not in clean
    assert "alert(4)" not in clean


def test_sanitised_documents_are_kept_boundedly_and_errors_never() -> None:
    svgs = [f'<svg xmlns="http://www.w3.org/2000/svg"><path d="M0 {i}"/></svg>' for i in range(80)]
    cleaned = [sanitise_svg(s) for s in svgs]
    assert [sanitise._sanitise(s, "svg") for s in svgs] == cleaned
    assert len(sanitise._DONE) <= sanitise._KEPT
    assert svgs[-1] in sanitise._DONE
    assert svgs[0] not in sanitise._DONE  # the oldest dropped
    for _ in range(2):  # a bad document raises each time, naming the field given
        with pytest.raises(InputError, match=r"fig\.svg"):
            sanitise_svg("<svg", "fig.svg")


def test_report_from_sanitises_and_rebuilds_byte_for_byte(tmp_path: Path) -> None:
    sys.path.insert(0, str(Path(__file__).parent))
    from test_catalogue_hostile import report_data

    from srcdob.reports.report import write_report

    data = report_data(title=ALL[3], footer=ALL[1])
    data["sections"][0]["blocks"].append(
        {"type": "fig", "id": "evil", "svg": _EVIL_SVG, "caption": [ALL[4]]}
    )
    data["sections"][0]["title"] = "#set page(width: 1pt) <b>"
    write_report(tmp_path / "run", data)
    html = (tmp_path / "run" / "report.html").read_text("utf-8")
    doc = _parse_html(html)
    _no_active_content(doc)
    assert "".join(doc.find(".//h1").itertext()) == ALL[3]
    saved = json.loads((tmp_path / "run" / "report" / "report.json").read_text("utf-8"))
    svg = saved["sections"][0]["blocks"][-1]["svg"]
    assert not re.search(r"<script|<foreignObject|<img|onload|onclick|javascript:|evil", svg)
    assert main(["report", "--from", str(tmp_path / "run"), "--out", str(tmp_path / "re")]) == 0
    for name in ("report.html", "report.pdf", "report/report.json"):
        assert (tmp_path / "run" / name).read_bytes() == (tmp_path / "re" / name).read_bytes()


def test_source_date_epoch_is_checked_before_numpy_reads_it(tmp_path: Path) -> None:
    """numpy.f2py (loaded by scipy) reads SOURCE_DATE_EPOCH with int() and fails with a
    traceback; srcdob checks it first, in a fresh process."""
    env = {**os.environ, "SOURCE_DATE_EPOCH": "abc", "MPLBACKEND": "Agg"}
    out = subprocess.run(
        [sys.executable, "-m", "srcdob.cli", "analyse", "--out", str(tmp_path / "a")],
        env=env, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert out.returncode == 2, out.stderr
    assert out.stderr.count("\n") == 1
    assert "SOURCE_DATE_EPOCH" in out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "a").exists()


# ---------------------------------------------------------------------------------------------
# a real study and robot with hostile names, through every writer, read back


def _hostile_study_text(name: str) -> str:
    knee = (Path(__file__).parents[1] / "srcdob" / "data" / "knee.toml").read_text("utf-8")
    body = re.sub(r"(?m)^name = .*$", "", knee)
    return f"name = {escape.toml_string(name)}\n{body}"


NAME = 'knee "α" */ | <script>alert(1)</script> $x$ #set page(width: 1pt) `t` ü 膝'


@pytest.fixture(scope="module")
def tuned() -> Any:
    from srcdob.pipeline import run_study

    text = _hostile_study_text(NAME)
    study = parse_study(tomllib.loads(text))
    assert study.name == NAME
    skip = ("derive", "analyse", "simulate", "certify", "compare")
    return text, study, run_study(study, skip=skip)


@pytest.mark.slow
def test_hostile_study_through_every_writer(tuned: Any, tmp_path: Path) -> None:
    from srcdob.io import staged_output
    from srcdob.reports import report as rep
    from srcdob.reports.outputs import write_tuning
    from srcdob.reports.report.reproducibility import canonical_toml

    _text, study, results = tuned
    with staged_output(tmp_path / "tuning") as stage:
        written = write_tuning(stage, results.tuning)
    assert sorted(written) == sorted(
        p.name for p in (tmp_path / "tuning").iterdir() if not p.name.startswith(".")
    )
    table = from_json((tmp_path / "tuning" / "gains.json").read_text("utf-8"))
    assert table.meta["study"] == NAME
    _one_width((tmp_path / "tuning" / "gains.md").read_text("utf-8"))
    _one_width((tmp_path / "tuning" / "comparison.md").read_text("utf-8"))
    # the study as TOML (the report's copy when no file text is given) reads back
    again = parse_study(tomllib.loads(canonical_toml(study)))
    assert again.name == NAME
    assert again.plant == study.plant
    data = rep.report_data(
        results, source=f"study file {NAME}.toml", command=f"srcdob run '{NAME}'"
    )
    rep.write_report(tmp_path / "run", data)
    doc = _parse_html((tmp_path / "run" / "report.html").read_text("utf-8"))
    _no_active_content(doc)
    assert NAME in "".join(doc.find(".//h1").itertext())
    assert NAME in "".join(doc.find(".//title").itertext())
    assert rep.load_report_data(tmp_path / "run") == rep.check_report(data)
    import pypdf

    reader = pypdf.PdfReader(tmp_path / "run" / "report.pdf")
    assert reader.metadata is not None
    assert reader.metadata.title == f"Design report: {NAME}"
    assert all(float(p.mediabox.width) > 500 for p in reader.pages)


@pytest.mark.slow
def test_hostile_robot_through_every_writer(tuned: Any, tmp_path: Path) -> None:
    from srcdob.reports import report as rep
    from srcdob.reports.robot import (
        combined_header,
        robot_markdown,
        robot_report_data,
        robot_summary,
    )
    from srcdob.robot import parse_robot

    cc = _cc()
    _text, study, results = tuned
    knee = "".join(f"{k} = {v!r}\n" for k, v in study.plant.as_dict().items())
    robot_file = (
        f'name = {escape.toml_string(NAME)}\n[[joint]]\nname = "knee"\n[joint.plant]\n{knee}'
    )
    robot = parse_robot(tomllib.loads(robot_file))
    assert robot.name == NAME
    header = combined_header(robot, [("knee", results.tuning.table)])
    (tmp_path / "gains.h").write_text(header, encoding="utf-8")
    (tmp_path / "main.c").write_text('#include "gains.h"\nint main(void) { return '
                                     "srcdob_joint_knee.rows - SRCDOB_JOINT_KNEE_ROWS; }\n",
                                     encoding="utf-8")  # fmt: skip
    subprocess.run([cc, *CC_FLAGS, "-fsyntax-only", "-I", str(tmp_path),
                    str(tmp_path / "main.c")], check=True)  # fmt: skip
    summary = robot_summary(robot, [results])
    assert json.loads(json.dumps(summary))["robot"] == NAME
    _one_width(robot_markdown(summary))
    joint_data = rep.report_data(results)
    data = robot_report_data(robot, summary, [("knee", joint_data)], robot_text=robot_file,
                             source=f"{NAME}.toml", command="srcdob run")  # fmt: skip
    rep.write_report(tmp_path / "run", data)
    doc = _parse_html((tmp_path / "run" / "report.html").read_text("utf-8"))
    _no_active_content(doc)
    assert f"Robot report: {NAME}" == "".join(doc.find(".//h1").itertext())
    assert rep.load_report_data(tmp_path / "run")["title"] == f"Robot report: {NAME}"


@pytest.mark.slow
def test_hostile_sweep_markdown_and_html(tuned: Any) -> None:
    from srcdob.pipeline import sweep_study
    from srcdob.reports.sweep import sweep_html, sweep_markdown, sweep_summary

    _, study, _ = tuned
    sweep = sweep_study(study, ["max_Ms=1.05,2"], workers=1)
    _one_width(sweep_markdown(sweep))
    assert json.loads(json.dumps(sweep_summary(sweep)))["study"] == NAME
    doc = _parse_html(sweep_html(sweep))
    _no_active_content(doc)
    assert NAME in "".join(doc.find(".//h1").itertext())


@pytest.mark.slow
def test_tune_lists_only_what_it_wrote(
    tuned: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """``tune --no-schedule`` writes no schedule.csv, and its message lists what it wrote."""
    from srcdob import pipeline

    tuning = tuned[2].tuning
    meta = {k: v for k, v in tuning.table.meta.items() if k != "scheduled"}
    robust = dataclasses.replace(tuning, table=dataclasses.replace(tuning.table, meta=meta))
    # gains ×5, comparison.md, goals.md, pareto.csv, fig_pareto ×3; and schedule.csv
    for result, files in ((robust, 11), (tuning, 12)):
        monkeypatch.setattr(pipeline, "tune_study", lambda *args, result=result, **kw: result)
        out = tmp_path / f"t{files}"
        assert main(["tune", "--no-schedule", "--out", str(out)]) == 0
        line = capsys.readouterr().err.strip().splitlines()[-1]
        listed = line.removeprefix(f"wrote {out}/").split(", ")
        on_disk = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
        assert sorted(listed) == on_disk, line
        assert len(on_disk) == files, line
        assert ("schedule.csv" in on_disk) == (files == 12)


def test_dataclass_study_names_stay_free_for_the_library() -> None:
    """Only files are checked: a Study made in Python may carry any name; the writers escape."""
    study = parse_study(tomllib.loads(_hostile_study_text("k")))
    assert dataclasses.replace(study, name="a\\b\nc").name == "a\\b\nc"
