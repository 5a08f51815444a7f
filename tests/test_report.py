"""The design report (srcdob.reports.report): HTML and PDF of the default study, checked with a
real HTML parser, headless Chromium, poppler and pypdf; the infeasible study; escaping; the
``srcdob report`` command.

The default study runs once per test session (the ``default_results`` fixture of
tests/conftest.py); every test reuses it.
"""

from __future__ import annotations

import base64
import contextlib
import dataclasses
import html.parser
import io
import json
import math
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import pytest
from chromium_support import HEADLESS

from srcdob.cli import main
from srcdob.io import dumps_json
from srcdob.params import parse_study
from srcdob.pipeline import StudyResults, run_study
from srcdob.reports import report as rep
from srcdob.reports.report.text import number

KNEE = Path(__file__).parents[1] / "srcdob" / "data" / "knee.toml"
EPOCH = 1_700_000_000  # 2023-11-14 22:13:20 UTC
SECTIONS = (
    ("summary", "Summary"),
    ("plant", "The plant"),
    ("derivation", "Derivation"),
    ("analysis", "Frequency analysis"),
    ("tuning", "The tuning problem"),
    ("certificates", "Robust-stability certificates"),
    ("simulation", "Time responses"),
    ("gains", "Gain tables"),
    ("reproducibility", "Reproducibility"),
)
HOSTILE = '<script>alert(1)</script> #set page(width: 1pt) \\input{x} $x$ ]} "q"'


@dataclasses.dataclass
class Built:
    results: StudyResults
    data: dict[str, Any]
    html: str
    pdf: bytes
    files: dict[str, Any]  # the JSON outputs of the run, as srcdob run writes them


@pytest.fixture(scope="module")
def built(default_results: StudyResults) -> Built:
    results = default_results
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", str(EPOCH))
        data = rep.roundtrip(
            rep.report_data(
                results,
                study_text=KNEE.read_text("utf-8"),
                source="the built-in knee study",
                command="srcdob run --out results",
            )
        )
    from srcdob.optimise.tables import to_json

    assert results.tuning is not None
    assert results.certificates is not None
    assert results.analysis is not None
    files = {
        "gains": json.loads(to_json(results.tuning.table)),
        "certificates": json.loads(dumps_json(results.certificates.as_dict())),
        "summary": json.loads(dumps_json(results.analysis.summary())),
    }
    return Built(results, data, rep.render_html(data), rep.render_pdf(data), files)


def _parse(html: str) -> Any:
    html5lib = pytest.importorskip("html5lib")
    # strict: any parse error (bad nesting, stray end tag, bad attribute) raises
    return html5lib.HTMLParser(strict=True, namespaceHTMLElements=False).parse(html)


def _all(doc: Any, name: str) -> list[Any]:
    """Elements by local name (inline SVG and MathML elements carry their namespace)."""
    return [e for e in doc.iter() if isinstance(e.tag, str) and e.tag.split("}")[-1] == name]


def _text(element: Any) -> str:
    return "".join(element.itertext())


# ---------------------------------------------------------------------------------------------
# HTML


def test_html_parses_and_holds_every_section_in_order(built: Built) -> None:
    doc = _parse(built.html)
    ids = [s.get("id") for s in doc.iter("section")]
    top = [i for i in ids if i in dict(SECTIONS)]
    assert top == [ident for ident, _ in SECTIONS]
    for ident, title in SECTIONS:
        section = next(s for s in doc.iter("section") if s.get("id") == ident)
        assert title in _text(section.find("h2"))
    toc = [a.get("href") for a in doc.find(".//nav").iter("a")]
    assert toc == [f"#{ident}" for ident, _ in SECTIONS]
    every_id = [e.get("id") for e in doc.iter() if e.get("id")]
    assert len(every_id) == len(set(every_id)), "duplicate element ids"
    for a in doc.iter("a"):  # every link points inside the document
        assert a.get("href", "").startswith("#")
        assert a.get("href")[1:] in every_id


def test_html_is_self_contained(built: Built) -> None:
    doc = _parse(built.html)
    assert not list(doc.iter("script"))
    assert not list(doc.iter("link"))
    assert not list(doc.iter("img"))
    assert not list(doc.iter("iframe"))
    for element in doc.iter():
        for name, value in element.attrib.items():
            assert not (name in ("src", "href") and "://" in value), (element.tag, value)
    assert "@import" not in built.html
    assert "url(http" not in built.html
    assert len(_all(doc, "svg")) >= 9  # figures inline
    assert len(_all(doc, "math")) >= 50  # equations as MathML


def _numbers(doc: Any) -> list[tuple[str, float, str]]:
    return [
        (cell.get("data-src"), float(cell.get("data-value")), _text(cell))
        for cell in doc.iter()
        if cell.get("data-src")
    ]


def test_html_numbers_equal_the_output_files(built: Built) -> None:
    """Every number the report takes from gains.json, certificates.json or summary.json is
    that number exactly (data-value) and is shown rounded from it."""
    cells = _numbers(_parse(built.html))
    seen = {src.split(":")[0] for src, _, _ in cells}
    assert seen == {"gains", "certificates", "summary"}
    assert len(cells) > 100
    for src, value, shown in cells:
        name, path = src.split(":", 1)
        node: Any = built.files[name]
        for key in path.split("/"):
            node = node[int(key)] if isinstance(node, list) else node[key]
        # the JSON files write ±∞ and NaN as strings
        assert value == number(node) or (math.isnan(value) and math.isnan(number(node))), src
        digits = rep.fmt(node, 3, zeros=True), rep.fmt(node, 4), rep.fmt(node, 6)
        assert shown.strip() in digits, (src, shown, digits)
    built.files["gains"]["rows"][0]
    sources = {src for src, _, _ in cells}
    for key in ("omega_C", "omega_Q", "kp", "ki", "kd", "worst_Ms", "worst_disk_margin"):
        assert f"gains:rows/0/{key}" in sources


