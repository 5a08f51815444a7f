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
import io
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import pytest

from srcdob.cli import main
from srcdob.io import dumps_json
from srcdob.params import parse_study
from srcdob.pipeline import StudyResults, run_study
from srcdob.reports import report as rep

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
    extras: rep.Extras
    data: dict[str, Any]
    html: str
    pdf: bytes
    files: dict[str, Any]  # the JSON outputs of the run, as srcdob run writes them


@pytest.fixture(scope="module")
def built(default_results: StudyResults) -> Built:
    results = default_results
    extras = rep.complete(results)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SOURCE_DATE_EPOCH", str(EPOCH))
        data = rep.roundtrip(
            rep.report_data(
                results,
                extras,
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
    return Built(results, extras, data, rep.render_html(data), rep.render_pdf(data), files)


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
        assert value == node, src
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
    for label in ("paper, section IV", "tuned pid+dob", "paper (ωC = 30·2π"):
        assert label in text, label
    # the default schedule jumps from ω_C ≈ 717 to ≈ 57 rad/s between bins 3 and 4
    assert "differ strongly" in text
    assert "factor 12.5" in text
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


def test_report_data_is_a_function_of_the_results(built: Built) -> None:
    """Building the data a second time gives the same JSON; the date alone follows
    SOURCE_DATE_EPOCH."""
    import datetime as dt

    date = dt.datetime.fromtimestamp(EPOCH, tz=dt.UTC)
    again = rep.roundtrip(
        rep.report_data(
            built.results,
            built.extras,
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
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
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
    assert figures == 9
    assert forms == figures


# ---------------------------------------------------------------------------------------------
# escaping


def test_user_strings_are_text_in_html_and_pdf(built: Built) -> None:
    study = dataclasses.replace(built.results.study, name=HOSTILE)
    results = dataclasses.replace(built.results, study=study)
    data = rep.roundtrip(
        rep.report_data(
            results,
            built.extras,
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


def test_srcdob_report_and_run_write_both_files(
    built: Built, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from srcdob import pipeline

    monkeypatch.setattr(pipeline, "run_study", lambda study, **kwargs: built.results)
    monkeypatch.setattr(rep, "complete", lambda results: built.extras)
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


def test_progress_is_quiet_unless_a_terminal() -> None:
    from srcdob.commands.report import StageProgress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty, pipe, quiet_tty = Terminal(), io.StringIO(), Terminal()
    for stream, quiet in ((tty, False), (pipe, False), (quiet_tty, True)):
        progress = StageProgress(2, "srcdob run", quiet=quiet, stream=stream)
        progress.started("verify")
        progress.finished("verify")
    assert "[1/2] verify done in" in tty.getvalue()
    assert pipe.getvalue() == ""
    assert quiet_tty.getvalue() == ""
