"""The second catalogue of hostile inputs (issue 16, items 4 and 5): names that would inject
into a format, report data that is not srcdob's, plant values whose products overflow, grids
and runs beyond their bounds, ``SOURCE_DATE_EPOCH``, robot files given to single-study
commands, output-only and non-number ``[tuning]`` values. Built as ``tests/test_catalogue.py``:
each case has its exit code, exactly one line on stderr naming the field, no traceback, and
every file under the case's folder (the output folder included) byte-identical before and
after. ``python tests/test_catalogue_hostile.py`` prints the counts.

The accepted hostile names (quotes, ``*/``, ``|``, ``<script>``, ``$``, backticks, unicode)
go through every writer in ``tests/test_escape.py``."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from catalogue_support import previous_results, snapshot

from srcdob.cli import main
from srcdob.io import staged_output

PLANT = {"J_M": "4e-5", "B_M": "1e-5", "J_L": "0.1", "B_L": "10.0", "K": "1.05", "n": "120"}


def study_text(
    plant: Mapping[str, str] | None = None,
    uncertainty: str = "J_L = [0.05, 0.3]",
    implementation: str = "sample_time = 1e-4\ndelay_samples = 1",
    tuning: str = "",
    top: str = 'name = "hostile"',
) -> str:
    """The knee study as TOML with values replaced (values are TOML literals)."""
    values = {**PLANT, **(plant or {})}
    body = "".join(f"{k} = {v}\n" for k, v in values.items())
    text = f"{top}\n[plant]\n{body}[uncertainty]\n{uncertainty}\n"
    text += f"[implementation]\n{implementation}\n"
    return text + (f"[tuning]\n{tuning}\n" if tuning else "")


def robot_text(
    top: str = 'name = "leg"', joint: str = 'name = "knee"', tuning: str = "", plant: str = ""
) -> str:
    """A one-joint robot file (the knee) with lines replaced or added."""
    body = plant or "".join(f"{k} = {v}\n" for k, v in PLANT.items())
    shared = f"[tuning]\n{tuning}\n" if tuning else ""
    return f"{top}\n{shared}[[joint]]\n{joint}\n[joint.plant]\n{body}"


@dataclass(frozen=True)
class Case:
    """``argv`` with ``{d}`` for the case's folder; ``files`` written there first; ``env``
    set for the call (``None`` removes a variable); ``patch`` module attributes set for the
    call (``"module:NAME"``: value); the exit code and a fragment of the one stderr line."""

    ident: str
    family: str
    argv: tuple[str, ...]
    code: int
    needle: str
    files: dict[str, str | bytes] = field(default_factory=dict)
    env: dict[str, str | None] = field(default_factory=dict)
    patch: dict[str, Any] = field(default_factory=dict)
    setup: Callable[[Path], None] | None = None


CASES: list[Case] = []
_OUT = ("--out", "{d}/out")
_CONFIG = ("--config", "{d}/study.toml")


def _study_case(
    ident: str, family: str, text: str, needle: str, commands: tuple[str, ...] = ("tune",)
) -> None:
    """One case per command, each on the study file ``text``."""
    extra = {
        "sweep": ("--grid", "max_Ms=1.5,2", "--workers", "1"),
        "synth": ("frf",),
        "verify": (),
        "certify": ("--fast",),
    }
    for command in commands:
        out = ("--out", "{d}/out.csv") if command == "synth" else _OUT
        argv = (command, *extra.get(command, ()), *_CONFIG)
        argv += () if command == "verify" else out
        CASES.append(Case(f"{ident}-{command}", family, argv, 2, needle, {"study.toml": text}))


# --- item 4: names that no format can show as they are, refused when the file is parsed ----
_BAD_NAMES = {
    "newline": '"knee\\n#error injected"',
    "backslash-newline": '"knee *\\\\\\n/ #error injected"',
    "carriage-return": '"knee\\rx"',
    "tab": '"knee\\tx"',
    "del": '"knee\\u007fx"',
    "nul": '"knee\\u0000x"',
    "c1-nel": '"knee\\u0085x"',
    "c1-csi": '"knee\\u009b31m"',
    "bidi-override": '"knee\\u202egpj.exe"',
    "zero-width": '"kn\\u200bee"',
    "line-separator": '"knee\\u2028x"',
    "backslash": '"knee\\\\input{x}"',
    "too-long": '"' + "k" * 201 + '"',
    "empty": '""',
    "blank": '"   "',
    "number": "5",
    "table": "{ a = 1 }",
    "list": '["a", "b"]',
    "multiline-literal": "'''knee\nx'''",
}
for _kind, _literal in _BAD_NAMES.items():
    _study_case(
        f"study-name-{_kind}",
        "names",
        study_text(top=f"name = {_literal}"),
        "name = ",
        ("tune", "run", "verify", "report") if _kind in ("newline", "backslash") else ("tune",),
    )
    CASES.append(
        Case(
            f"robot-name-{_kind}",
            "names",
            ("tune", *_CONFIG, *_OUT),
            2,
            "name = ",
            {"study.toml": robot_text(top=f"name = {_literal}")},
        )
    )
for _kind, _literal in {
    "newline": '"knee\\nx"',
    "comment-end": '"knee*/"',
    "path": '"../knee"',
    "space": '"left knee"',
    "unicode": '"knie-ü"',
    "digit-first": '"1knee"',
    "too-long": '"' + "k" * 65 + '"',
    "reserved": '"report"',
}.items():
    CASES.append(
        Case(
            f"joint-name-{_kind}",
            "names",
            ("tune", *_CONFIG, *_OUT),
            2,
            "joint[0].name",
            {"study.toml": robot_text(joint=f"name = {_literal}")},
        )
    )


# --- item 4: report.json that is not srcdob's report data (report --from) -------------------
_SVG = (
    '<svg xmlns="http://www.w3.org/2000/svg" width="10pt" height="10pt" viewBox="0 0 10 10">'
    '<path d="M 0 0 L 10 10" style="stroke: #000000"/></svg>'
)


def report_data(**changes: Any) -> dict[str, Any]:
    """A small valid report (every block type once), with top-level values replaced."""
    blocks = [
        {"type": "p", "content": ["text ", {"m": ["sub", ["i", "J"], ["i", "L"]]}]},
        {"type": "note", "level": "ok", "content": ["fine"]},
        {"type": "ul", "items": [["one"], [{"ref": "tab-x", "t": "the table"}]]},
        {"type": "pre", "text": 'name = "x"\n'},
        {"type": "eq", "lines": [["row", [["i", "x"], ["o", "="], ["n", "1"]]]], "tag": "(1)"},
        {
            "type": "table",
            "id": "tab-x",
            "caption": ["A table."],
            "head": [["a"], ["b"]],
            "rows": [[{"c": ["1"], "v": 1.0, "src": "gains:rows/0/x"}, ["2"]]],
            "align": "lr",
            "size": "",
        },
        {"type": "fig", "id": "fig-x", "svg": _SVG, "caption": ["A figure."]},
    ]
    data: dict[str, Any] = {
        "format": "srcdob-report/1",
        "title": "Design report: x",
        "subtitle": [["x"]],
        "date": "2023-11-14",
        "timestamp": [2023, 11, 14, 22, 13, 20],
        "generator": "srcdob",
        "footer": "x",
        "sections": [{"id": "summary", "title": "Summary", "level": 1, "blocks": blocks}],
    }
    data.update(changes)
    return data


def _with_block(block: dict[str, Any]) -> dict[str, Any]:
    data = report_data()
    data["sections"][0]["blocks"].append(block)
    return data


def _with_section(**changes: Any) -> dict[str, Any]:
    data = report_data()
    data["sections"][0].update(changes)
    return data


def _nested_math(depth: int) -> list[Any]:
    node: list[Any] = ["i", "x"]
    for _ in range(depth):
        node = ["row", [node]]
    return node


_LAUGHS = (
    '<?xml version="1.0"?><!DOCTYPE svg [<!ENTITY a "aaaaaaaaaa">'
    '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]>'
    '<svg xmlns="http://www.w3.org/2000/svg"><text>&b;</text></svg>'
)
_BAD_REPORTS: dict[str, tuple[str | bytes | dict[str, Any] | list[Any], str]] = {
    "binary": (bytes(range(256)), "not UTF-8"),
    "latin-1": ('{"title": "Gelenk ü"}'.encode("latin-1"), "not UTF-8"),
    "utf-16": (json.dumps(report_data()).encode("utf-16"), "not UTF-8"),
    "empty": ("", "not valid JSON"),
    "not-json": ("<html>", "not valid JSON"),
    "json-100000-deep": ("[" * 100000 + "]" * 100000, "nested too deeply"),
    "json-list": ([], "report"),
    "format-other": (report_data(format="other/1"), "format"),
    "format-missing": ({k: v for k, v in report_data().items() if k != "format"}, "format"),
    "unknown-top-key": (report_data(script="alert(1)"), "script"),
    "title-not-text": (report_data(title=["x"]), "title"),
    "timestamp-bad-date": (report_data(timestamp=[2023, 13, 40, 0, 0, 0]), "timestamp"),
    "timestamp-huge-year": (report_data(timestamp=[10**30, 1, 1, 0, 0, 0]), "timestamp"),
    "timestamp-strings": (report_data(timestamp=["2023"] * 6), "timestamp"),
    "sections-not-list": (report_data(sections={"a": 1}), "sections"),
    "section-level-3": (_with_section(level=3), "sections[0].level"),
    "section-level-true": (_with_section(level=True), "sections[0].level"),
    "section-id-path": (_with_section(id="../../etc/x"), "sections[0].id"),
    "section-id-typst": (_with_section(id='x> #read("/etc/passwd") <y'), "sections[0].id"),
    "section-id-duplicate": (_with_section(id="tab-x"), "duplicate id"),
    "section-extra-key": (_with_section(onload="x"), "sections[0]"),
    "block-unknown-type": (_with_block({"type": "script", "text": "alert(1)"}), "type"),
    "block-type-list": (_with_block({"type": ["p"], "content": []}), "type"),
    "block-extra-key": (_with_block({"type": "pre", "text": "", "html": "<b>"}), "blocks[7]"),
    "note-level-unknown": (
        _with_block({"type": "note", "level": "x onmouseover=", "content": []}),
        "level",
    ),
    "table-align-injection": (
        _with_block(
            {
                "type": "table",
                "id": "t2",
                "caption": [],
                "head": [["a"]],
                "rows": [],
                "align": '" onclick="alert(1)',
                "size": "",
            }
        ),
        "align",
    ),
    "table-ragged-row": (
        _with_block(
            {
                "type": "table",
                "id": "t2",
                "caption": [],
                "head": [["a"]],
                "rows": [[["1"], ["2"]]],
                "align": "l",
                "size": "",
            }
        ),
        "rows[0]",
    ),
    "cell-value-text": (
        _with_block(
            {
                "type": "table",
                "id": "t2",
                "caption": [],
                "head": [["a"]],
                "rows": [[{"c": ["1"], "v": "<script>"}]],
                "align": "l",
                "size": "",
            }
        ),
        ".v",
    ),
    "ref-dangling": (
        _with_block({"type": "p", "content": [{"ref": "nowhere", "t": "x"}]}),
        "nowhere",
    ),
    "run-unknown": (_with_block({"type": "p", "content": [{"html": "<script>"}]}), "content[0]"),
    "math-number-code": (
        _with_block({"type": "p", "content": [{"m": ["n", '1 #read("/etc/passwd")']}]}),
        ".m",
    ),
    "math-operator-code": (
        _with_block({"type": "p", "content": [{"m": ["o", "#sys.exit()"]}]}),
        ".m",
    ),
    "math-kind-unknown": (_with_block({"type": "p", "content": [{"m": ["script", "x"]}]}), ".m"),
    "math-space-text": (_with_block({"type": "p", "content": [{"m": ["sp", "1em"]}]}), ".m"),
    "math-200-deep": (_with_block({"type": "p", "content": [{"m": _nested_math(200)}]}), "deep"),
    "math-unhashable-op": (_with_block({"type": "p", "content": [{"m": ["o", [1]]}]}), ".m"),
    "lone-surrogate": (_with_block({"type": "pre", "text": "\ud800"}), "surrogate"),
    "svg-not-xml": (_with_block({"type": "fig", "id": "f2", "svg": "<svg", "caption": []}), "svg"),
    "svg-entities": (
        _with_block({"type": "fig", "id": "f2", "svg": _LAUGHS, "caption": []}),
        "svg",
    ),
    "svg-root-html": (
        _with_block({"type": "fig", "id": "f2", "svg": "<html><script/></html>", "caption": []}),
        "svg",
    ),
    "fig-id-path": (
        _with_block({"type": "fig", "id": "../../../tmp/x", "svg": _SVG, "caption": []}),
        ".id",
    ),
}


def _report_run(content: str | bytes | dict[str, Any] | list[Any]) -> Callable[[Path], None]:
    """A finished run's folder, as srcdob writes it, whose report.json holds ``content``."""
    if isinstance(content, dict | list):
        content = json.dumps(content, ensure_ascii=True)
    payload = content.encode("utf-8", "surrogatepass") if isinstance(content, str) else content

    def setup(d: Path) -> None:
        with staged_output(d / "run") as stage:
            stage.write_bytes("report/report.json", payload)

    return setup