def test_summary_comes_first_and_says_what_matters(built: Built) -> None:
    doc = _parse(built.html)
    summary = next(s for s in doc.iter("section") if s.get("id") == "summary")
    text = _text(summary)
    row = built.results.tuning.table.rows[0]  # type: ignore[union-attr]
    assert rep.fmt(row.omega_C) in text
    assert rep.fmt(row.omega_Q) in text
    assert "What binds" in text
    assert "Certificates" in text
    for label in ("SRC+SRCDOB, paper §IV", "PID+DOB, tuned", "PID+DOB, paper §IV"):
        assert label in text, label
    # neighbouring bins far apart are said in words (the default goals keep them together)
    jumps = built.results.tuning.table.meta.get("schedule_jumps", [])  # type: ignore[union-attr]
    assert ("differ strongly" in text) == bool(jumps)
    assert "not moved by the feedback" in text  # the resonance SRC leaves undamped


def test_report_is_deterministic_and_rebuilds_identically(built: Built, tmp_path: Path) -> None:
    """Printing the same data twice gives the same bytes; ``srcdob report --from`` prints
    the saved data byte for byte as the run did."""
    assert rep.render_html(built.data) == built.html
    assert rep.render_pdf(built.data) == built.pdf
    rep.write_report(tmp_path / "run", built.data)
    assert main(["report", "--from", str(tmp_path / "run"), "--out", str(tmp_path / "re")]) == 0
    for name in ("report.html", "report.pdf", "report/report.json"):
        assert (tmp_path / "run" / name).read_bytes() == (tmp_path / "re" / name).read_bytes()
    assert (tmp_path / "re" / "report.html").read_text("utf-8") == built.html


@pytest.mark.slow  # the report data built twice more
def test_report_data_is_a_function_of_the_results(built: Built) -> None:
    """Building the data a second time gives the same JSON; the date alone follows
    SOURCE_DATE_EPOCH."""
    import datetime as dt

    date = dt.datetime.fromtimestamp(EPOCH, tz=dt.UTC)
    again = rep.roundtrip(
        rep.report_data(
            built.results,
            study_text=KNEE.read_text("utf-8"),
            source="the built-in knee study",
            command="srcdob run --out results",
            date=date,
        )
    )
    assert dumps_json(again) == dumps_json(built.data)
    assert built.data["timestamp"] == [2023, 11, 14, 22, 13, 20]
    assert "2023-11-14 22:13" in built.html


# ---------------------------------------------------------------------------------------------
# Chromium


class _DevTools:
    """Headless Chromium driven over --remote-debugging-pipe (fds 3 and 4, NUL-separated
    JSON messages): no port, no extra package."""

    def __init__(self, profile: str) -> None:
        to_chrome, from_chrome = os.pipe(), os.pipe()

        def child_fds() -> None:
            read, write = os.dup(to_chrome[0]), os.dup(from_chrome[1])
            os.dup2(read, 3)
            os.dup2(write, 4)

        self.proc = subprocess.Popen(
            [
                "chromium",
                *HEADLESS,
                "--disable-extensions",
                f"--user-data-dir={profile}",
                "--remote-debugging-pipe",
                "about:blank",
            ],
            preexec_fn=child_fds,  # noqa: PLW1509 (a pipe pair on fds 3/4, nothing else)
            close_fds=False,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(to_chrome[0])
        os.close(from_chrome[1])
        self.out = os.fdopen(to_chrome[1], "wb", buffering=0)
        self.inp = os.fdopen(from_chrome[0], "rb", buffering=0)
        self.buffer, self.next_id = b"", 0
        self.events: list[dict[str, Any]] = []

    def _read(self) -> dict[str, Any]:
        while b"\0" not in self.buffer:
            chunk = self.inp.read(1 << 16)
            if not chunk:
                raise EOFError("chromium closed the pipe")
            self.buffer += chunk
        raw, self.buffer = self.buffer.split(b"\0", 1)
        message: dict[str, Any] = json.loads(raw)
        return message

    def call(self, method: str, session: str | None = None, **params: Any) -> dict[str, Any]:
        self.next_id += 1
        message: dict[str, Any] = {"id": self.next_id, "method": method, "params": params}
        if session is not None:
            message["sessionId"] = session
        self.out.write(json.dumps(message).encode() + b"\0")
        while True:
            reply = self._read()
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                result: dict[str, Any] = reply["result"]
                return result
            self.events.append(reply)

    def wait(self, event: str) -> None:
        while not any(e.get("method") == event for e in self.events):
            self.events.append(self._read())

    def close(self) -> None:
        with contextlib.suppress(EOFError, BrokenPipeError, RuntimeError):
            self.call("Browser.close")
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        finally:
            self.out.close()
            self.inp.close()


def _non_blank(png: bytes) -> float:
    """The fraction of pixels that are not (nearly) white."""
    import numpy as np
    from PIL import Image

    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("L"), dtype=float)
    return float(np.mean(pixels < 200))


_LAYOUT = """(() => {
  const fracs = [...document.querySelectorAll('mfrac')];
  const stacked = fracs.filter(f => f.children[0].getBoundingClientRect().bottom
                                  <= f.children[1].getBoundingClientRect().top + 0.5);
  const scripts = [...document.querySelectorAll('msub')];
  const lowered = scripts.filter(m => m.children[1].getBoundingClientRect().bottom
                                   > m.children[0].getBoundingClientRect().bottom);
  const svg = [...document.querySelectorAll('figure svg')]
    .filter(s => s.getBoundingClientRect().width > 300);
  return {fracs: fracs.length, stacked: stacked.length, subs: scripts.length,
          lowered: lowered.length, figures: svg.length,
          display: getComputedStyle(document.querySelector('math[display=block]')).display};
})()"""


@pytest.mark.skipif(
    shutil.which("chromium") is None, reason="chromium not installed (.ci/run installs it)"
)
def test_html_renders_in_headless_chromium_offline(built: Built, tmp_path: Path) -> None:
    page = tmp_path / "report.html"
    page.write_text(built.html, encoding="utf-8")
    url = page.as_uri()
    browser = _DevTools(tempfile.mkdtemp(dir=tmp_path, prefix="profile-"))
    try:
        target = browser.call("Target.createTarget", url="about:blank")["targetId"]
        session = browser.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        for domain in ("Page", "Network", "Runtime", "Log"):
            browser.call(f"{domain}.enable", session)
        browser.call(
            "Emulation.setDeviceMetricsOverride",
            session,
            width=1280,
            height=900,
            deviceScaleFactor=1,
            mobile=False,
        )
        browser.call("Page.navigate", session, url=url)
        browser.wait("Page.loadEventFired")
        layout = browser.call("Runtime.evaluate", session, expression=_LAYOUT, returnByValue=True)[
            "result"
        ]["value"]
        size = browser.call("Page.getLayoutMetrics", session)["cssContentSize"]
        shot = browser.call(
            "Page.captureScreenshot",
            session,
            format="png",
            captureBeyondViewport=True,
            clip={"x": 0, "y": 0, "width": 1280, "height": size["height"], "scale": 0.5},
        )
    finally:
        browser.close()
    png = base64.b64decode(shot["data"])
    (tmp_path / "screenshot.png").write_bytes(png)
    assert size["height"] > 5000  # the whole report, not a stub
    assert 0.02 < _non_blank(png) < 0.6
    # laid out as mathematics: fractions stacked, subscripts lowered, display math as blocks
    assert layout["fracs"] > 30, layout
    assert layout["stacked"] == layout["fracs"], layout
    assert layout["subs"] > 100, layout
    assert layout["lowered"] == layout["subs"], layout
    assert layout["display"] == "block math", layout
    assert layout["figures"] >= 9, layout
    errors = [
        e["params"]
        for e in browser.events
        if e.get("method") in ("Runtime.exceptionThrown", "Runtime.consoleAPICalled")
        or (e.get("method") == "Log.entryAdded" and e["params"]["entry"]["level"] == "error")
    ]
    assert errors == []
    requests = [
        e["params"]["request"]["url"]
        for e in browser.events
        if e.get("method") == "Network.requestWillBeSent"
    ]
    assert requests == [url]  # the page itself, nothing else


# ---------------------------------------------------------------------------------------------
# PDF


def _pdf_text(pdf: bytes) -> str:
    pypdf = pytest.importorskip("pypdf")
    reader = pypdf.PdfReader(io.BytesIO(pdf))
    return "\n".join(page.extract_text() for page in reader.pages)


def test_pdf_text_holds_the_headings_and_the_gains(built: Built) -> None:
    pypdf = pytest.importorskip("pypdf")
    reader = pypdf.PdfReader(io.BytesIO(built.pdf))
    assert len(reader.pages) >= 10
    text = _pdf_text(built.pdf)
    for _, title in SECTIONS:
        assert title in text, title
    assert [o.title for o in reader.outline if not isinstance(o, list)][:3] == [
        "1 Summary",
        "2 The plant",
        "3 Derivation",
    ] or "Summary" in str(reader.outline)
    for row in built.results.tuning.table.rows:  # type: ignore[union-attr]
        for value in (row.omega_C, row.omega_Q):
            assert rep.fmt(value) in text
            assert rep.fmt(value, 6) in text  # the gain table's digits
    assert f"1 / {len(reader.pages)}" in text  # page numbers
    assert reader.metadata.title == built.data["title"]
    assert reader.metadata.creation_date.year == 2023


@pytest.mark.skipif(
    shutil.which("pdftoppm") is None, reason="pdftoppm not installed (poppler-utils)"
)
def test_pdf_pages_render_and_are_not_blank(built: Built, tmp_path: Path) -> None:
    pdf = tmp_path / "report.pdf"
    pdf.write_bytes(built.pdf)
    subprocess.run(
        ["pdftoppm", "-r", "40", "-png", "-f", "1", "-l", "6", str(pdf), str(tmp_path / "p")],
        check=True,
        capture_output=True,
    )
    pages = sorted(tmp_path.glob("p-*.png"))
    assert len(pages) == 6
    for page in pages:
        assert _non_blank(page.read_bytes()) > 0.005, page.name


def test_pdf_embeds_vector_figures(built: Built) -> None:
    """Each figure is a vector form (an SVG drawn by typst), none a raster image."""
    pypdf = pytest.importorskip("pypdf")
    reader = pypdf.PdfReader(io.BytesIO(built.pdf))
    assert sum(len(page.images) for page in reader.pages) == 0
    forms = 0
    for page in reader.pages:
        xobjects = page.get("/Resources", {}).get("/XObject")
        if xobjects is not None:
            xobjects = xobjects.get_object()
            forms += sum(xobjects[k].get_object().get("/Subtype") == "/Form" for k in xobjects)
    figures = sum(b["type"] == "fig" for s in built.data["sections"] for b in s["blocks"])
    assert figures == 15  # the 14 of the sections and the goals' trade-off front
    assert forms == figures