for _kind, (_content, _needle) in _BAD_REPORTS.items():
    CASES.append(
        Case(
            f"report-from-{_kind}",
            "report data",
            ("report", "--from", "{d}/run", *_OUT),
            2,
            _needle,
            setup=_report_run(_content),
        )
    )
    if _kind in ("binary", "section-id-typst", "svg-entities", "fig-id-path"):
        # --from without --out rewrites report.html in place: nothing may be touched
        CASES.append(
            Case(f"report-from-{_kind}-in-place", "report data", ("report", "--from", "{d}/run"),
                 2, _needle, setup=_report_run(_content))
        )  # fmt: skip
CASES.append(
    Case("report-from-json-is-folder", "report data", ("report", "--from", "{d}/run", *_OUT),
         2, "report.json", {"run/report/report.json/x": "x"})
)  # fmt: skip


# --- item 5: plant values whose products overflow, checked before any work ------------------
_PLANTS: dict[str, tuple[dict[str, str], str]] = {
    "JM-tiny-K-huge": ({"J_M": "1e-308", "K": "1e308"}, "plant.J_M"),
    "K-1e308": ({"K": "1e308"}, "plant.K"),
    "K-subnormal": ({"K": "1e-320"}, "plant.K"),
    "n-1e308": ({"n": "1e308"}, "plant.n"),
    "n-1e160": ({"n": "1e160"}, "plant.n"),
    "n-1e-5": ({"n": "1e-5"}, "plant.n"),
    "J_M-1e-25": ({"J_M": "1e-25"}, "plant.J_M"),
    "J_L-1e308": ({"J_L": "1e308"}, "plant.J_L"),
    "J_L-1e25": ({"J_L": "1e25"}, "plant.J_L"),
    "B_M-1e308": ({"B_M": "1e308"}, "plant.B_M"),
    "B_L-1e300": ({"B_L": "1e300"}, "plant.B_L"),
    "all-scaled-1e-300": (
        {"J_M": "4e-305", "B_M": "1e-305", "J_L": "1e-301", "B_L": "1e-299", "K": "1.05e-300"},
        "plant",
    ),
    "all-scaled-1e300": (
        {"J_M": "4e295", "B_M": "1e295", "J_L": "1e299", "B_L": "1e301", "K": "1.05e300"},
        "plant",
    ),
    "n-1e100-J_L-1e199": ({"n": "1e100", "J_L": "1e199"}, "plant.J_L"),
}
for _kind, (_values, _needle) in _PLANTS.items():
    _uncertain = "J_L = [0.05, 0.3]" if "J_L" not in _values else ""
    _commands = ("tune", "run", "analyse", "simulate", "certify", "synth", "sweep", "verify")
    _study_case(
        f"plant-{_kind}",
        "plant values",
        study_text(_values, uncertainty=_uncertain),
        _needle,
        _commands if _kind in ("JM-tiny-K-huge", "K-1e308", "n-1e308") else ("tune", "analyse"),
    )
for _kind, _line, _needle in (
    ("K-to-1e308", "K = [1.0, 1e308]", "uncertainty.K"),
    ("J_L-to-1e30", "J_L = [0.05, 1e30]", "uncertainty.J_L"),
    ("J_L-from-1e-30", "J_L = [1e-30, 0.3]", "uncertainty.J_L"),
    ("n-to-1e10", "n = [1.0, 1e10]", "uncertainty.n"),
    ("B_L-to-1e308", "B_L = [0.0, 1e308]", "uncertainty.B_L"),
    ("corner-J_M-and-K", "J_M = [1e-20, 4e-5]\nK = [1.0, 1e300]", "uncertainty"),
):
    _study_case(
        f"uncertainty-{_kind}", "plant values", study_text(uncertainty=_line), _needle,
        ("tune", "analyse"),
    )  # fmt: skip
CASES.append(
    Case(
        "robot-joint-K-1e308",
        "plant values",
        ("tune", *_CONFIG, *_OUT),
        2,
        "joint[knee].plant.K",
        {"study.toml": robot_text(plant="".join(
            f"{k} = {'1e308' if k == 'K' else v}\n" for k, v in PLANT.items()))},
    )
)  # fmt: skip

# --- item 5: grids and runs beyond their bounds ---------------------------------------------
for _value in ("1002", "1000000000", "10" + "0" * 30, "-5"):
    CASES.append(
        Case(f"analyse-sweep-points-{_value[:12]}", "sizes", ("analyse", "--sweep-points", _value,
             *_OUT), 2, "--sweep-points")
    )  # fmt: skip