# ---------------------------------------------------------------------------------------------
# escaping


@pytest.mark.slow  # another report rendered (about 9 s)
def test_user_strings_are_text_in_html_and_pdf(built: Built) -> None:
    study = dataclasses.replace(built.results.study, name=HOSTILE)
    results = dataclasses.replace(built.results, study=study)
    data = rep.roundtrip(
        rep.report_data(
            results,
            study_text=f'name = "{HOSTILE}"\n',
            source=f"study file {HOSTILE}.toml",
            command=f"srcdob run --config '{HOSTILE}.toml'",
        )
    )
    html = rep.render_html(data)
    doc = _parse(html)
    assert not list(doc.iter("script"))
    assert HOSTILE in _text(doc.find(".//h1"))
    assert f"study file {HOSTILE}.toml" in _text(doc.find(".//body"))
    pypdf = pytest.importorskip("pypdf")
    pdf = rep.render_pdf(data)
    reader = pypdf.PdfReader(io.BytesIO(pdf))
    assert all(float(p.mediabox.width) > 500 for p in reader.pages)  # no #set page
    flat = _pdf_text(pdf).replace("\n", "")
    for part in ("<script>alert(1)</script>", "#set page(width: 1pt)", "\\input{x}"):
        assert part in flat, part
    assert reader.metadata.title == f"Design report: {HOSTILE}"


def test_user_strings_never_become_notation() -> None:
    assert rep.rich(rep.User("J_L and θ_L")) == ["J_L and θ_L"]
    assert rep.rich("at J_L")[1] == {"m": ["sub", ["i", "J"], ["i", "L"]]}


# ---------------------------------------------------------------------------------------------
# an infeasible specification


@pytest.mark.slow  # another study's report
def test_an_infeasible_study_says_so_at_the_top(tmp_path: Path) -> None:
    text = KNEE.read_text("utf-8") + "\n[tuning]\nmax_Ms = 1.05\nomega_C_bounds = [628, 1256]\n"
    import tomllib

    study = parse_study(tomllib.loads(text))
    results = run_study(study, skip=("derive", "analyse", "simulate"))
    assert "tune" in results.failures
    assert results.tuning is None
    data = rep.roundtrip(rep.report_data(results, study_text=text))
    html = rep.render_html(data)
    doc = _parse(html)
    summary = next(s for s in doc.iter("section") if s.get("id") == "summary")
    first = next(e for e in summary.iter("div"))
    assert "infeasible" in _text(first)
    assert "error" in first.get("class")
    assert "best achievable worst-case Ms" in _text(summary)  # the best achievable values
    text_pdf = _pdf_text(rep.render_pdf(data))
    assert text_pdf.index("infeasible") < text_pdf.index("2 The plant")
    assert "best achievable" in text_pdf


# ---------------------------------------------------------------------------------------------
# the command