CASES.append(
    Case("analyse-sweep-points-1e9", "sizes", ("analyse", "--sweep-points", "1e9", *_OUT), 2,
         "--sweep-points")
)  # fmt: skip
for _command in ("analyse", "simulate"):
    for _value in ("1e300", "1e-300", "1e30", "1e-30", "1e12"):
        CASES.append(
            Case(f"{_command}-true-JL-factor-{_value}", "sizes",
                 (_command, "--true-JL-factor", _value, *_OUT), 2, "--true-JL-factor")
        )  # fmt: skip
# a stiff plant sampled at 100 MHz: the built-in scenarios would hold 2e8 and more samples
_FAST = study_text({"K": "1e6"}, implementation="sample_time = 1e-8\ndelay_samples = 1")
for _scenario in ("motor-step", "load-step", "tracking", "all"):
    CASES.append(
        Case(f"simulate-samples-{_scenario}", "sizes",
             ("simulate", "--scenario", _scenario, *_CONFIG, *_OUT), 2,
             "implementation.sample_time", {"study.toml": _FAST})
    )  # fmt: skip
_TRAJECTORY = "t,theta_L_ref\n" + "".join(f"{k * 1e-4:.4f},0.0\n" for k in range(300))
CASES.append(
    Case("simulate-trajectory-too-long", "sizes",
         ("simulate", "--scenario", "tracking", "--trajectory", "{d}/t.csv", *_OUT), 2,
         "--trajectory", {"t.csv": _TRAJECTORY},
         patch={"srcdob.simulate:MAX_SIMULATION_SAMPLES": 200})
)  # fmt: skip