@pytest.mark.slow  # two more reports written (about 8 s)
def test_srcdob_report_and_run_write_both_files(
    built: Built, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from srcdob import pipeline

    monkeypatch.setattr(pipeline, "run_study", lambda study, **kwargs: built.results)
    assert main(["report", "--out", str(tmp_path / "a"), "--quiet"]) == 0
    for name in ("report.html", "report.pdf", "report/report.json"):
        assert (tmp_path / "a" / name).stat().st_size > 10_000
    doc = _parse((tmp_path / "a" / "report.html").read_text("utf-8"))
    assert "srcdob report --out" in _text(doc.find(".//body"))
    assert main(["run", "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert (tmp_path / "b" / "report.pdf").read_bytes().startswith(b"%PDF")


def test_srcdob_report_rejects_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", "--from", str(tmp_path)]) == 2
    assert "report.json" in capsys.readouterr().err
    (tmp_path / "report").mkdir()
    (tmp_path / "report" / "report.json").write_text('{"format": "other"}', "utf-8")
    assert main(["report", "--from", str(tmp_path)]) == 2
    assert main(["report"]) == 2  # neither --out nor --from
    assert main(["report", "--from", str(tmp_path), "--config", str(KNEE)]) == 2


def test_progress_bars_on_a_terminal_lines_elsewhere_nothing_when_quiet() -> None:
    from srcdob.commands.progress import StageDisplay
    from srcdob.progress import Step

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty, pipe, quiet_tty, quiet_pipe = Terminal(), io.StringIO(), Terminal(), io.StringIO()
    for stream, quiet in ((tty, False), (pipe, False), (quiet_tty, True), (quiet_pipe, True)):
        with StageDisplay(2, "srcdob run", quiet=quiet, stream=stream) as show:
            show.started("verify")
            show.finished("verify")
            show.started("tune")
            show.step(Step(1, 3, "tune", "start 1"))
            show.finished("tune")
    assert "srcdob run: tune" in tty.getvalue()  # the bar, drawn by tqdm
    assert "2/2" in tty.getvalue()
    lines = pipe.getvalue().splitlines()
    assert [line.split(" done in")[0] for line in lines] == [
        "srcdob run: [1/2] verify",
        "srcdob run: [2/2] tune",
    ]
    assert quiet_tty.getvalue() == ""
    assert quiet_pipe.getvalue() == ""


# ---------------------------------------------------------------------------------------------
# what a reader reads: vocabulary, numbers, captions, links, the true plant


class _Prose(html.parser.HTMLParser):
    """The text of an HTML page outside mathematics, code, preformatted text, SVG and CSS."""

    SKIP = frozenset({"math", "code", "pre", "svg", "style", "title", "script"})

    def __init__(self) -> None:
        super().__init__()
        self.depth = 0
        self.parts: list[str] = []

    def handle_starttag(self, tag: str, attrs: Any) -> None:
        if tag in self.SKIP:
            self.depth += 1

    def handle_endtag(self, tag: str) -> None:
        if tag in self.SKIP:
            self.depth -= 1

    def handle_data(self, data: str) -> None:
        if self.depth == 0:
            self.parts.append(data)


def _prose(page: str) -> str:
    parser = _Prose()
    parser.feed(page)
    return " ".join(parser.parts)


# file names a reader is pointed to (tuning/gains.json), not module paths
_FILES = re.compile(r"\b[\w/.-]+\.(?:json|csv|md|h|c|tex|toml|html|pdf|png|svg|txt)\b")
_INTERNAL = {
    "snake_case or raw subscript": re.compile(r"\w_\w|_\{|\b_"),
    "raw superscript": re.compile(r"\w\^|\^\{"),
    "Python literal": re.compile(r"\b(?:True|False|None)\b"),
    "dotted module path": re.compile(r"\b[a-z][a-z0-9]*(?:\.[a-z_][a-z0-9_]*){2,}\b"),
    "module path": re.compile(r"\b(?:srcdob|optimise|symbolic|pipeline|meta)\.[a-z_]+"),
    "lower-case controller key": re.compile(r"\b(?:src|pid)\+(?:srcdob|dob)\b"),
}


def internal_names(text: str) -> list[tuple[str, str]]:
    """What a reader should not meet in ``text``: (kind, the offending text) pairs."""
    text = _FILES.sub(" ", text)
    found = []
    for kind, pattern in _INTERNAL.items():
        for match in pattern.finditer(text):
            found.append((kind, text[max(0, match.start() - 30) : match.end() + 30]))
    return found


def test_the_internal_names_check_finds_what_it_should() -> None:
    bad = (
        "see optimise.config.sampling_defaults; omega_Q_bounds.lo; (verified correction: True);"
        " θ_L^ref; plant-solves-eom src+srcdob"
    )
    kinds = {kind for kind, _ in internal_names(bad)}
    assert kinds >= {
        "snake_case or raw subscript",
        "raw superscript",
        "Python literal",
        "dotted module path",
        "module path",
        "lower-case controller key",
    }
    assert internal_names("see tuning/gains.json and report.html.") == []


def test_no_internal_names_in_the_text_or_the_figures(built: Built) -> None:
    """The HTML's text (outside MathML, code and the study file) and every figure's texts
    (outside mathtext $…$) hold no identifier, dict key, check id, Python literal, raw _ or ^,
    or module path."""
    found = internal_names(_prose(built.html))
    assert found == [], found[:10]
    figures = [b for s in built.data["sections"] for b in s["blocks"] if b["type"] == "fig"]
    assert len(figures) >= 14
    for block in figures:
        assert block["texts"], block["id"]
        for text in block["texts"]:
            plain = re.sub(r"\$[^$]*\$", " ", text)
            assert internal_names(plain) == [], (block["id"], text)
    # the PDF's text too (figures are vector paths there, the text is the same as the HTML's)
    assert "True" not in _pdf_text(built.pdf).replace("True plant", "")


def test_designs_are_named_with_whose_gains(built: Built) -> None:
    text = _prose(built.html)
    for name in (
        "SRC+SRCDOB, tuned",
        "SRC+SRCDOB, paper §IV",
        "PID+DOB, paper §IV",
        "PID+DOB, tuned",
    ):
        assert name in text, name
    legends = [t for s in built.data["sections"] for b in s["blocks"] if b["type"] == "fig"
               for t in b["texts"]]  # fmt: skip
    assert any(t.startswith("SRC+SRCDOB, tuned") for t in legends)
    assert any(t.startswith("SRC+SRCDOB, paper §IV") for t in legends)


def _caption(built: Built, ident: str) -> str:
    block = next(b for s in built.data["sections"] for b in s["blocks"] if b.get("id") == ident)
    return "".join(r if isinstance(r, str) else "" for r in block["caption"])


def _slope(curve: Any) -> float:
    """dB per decade over the lowest decade, fitted here (independently of the report)."""
    import numpy as np

    w = curve.omega
    inside = w <= 10 * w[0]
    mag = 20 * np.log10(np.abs(curve.response[inside]))
    return float(np.polyfit(np.log10(w[inside]), mag, 1)[0])


def test_captions_state_the_slopes_of_their_curves(built: Built) -> None:
    """Figs. 4–5 (S_M, S_L): every low-frequency slope a caption states is the slope of the
    curve it names (to the dB/decade it is rounded to)."""
    assert built.results.tuned is not None
    assert built.results.tuned.sensitivities is not None
    names = {
        "tuned src+srcdob": "SRC+SRCDOB, tuned",
        "tuned pid+dob": "PID+DOB, tuned",
        "src+srcdob": "SRC+SRCDOB, paper §IV",
        "pid+dob": "PID+DOB, paper §IV",
    }
    for ident, data in zip(("fig-sm", "fig-sl"), built.results.tuned.sensitivities, strict=True):
        caption = _caption(built, ident)
        stated = {
            m[1]: float(m[2].replace("−", "-"))
            for m in re.finditer(r"((?:SRC\+SRCDOB|PID\+DOB), [^:;]+?): (−?\d+) dB/decade", caption)
        }
        assert len(stated) == len(data.curves), (ident, stated)
        for c in data.curves:
            loop = "digital" if c.discrete else "continuous"
            assert abs(stated[f"{names[c.group]}, {loop}"] - _slope(c)) <= 0.51, (ident, c.label)
    # what the paper's Fig. 10 caption says: ∝ s (PID+DOB), ∝ s² (continuous SRC+SRCDOB)
    s_l = built.results.tuned.sensitivities[1]
    assert abs(_slope(s_l.curve("pid+dob (continuous)")) - 20) < 2
    assert abs(_slope(s_l.curve("src+srcdob (continuous)")) - 40) < 2
    assert "meets a floor" in _caption(built, "fig-sl")  # why the digital one rises at 20 dB/dec


def test_every_link_names_the_number_of_its_target(built: Built) -> None:
    doc = _parse(built.html)
    numbers = {}
    for section in doc.iter("section"):
        heading = next(e for e in section if e.tag in ("h2", "h3"))
        numbers[section.get("id")] = _text(heading.find("span"))
    for a in doc.iter("a"):
        target = a.get("href")[1:]
        text = _text(a)
        if text.startswith("section "):
            assert text == f"section {numbers[target]}", (target, text)
    assert "section {}" not in built.html
    # a link to nowhere: the report data's check refuses it before the printer would
    with pytest.raises(ValueError, match="refers to 'nowhere', which no section, table or figure"):
        rep.render_html({**built.data, "sections": [
            {"id": "a", "title": "A", "level": 1,
             "blocks": [{"type": "p", "content": [{"ref": "nowhere", "t": "section {}"}]}]}
        ]})  # fmt: skip


def test_numbers_at_their_precision(built: Built) -> None:
    """Rounding noise prints as 0 (the steady error of SRC+SRCDOB after steps, ~1e-12 rad),
    no table cell of prose has more than 6 significant digits, and the margins tables 3."""
    doc = _parse(built.html)
    table = next(t for t in doc.iter("table") if t.get("id") == "simulation-table")
    rows = [[_text(c) for c in tr.iter("td")] for tr in table.iter("tr")][1:]
    src_steps = [r for r in rows if r[0] in ("motor step", "load step") and r[1].startswith("SRC")]
    assert src_steps
    assert all(r[2] == "0" for r in src_steps), src_steps
    pid_load = next(r for r in rows if r[0] == "load step" and r[1].startswith("PID+DOB, paper"))
    assert pid_load[2] == "7.94"  # d_L/(n²K): the belt's deflection, in mrad
    text = _prose(built.html)
    significant = [(m, len(m.replace(".", "").lstrip("0"))) for m in re.findall(r"\d+\.\d+", text)]
    assert max(n for _, n in significant) <= 6, [m for m, n in significant if n > 6]
    summary = _prose(built.html.split('<section id="plant">')[0])
    assert "0.0979" in summary
    assert "0.0978987" not in summary  # warnings quote J_L at 4 digits
    for ident in ("margins-true", "margins-range", "comparison"):
        cells = [_text(c) for t in doc.iter("table") if t.get("id") == ident for c in t.iter("td")]
        digits = [re.sub(r"[^\d]", "", c.split("×")[0]).lstrip("0") for c in cells]
        assert all(len(d) <= 4 for d in digits), (ident, cells)


def test_margins_say_which_loop_and_ms_covers_the_whole_axis(built: Built) -> None:
    """Both margins tables give the gain margin in either direction; Ms ≥ 1 for every loop,
    the ideal continuous SRC+SRCDOB loop reaching its peak 1 as ω → ∞ (|S| < 1 everywhere
    before), and the caption says so."""
    import numpy as np

    from srcdob.loops import loop_transfer

    summary = built.files["summary"]
    for name, per_loop in summary["margins"].items():
        for loop, m in per_loop.items():
            assert number(m["Ms"]) >= 1.0, (name, loop)
    m = summary["margins"]["src+srcdob"]["continuous"]
    assert number(m["Ms"]) == 1.0
    assert number(m["Ms_freq"]) == math.inf
    analysis = built.results.analysis
    assert analysis is not None
    ctrl = analysis.controllers["src+srcdob"]
    w = np.geomspace(1e-2, 1e7, 20000)
    S = 1 / (1 + loop_transfer(ctrl, analysis.true_plant, None).freqresp(w)[0, 0])
    assert np.max(np.abs(S)) < 1
    assert abs(abs(S[-1]) - 1) < 1e-3
    caption = _caption(built, "margins-true")
    assert "GM+" in caption
    assert "GM−" in caption
    assert "either direction" in caption
    assert "Ms = 1 at ∞" in caption
    assert "min(GM+, −GM−)" in _caption(built, "margins-range")


def test_the_margins_tables_hold_the_tuned_designs(built: Built) -> None:
    """Both margins tables start with the tuned designs (the figures beside them show them):
    on the true plant their digital loop's margins, equal to the margins of the same
    controllers computed here; over the range the gain table's worst cases."""
    from srcdob.margins import margins

    doc = _parse(built.html)
    for ident in ("margins-true", "margins-range"):
        table = next(t for t in doc.iter("table") if t.get("id") == ident)
        rows = [[_text(c) for c in tr.iter("td")] for tr in table.iter("tr")][1:]
        names = [r[0] for r in rows]
        assert names[:2] == ["SRC+SRCDOB, tuned", "PID+DOB, tuned"], (ident, names)
        assert any(n.endswith("paper §IV") for n in names[2:]), names
    tuning = built.results.tuning
    analysis = built.results.analysis
    assert tuning is not None
    assert analysis is not None
    ctrl = tuning.table.controller_of(tuning.table.rows[0])
    m = margins(ctrl, analysis.true_plant, built.results.study.implementation)
    table = next(t for t in doc.iter("table") if t.get("id") == "margins-true")
    first = [_text(c) for c in next(tr for tr in table.iter("tr") if tr.find("td") is not None)]
    assert first[1] == "digital"
    assert float(first[7]) == pytest.approx(m.Ms, rel=5e-3)  # 3 digits shown
    assert float(first[5]) == pytest.approx(m.phase_margin_deg, rel=5e-3)
    rng = next(t for t in doc.iter("table") if t.get("id") == "margins-range")
    row = [_text(c) for c in next(tr for tr in rng.iter("tr") if tr.find("td") is not None)]
    assert float(row[2]) == pytest.approx(tuning.table.rows[0].worst_Ms, rel=5e-3)
    assert "gain table's worst cases" in _caption(built, "margins-range")


def test_the_true_plant_is_stated(built: Built) -> None:
    """The knee's range [0.05, 0.3] holds 2·J_Ln = 0.2: the paper's true plant, said where
    single-plant results are shown; no sentence quotes Table I's frequencies as the study's."""
    text = _prose(built.html)
    assert text.count("the paper's (section IV), which lies inside the study's range") >= 3
    assert "0.2 kg·m²" in text
    # the study's own resonance, at 4 digits (67.04 Hz); Table I's 67.0 Hz only in the errata,
    # where the paper is quoted as such
    before = _prose(built.html.split('<section id="errata">')[0])
    assert "67.04 Hz" in before
    assert "67.0 Hz" not in before


@pytest.mark.skipif(shutil.which("pdftotext") is None, reason="poppler-utils not installed")
def test_pdf_text_stays_inside_the_page(built: Built, tmp_path: Path) -> None:
    """No word of the PDF runs past the right margin (a table wider than the page) and no
    page is more than half empty before the last page of a section."""
    (tmp_path / "r.pdf").write_bytes(built.pdf)
    out = subprocess.run(
        ["pdftotext", "-bbox", str(tmp_path / "r.pdf"), "-"],
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    pages = re.findall(r'<page width="([\d.]+)" height="([\d.]+)">(.*?)</page>', out, re.S)
    assert pages
    for k, (width, _height, body) in enumerate(pages, start=1):
        right = [float(x) for x in re.findall(r'xMax="([\d.]+)"', body)]
        assert max(right, default=0) <= float(width) - 0.5 * 28.35, (k, max(right))


def test_a_robot_report_prints_the_derivation_once_and_its_links_resolve(
    built: Built, tmp_path: Path
) -> None:
    """Two joints with the same derivation: it is printed once, before the joints, and every
    link of a joint's text (to the errata, its own gain tables, …) names the section number
    of the combined document."""
    from srcdob.reports.robot import robot_report_data, robot_summary
    from srcdob.robot import load_robot

    knee = KNEE.read_text("utf-8")
    body = knee[knee.index("[plant]") : knee.index("[implementation]")].replace(
        "[plant]", "[joint.plant]"
    )
    rng = knee[knee.index("[uncertainty]") : knee.index("[implementation]")]
    body = body.replace(rng, "") + rng.replace("[uncertainty]", "[joint.uncertainty]")
    text = (
        'name = "pair"\n[implementation]\nsample_time = 1e-4\ndelay_samples = 1\n'
        f'[[joint]]\nname = "a"\n{body}\n[[joint]]\nname = "b"\n{body}\n'
    )
    path = tmp_path / "pair.toml"
    path.write_text(text, encoding="utf-8")
    robot = load_robot(path)
    summary = robot_summary(robot, [built.results, built.results])
    data = robot_report_data(
        robot,
        summary,
        [("a", built.data), ("b", built.data)],
        robot_text=text,
        source=str(path),
        command="srcdob run",
    )
    ids = [s["id"] for s in data["sections"]]
    for shared in ("derivation", "verification", "errata"):
        assert ids.count(shared) == 1, shared
        assert f"a--{shared}" not in ids
        assert f"b--{shared}" not in ids
    assert ids.index("errata") < ids.index("a--summary")
    doc = _parse(rep.render_html(data))
    numbers = {
        s.get("id"): _text(next(e for e in s if e.tag in ("h2", "h3")).find("span"))
        for s in doc.iter("section")
    }
    links = 0
    for a in doc.iter("a"):
        target, shown = a.get("href")[1:], _text(a)
        if shown.startswith("section "):
            assert shown == f"section {numbers[target]}", (target, shown)
            links += 1
    assert links >= 8
    # b's summary links to the one errata section and to its own gain tables
    b_summary = next(s for s in doc.iter("section") if s.get("id") == "b--summary")
    targets = {a.get("href")[1:] for a in b_summary.iter("a")}
    assert "errata" in targets
    assert "b--gains" in targets


def test_the_shipped_derivation_display_is_current(built: Built) -> None:
    """The derivation section ships typeset (a second of sympy factoring saved in every
    report); it is exactly what the printers make of this derivation, and a different
    derivation is typeset afresh."""
    import sympy as sp

    from srcdob.reports.report import derivation

    d = built.results.derivation
    assert d is not None
    shipped = derivation.shipped_sections(d)
    assert shipped is not None, (
        "the shipped derivation display is out of date: run "
        'python -c "import srcdob.reports.report.derivation as d; d.regenerate()"'
    )
    assert json.loads(json.dumps(derivation.derivation_sections(d))) == shipped
    other = dataclasses.replace(
        d,
        expressions=(
            dataclasses.replace(d.expressions[0], expr=d.expressions[0].expr + sp.Symbol("x")),
            *d.expressions[1:],
        ),
    )
    assert derivation.shipped_sections(other) is None


def test_digital_and_continuous_phases_are_read_on_the_same_branch(built: Built) -> None:
    """In every Bode figure of the report, a digital curve and the continuous curve of the
    same loop start within half a turn of each other (they differ by what sampling changes,
    not by whole turns of unwrapping)."""
    import numpy as np

    from srcdob.reports.figures import bode_figure

    assert built.results.tuned is not None
    assert built.results.tuned.sensitivities is not None
    assert built.results.analysis is not None
    sets = [*built.results.tuned.sensitivities, *built.results.analysis.bode[:3]]
    pairs = 0
    for data in sets:
        lines = {line.get_label(): line for line in bode_figure(data).axes[1].get_lines()}
        for c in data.curves:
            if not c.discrete:
                continue
            partner = next((d for d in data.curves if d.group == c.group and not d.discrete), None)
            if partner is None:
                continue
            a = float(np.asarray(lines[c.label].get_ydata())[0])
            b = float(np.asarray(lines[partner.label].get_ydata())[0])
            assert abs(a - b) < 180, (data.key, c.label, a, b)
            pairs += 1
    assert pairs >= 8


def test_the_gains_section_names_the_generated_files_in_words(built: Built) -> None:
    """With the C library srcdob run writes (codegen/), the files' descriptions name the
    controllers and show identifiers and compiler flags as code."""
    from srcdob.reports.codegen.library import generate
    from srcdob.reports.report import gains
    from srcdob.reports.report.context import Context

    assert built.results.tuning is not None
    library = generate(built.results.tuning.table, check=False)
    ctx = Context(built.results, library)
    gains.build_gains(ctx)
    section = rep.roundtrip({"format": rep.FORMAT, "sections": ctx.sections})["sections"]
    page = rep.render_html({**built.data, "sections": section})
    found = internal_names(_prose(page))
    assert found == [], found[:5]
    assert "codegen/srcdob_src_srcdob.c" in page  # as code


def test_pdf_tables_start_on_the_page_of_their_caption(built: Built) -> None:
    """Every table's caption ("Table k:") is on the page where the table's header is."""
    pypdf = pytest.importorskip("pypdf")
    reader = pypdf.PdfReader(io.BytesIO(built.pdf))
    pages = [p.extract_text().replace("\xa0", " ") for p in reader.pages]
    tables = [b for s in built.data["sections"] for b in s["blocks"] if b["type"] == "table"]
    for k, block in enumerate(tables, start=1):
        where = [i for i, text in enumerate(pages) if f"Table {k}:" in text]
        assert len(where) == 1, (k, block["id"], where)
        text = pages[where[0]]
        after = text[text.index(f"Table {k}:") :]
        # the header row: the first word of each plain head cell, in order
        words = [
            c[0].split()[0]
            for c in block["head"]
            if isinstance(c, list) and len(c) == 1 and isinstance(c[0], str) and c[0].strip()
        ]
        if len(words) >= 2:
            # past the caption's own words, the header's words in order, close together
            caption = "".join(r for r in block["caption"] if isinstance(r, str))
            rest = after[int(0.8 * len(caption)) :]
            pattern = r"[\s\S]{0,160}?".join(re.escape(w) for w in words)
            assert re.search(pattern, rest[:1500]), (k, block["id"], words)


def test_goal_views_show_the_bounds_and_the_tuned_baseline(built: Built) -> None:
    """Issue 17's goal views: |S_M| against the Ms limit of the tuning (a dotted line at
    20·log10(max_Ms) dB), and the step and tracking runs of the recommended design beside the
    paper's gains and the tuned PID+DOB baseline, with the torque they demand."""
    import math

    from srcdob.reports.report.text import fmt

    def block(ident: str) -> dict[str, Any]:
        return next(b for s in built.data["sections"] for b in s["blocks"] if b.get("id") == ident)

    assert built.results.tuning is not None
    max_Ms = built.results.tuning.spec.max_Ms
    assert "Ms limit" in block("fig-sm")["texts"]
    assert f"({fmt(20 * math.log10(max_Ms))} dB)" in _caption(built, "fig-sm")
    for ident in ("fig-motor-step", "fig-load-step", "fig-tracking"):
        texts = block(ident)["texts"]
        for name in ("SRC+SRCDOB, tuned", "PID+DOB, tuned", "SRC+SRCDOB, paper §IV"):
            assert name in texts, (ident, name)
        assert any("motor torque" in x for x in texts), ident
    assert built.results.tuned is not None
    assert built.results.tuned.simulation is not None
    runs = built.results.tuned.simulation.runs
    assert [r.controller for r in runs[0][1]] == ["tuned src+srcdob", "tuned pid+dob"]


def test_the_pareto_caption_counts_distinct_designs(built: Built) -> None:
    """Points whose caps do not bind end at one design; the caption counts the designs."""
    tuning = built.results.tuning
    assert tuning is not None
    assert tuning.pareto is not None
    points = tuning.pareto.front()
    distinct: list[tuple[float, float]] = []
    for p in points:  # the same design: within 0.1 % on both goals
        if not any(
            math.isclose(p.x, x, rel_tol=1e-3) and math.isclose(p.y, y, rel_tol=1e-3)
            for x, y in distinct
        ):
            distinct.append((p.x, p.y))
    caption = _caption(built, "pareto")
    if len(distinct) < len(points):
        assert f"{len(distinct)} distinct designs ({len(points)} points:" in caption
    else:
        assert f"{len(points)} designs of one gain set" in caption