# --- item 5: SOURCE_DATE_EPOCH ----------------------------------------------------------------
for _value in ("abc", "", " ", "-1", "1e9", "1.5", "0x10", "12abc", "+12", "1_000",
               "99999999999999999999", "253402300800", "9" * 5000, "١٢٣"):  # fmt: skip
    for _command in ("tune", "report") if _value in ("abc", "") else ("tune",):
        CASES.append(
            Case(f"source-date-epoch-{_value[:12]!r}-{_command}", "SOURCE_DATE_EPOCH",
                 (_command, *_OUT), 2, "SOURCE_DATE_EPOCH", env={"SOURCE_DATE_EPOCH": _value})
        )  # fmt: skip
CASES.append(
    Case("source-date-epoch-verify", "SOURCE_DATE_EPOCH", ("verify",), 2, "SOURCE_DATE_EPOCH",
         env={"SOURCE_DATE_EPOCH": "abc"})
)  # fmt: skip

# --- item 5: robot files given to single-study commands ---------------------------------------
_SINGLE = ("verify", "derive", "analyse", "simulate", "certify", "synth", "sweep")
_ROBOTS = {
    "one-joint": robot_text(),
    "three-joints": robot_text()
    + robot_text().split("\n", 1)[1].replace('"knee"', '"hip"')
    + robot_text().split("\n", 1)[1].replace('"knee"', '"ankle"'),
    "joint-not-array": 'name = "leg"\njoint = 3\n',
    "joint-empty": 'name = "leg"\njoint = []\n',
}
for _robot, _text in _ROBOTS.items():
    for _command in _SINGLE if _robot == "one-joint" else ("verify", "analyse", "sweep"):
        _study_case(f"robot-file-{_robot}", "robot files", _text, "run, tune and report take",
                    (_command,))  # fmt: skip
for _command in _SINGLE:
    CASES.append(
        Case(f"robot-file-leg-{_command}", "robot files",
             (_command, "--config", "LEG", *(("frf", "--out", "{d}/o.csv") if _command == "synth"
              else ("--grid", "max_Ms=2", *_OUT) if _command == "sweep" else
              () if _command == "verify" else _OUT)),
             2, "run, tune and report take")
    )  # fmt: skip

# --- item 5: [tuning]: output-only keys, TOML dates and times, unknown keys -----------------
_TUNING = {
    "derived-string": ('derived = "anything"', "tuning.derived"),
    "derived-list": ('derived = ["max_Ms"]', "tuning.derived"),
    "derived-notes": ('derived_notes = { max_Ms = "why" }', "tuning.derived_notes"),
    "date": ("max_Ms = 1979-05-27", "tuning.max_Ms"),
    "time": ("horizon = 07:32:00", "tuning.horizon"),
    "datetime": ("bins = 1979-05-27T07:32:00Z", "tuning.bins"),
    "local-datetime": ("multistart = 1979-05-27T07:32:00", "tuning.multistart"),
    "date-in-bounds": ("omega_C_bounds = [1979-05-27, 100.0]", "tuning.omega_C_bounds"),
    "date-for-string": ("controller = 1979-05-27", "tuning.controller"),
    "date-unknown-key": ("deadline = 1979-05-27", "tuning.deadline"),
    "unknown-key": ("colour = 1", "tuning.colour"),
    "table": ("max_Ms = { value = 2 }", "tuning.max_Ms"),
}
for _kind, (_line, _needle) in _TUNING.items():
    _study_case(
        f"tuning-{_kind}",
        "tuning",
        study_text(tuning=_line),
        _needle,
        ("tune", "run", "sweep", "certify", "analyse")
        if _kind in ("derived-string", "date")
        else ("tune", "sweep"),
    )
for _kind, (_line, _needle) in (("derived", _TUNING["derived-string"]), ("date", _TUNING["date"])):
    CASES.append(
        Case(f"robot-shared-tuning-{_kind}", "tuning", ("tune", *_CONFIG, *_OUT), 2, _needle,
             {"study.toml": robot_text(tuning=_line)})
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------


def _argv(case: Case, d: Path) -> list[str]:
    from srcdob.robot import example_path

    return [a.replace("{d}", str(d)).replace("LEG", str(example_path())) for a in case.argv]


@pytest.mark.parametrize("case", CASES, ids=[c.ident for c in CASES])
def test_catalogue(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    case: Case,
) -> None:
    for name, content in case.files.items():
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8", errors="surrogatepass")
    previous_results(tmp_path)
    if case.setup is not None:
        case.setup(tmp_path)
    for key, value in case.env.items():
        if value is None:
            monkeypatch.delenv(key, raising=False)
        else:
            monkeypatch.setenv(key, value)
    for target, value in case.patch.items():
        module, _, name = target.partition(":")
        monkeypatch.setattr(f"{module}.{name}", value)
    before = snapshot(tmp_path)
    try:
        code = main(_argv(case, tmp_path))
    except SystemExit as exit_:  # argparse's own errors
        code = int(exit_.code or 0)
    captured = capsys.readouterr()
    err = captured.err
    assert code == case.code, err
    assert "Traceback" not in err + captured.out
    assert "Warning" not in err, err  # no RuntimeWarning lines before the message
    lines = [line for line in err.splitlines() if line.strip()]
    problem = [
        line for line in lines if not line.startswith("usage:") and not line.startswith("  ")
    ]
    assert len(problem) == 1, err  # argparse prints its usage lines before the one error line
    assert case.needle in problem[0], err
    assert snapshot(tmp_path) == before  # nothing written, nothing removed


def test_the_valid_report_data_prints(tmp_path: Path) -> None:
    """The base of the report-data cases is valid: ``report --from`` prints it, in place
    and into a new folder (so each case fails for its own change)."""
    _report_run(report_data())(tmp_path)
    assert main(["report", "--from", str(tmp_path / "run")]) == 0
    assert main(["report", "--from", str(tmp_path / "run"), "--out", str(tmp_path / "re")]) == 0
    assert (tmp_path / "re" / "report.pdf").read_bytes().startswith(b"%PDF")


def counts() -> dict[str, int]:
    """How many cases of each family, and by exit code."""
    out: dict[str, int] = {"cases": len(CASES)}
    for case in CASES:
        out[case.family] = out.get(case.family, 0) + 1
        out[f"exit {case.code}"] = out.get(f"exit {case.code}", 0) + 1
    return out


if __name__ == "__main__":
    json.dump(counts(), sys.stdout, indent=1)
    print()
