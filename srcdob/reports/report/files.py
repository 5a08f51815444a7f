"""Printing the report's data: HTML, PDF (typst), the data file and reading it back."""

from __future__ import annotations

import datetime as _dt
import json
import math
import re
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from srcdob.errors import InputError
from srcdob.io import dumps_json, read_text_file
from srcdob.reports.document import to_html, to_typst_source
from srcdob.reports.maths.nodes import MINUS, OPERATORS
from srcdob.reports.sanitise import sanitise_svg

if TYPE_CHECKING:
    from srcdob.io import StagedOutput

FORMAT = "srcdob-report/1"
REPORT_DATA = "report/report.json"  # under the run's directory


# ---------------------------------------------------------------------------------------------
# printing and files


def render_html(data: Mapping[str, Any]) -> str:
    """The report as one self-contained HTML file (the data checked first, :func:`check_report`)."""
    return to_html(check_report(data))


def render_pdf(data: Mapping[str, Any]) -> bytes:
    """The report as PDF (typst; fonts embedded, system fonts ignored for determinism)."""
    return _pdf(check_report(data))


def _pdf(data: Mapping[str, Any]) -> bytes:
    import typst

    stamp = data["timestamp"]
    source, figures = to_typst_source(data, stamp)
    year, month, day, hour, minute, second = (int(v) for v in stamp)
    when = _dt.datetime(year, month, day, hour, minute, second, tzinfo=_dt.UTC)
    with tempfile.TemporaryDirectory(prefix="srcdob-report-") as tmp:
        root = Path(tmp)
        for name, svg in figures.items():
            (root / name).write_text(svg, encoding="utf-8")
        (root / "report.typ").write_text(source, encoding="utf-8")
        try:
            pdf = typst.compile(
                str(root / "report.typ"),
                root=str(root),
                format="pdf",
                ignore_system_fonts=True,
                timestamp=when,
            )
        except typst.TypstError as err:  # data the schema passes but typst cannot typeset
            first = str(err).strip().splitlines()[0] if str(err).strip() else "no reason given"
            raise InputError(
                "report", data["title"], f"typst cannot typeset it ({first})"
            ) from None
    if not isinstance(pdf, bytes):
        raise TypeError("typst returned no PDF")
    return pdf


# ---------------------------------------------------------------------------------------------
# the data's schema (srcdob.reports.document), checked before anything is printed: a
# report.json is a file like any other, and --from prints whatever it holds

REPORT_DATA_LIMIT = 256 << 20  # bytes of report.json (a robot of 64 joints holds ~64 MB)
_TOP = ("format", "title", "subtitle", "date", "timestamp", "generator", "footer", "sections")
_BLOCKS: dict[str, tuple[str, ...]] = {
    "p": ("content",),
    "note": ("level", "content"),
    "ul": ("items",),
    "pre": ("text",),
    "eq": ("lines", "tag"),
    "table": ("id", "caption", "head", "rows", "align", "size"),
    "fig": ("id", "svg", "caption"),
}
# keys a block may have besides those: a figure's own texts and its label for screen readers
_OPTIONAL: dict[str, tuple[str, ...]] = {"fig": ("texts", "label")}
_RUNS = (("m",), ("dm",), ("b",), ("code",), ("ref", "t"))
_IDENT = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.:-]{0,199}")  # a typst label and a file name
_NUMBER = re.compile(r"[0-9]{1,30}(\.[0-9]{1,30})?(e[+-]?[0-9]{1,3})?")
_OPERATORS = frozenset(OPERATORS | {MINUS, "'", "!", "."})
_ACCENTS = ("dot", "ddot", "hat")
_ARITY = {"frac": 2, "sub": 2, "sup": 2, "subsup": 3}
_MATH_DEPTH = 64


class _Invalid(Exception):
    def __init__(self, where: str, problem: str) -> None:
        super().__init__(f"{where}: {problem}")


class _Checker:
    """One pass over report data: checks every value against the schema and returns a copy
    whose figures are sanitised; collects the ids and the references to check they match."""

    def __init__(self) -> None:
        self.ids: dict[str, str] = {}
        self.refs: list[tuple[str, str]] = []

    def text(self, where: str, value: Any) -> str:
        if not isinstance(value, str):
            raise _Invalid(where, f"must be a string, not {type(value).__name__}")
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            raise _Invalid(where, "holds a lone surrogate (no UTF-8 file can)") from None
        return value

    def table(
        self, where: str, value: Any, keys: tuple[str, ...], optional: tuple[str, ...] = ()
    ) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise _Invalid(where, f"must be an object with keys {', '.join(keys)}")
        if not set(keys) <= set(value) <= set(keys) | set(optional):
            extra = sorted(set(value) - set(keys) - set(optional)) or sorted(set(keys) - set(value))
            raise _Invalid(where, f"must have the keys {', '.join(keys)} (not {extra[0]!r})")
        return value

    def items(self, where: str, value: Any, *, nonempty: bool = False) -> list[Any]:
        if not isinstance(value, list) or (nonempty and not value):
            raise _Invalid(where, "must be a non-empty list" if nonempty else "must be a list")
        return value

    def ident(self, where: str, value: Any, *, define: bool) -> str:
        text = self.text(where, value)
        if not _IDENT.fullmatch(text):
            raise _Invalid(where, "must be an id of letters, digits, '_', '-', '.' or ':'")
        if define:
            if text in self.ids:
                raise _Invalid(where, f"duplicate id {text!r} (as {self.ids[text]})")
            self.ids[text] = where
        else:
            self.refs.append((where, text))
        return text

    def math(self, where: str, node: Any, depth: int = 0) -> list[Any]:
        if depth > _MATH_DEPTH:
            raise _Invalid(where, f"mathematics nested more than {_MATH_DEPTH} deep")
        if not isinstance(node, list) or not node or not isinstance(node[0], str):
            raise _Invalid(where, "must be a mathematics node [kind, …]")
        kind, args = node[0], node[1:]
        if kind in ("i", "t") and len(args) == 1:
            return [kind, self.text(where, args[0])]
        if (
            kind == "n"
            and len(args) == 1
            and isinstance(args[0], str)
            and _NUMBER.fullmatch(args[0])
        ):
            return node
        if kind == "o" and len(args) == 1 and _operator(args[0]):
            return node
        if kind == "sp" and len(args) == 1 and _finite(args[0]) and 0 <= args[0] <= 10:
            return node
        if kind == "row" and len(args) == 1 and isinstance(args[0], list) and args[0]:
            return ["row", [self.math(f"{where}[1]", n, depth + 1) for n in args[0]]]
        if kind in _ARITY and len(args) == _ARITY[kind]:
            return [
                kind,
                *(self.math(f"{where}[{k + 1}]", n, depth + 1) for k, n in enumerate(args)),
            ]
        if kind == "paren" and len(args) == 3 and _operator(args[0]) and _operator(args[1]):
            return ["paren", args[0], args[1], self.math(f"{where}[3]", args[2], depth + 1)]
        if kind == "acc" and len(args) == 2 and args[0] in _ACCENTS:
            return ["acc", args[0], self.math(f"{where}[2]", args[1], depth + 1)]
        raise _Invalid(where, f"not a mathematics node of srcdob ({str(node)[:40]})")

    def inline(self, where: str, value: Any) -> list[Any]:
        out: list[Any] = []
        for k, run in enumerate(self.items(where, value)):
            at = f"{where}[{k}]"
            if isinstance(run, str):
                out.append(self.text(at, run))
                continue
            keys = tuple(sorted(run)) if isinstance(run, dict) else ()
            if keys not in _RUNS:
                raise _Invalid(at, "must be text or one of {m}, {dm}, {b}, {code}, {ref, t}")
            if keys == ("m",):
                out.append({"m": self.math(f"{at}.m", run["m"])})
            elif keys == ("dm",):
                lines = self.items(f"{at}.dm", run["dm"], nonempty=True)
                out.append({"dm": [self.math(f"{at}.dm", n) for n in lines]})
            elif keys == ("ref", "t"):
                ref = self.ident(f"{at}.ref", run["ref"], define=False)
                out.append({"ref": ref, "t": self.text(f"{at}.t", run["t"])})
            else:
                out.append({keys[0]: self.text(f"{at}.{keys[0]}", run[keys[0]])})
        return out

    def cell(self, where: str, value: Any) -> Any:
        if not isinstance(value, dict):
            return self.inline(where, value)
        if "c" not in value or not set(value) <= {"c", "v", "src"}:
            raise _Invalid(where, "a cell must be inline content or {c, v, src}")
        out: dict[str, Any] = {"c": self.inline(f"{where}.c", value["c"])}
        if "v" in value:
            v = value["v"]
            if not (_finite(v) or v in ("inf", "-inf", "nan")):
                raise _Invalid(f"{where}.v", "must be a finite number, 'inf', '-inf' or 'nan'")
            out["v"] = v
        if "src" in value:
            out["src"] = self.text(f"{where}.src", value["src"])
        return out

    def block(self, where: str, value: Any) -> dict[str, Any]:
        kind = value.get("type") if isinstance(value, dict) else None
        if not isinstance(kind, str) or kind not in _BLOCKS:
            raise _Invalid(f"{where}.type", f"must be one of {', '.join(_BLOCKS)}")
        block = self.table(where, value, ("type", *_BLOCKS[kind]), _OPTIONAL.get(kind, ()))
        out: dict[str, Any] = {"type": kind}
        if kind in ("table", "fig"):
            out["id"] = self.ident(f"{where}.id", block["id"], define=True)
        if "content" in block:
            out["content"] = self.inline(f"{where}.content", block["content"])
        if "caption" in block:
            out["caption"] = self.inline(f"{where}.caption", block["caption"])
        if kind == "note":
            if block["level"] not in ("warning", "error", "ok"):
                raise _Invalid(f"{where}.level", "must be warning, error or ok")
            out["level"] = block["level"]
        elif kind == "ul":
            items = self.items(f"{where}.items", block["items"])
            out["items"] = [self.inline(f"{where}.items[{k}]", i) for k, i in enumerate(items)]
        elif kind == "pre":
            out["text"] = self.text(f"{where}.text", block["text"])
        elif kind == "eq":
            lines = self.items(f"{where}.lines", block["lines"], nonempty=True)
            out["lines"] = [self.math(f"{where}.lines[{k}]", n) for k, n in enumerate(lines)]
            out["tag"] = self.text(f"{where}.tag", block["tag"])
        elif kind == "table":
            out.update(self._table_body(where, block))
        elif kind == "fig":
            svg = self.text(f"{where}.svg", block["svg"])
            out["svg"] = sanitise_svg(svg, f"{where}.svg")
            if "texts" in block:
                texts = self.items(f"{where}.texts", block["texts"])
                out["texts"] = [self.text(f"{where}.texts[{k}]", x) for k, x in enumerate(texts)]
            if "label" in block:
                out["label"] = self.text(f"{where}.label", block["label"])
        return out

    def _table_body(self, where: str, block: dict[str, Any]) -> dict[str, Any]:
        head = self.items(f"{where}.head", block["head"], nonempty=True)
        align = self.text(f"{where}.align", block["align"])
        if len(align) != len(head) or not set(align) <= set("lrc"):
            raise _Invalid(f"{where}.align", f"must be one of l, r, c per column ({len(head)})")
        if block["size"] not in ("", "small"):
            raise _Invalid(f"{where}.size", "must be '' or 'small'")
        rows = []
        for k, row in enumerate(self.items(f"{where}.rows", block["rows"])):
            cells = self.items(f"{where}.rows[{k}]", row)
            if len(cells) != len(head):
                raise _Invalid(f"{where}.rows[{k}]", f"must have {len(head)} cells")
            rows.append([self.cell(f"{where}.rows[{k}][{j}]", c) for j, c in enumerate(cells)])
        return {
            "head": [self.cell(f"{where}.head[{j}]", c) for j, c in enumerate(head)],
            "rows": rows,
            "align": align,
            "size": block["size"],
        }

    def report(self, data: Any) -> dict[str, Any]:
        top = self.table("report", data, _TOP)
        if top["format"] != FORMAT:
            raise _Invalid("format", f"must be {FORMAT}")
        out: dict[str, Any] = {"format": FORMAT}
        for key in ("title", "date", "generator", "footer"):
            out[key] = self.text(key, top[key])
        stamp = top["timestamp"]
        if not (isinstance(stamp, list) and len(stamp) == 6 and all(_integer(v) for v in stamp)):
            raise _Invalid("timestamp", "must be [year, month, day, hour, minute, second]")
        try:
            _dt.datetime(*stamp)
        except (ValueError, OverflowError) as err:
            raise _Invalid("timestamp", f"not a date ({err})") from None
        out["timestamp"] = stamp
        lines = self.items("subtitle", top["subtitle"])
        out["subtitle"] = [self.inline(f"subtitle[{k}]", line) for k, line in enumerate(lines)]
        sections = []
        for k, value in enumerate(self.items("sections", top["sections"])):
            at = f"sections[{k}]"
            section = self.table(at, value, ("id", "title", "level", "blocks"))
            if section["level"] not in (1, 2) or isinstance(section["level"], bool):
                raise _Invalid(f"{at}.level", "must be 1 or 2")
            blocks = self.items(f"{at}.blocks", section["blocks"])
            sections.append(
                {
                    "id": self.ident(f"{at}.id", section["id"], define=True),
                    "title": self.text(f"{at}.title", section["title"]),
                    "level": section["level"],
                    "blocks": [self.block(f"{at}.blocks[{j}]", b) for j, b in enumerate(blocks)],
                }
            )
        out["sections"] = sections
        for where, ref in self.refs:
            if ref not in self.ids:
                raise _Invalid(where, f"refers to {ref!r}, which no section, table or figure is")
        return out


def _operator(value: Any) -> bool:
    return isinstance(value, str) and value in _OPERATORS


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def check_report(data: Any, field: str = "report", shown: object = "report data") -> dict[str, Any]:
    """``data`` checked against the report's schema (:mod:`srcdob.reports.document`: the
    keys, block types and fields, their types, ids unique and every reference to one of them)
    and returned as a copy whose figures are sanitised (:func:`srcdob.reports.sanitise.
    sanitise_svg`); an :class:`srcdob.errors.InputError` naming ``field`` and where in the
    data the problem is. A report is checked when it is printed first and again when ``srcdob
    report --from`` prints it from its ``report.json``: both print the same bytes."""
    try:
        return _Checker().report(data)
    except _Invalid as err:
        raise InputError(field, shown, f"not report data of srcdob ({err})") from None
    except InputError as err:  # an SVG figure that is no SVG
        problem = f"not report data of srcdob ({err.field}: {err.problem})"
        raise InputError(field, shown, problem) from None
    except RecursionError:
        raise InputError(field, shown, "not report data of srcdob (nested too deeply)") from None


def report_files(data: Mapping[str, Any], *, save_data: bool = True) -> dict[str, bytes]:
    """``report.html``, ``report.pdf`` and (``save_data``) ``report/report.json`` as bytes,
    from the data as :func:`check_report` returns it (what ``--from`` reads back)."""
    clean = check_report(data)
    files = {"report.html": to_html(clean).encode("utf-8"), "report.pdf": _pdf(clean)}
    if save_data:
        files[REPORT_DATA] = dumps_json(clean).encode("utf-8")
    return files


def stage_report(stage: StagedOutput, data: Mapping[str, Any], *, save_data: bool = True) -> None:
    """Add the report's files (:func:`report_files`) to an output being staged."""
    for name, payload in report_files(data, save_data=save_data).items():
        stage.write_bytes(name, payload)


def write_report(out: str | Path, data: Mapping[str, Any], *, save_data: bool = True) -> list[Path]:
    """``out/report.html``, ``out/report.pdf`` and (``save_data``) ``out/report/report.json``
    written beside a finished run's other files (``srcdob report --from``), each replaced
    atomically. Both documents are printed before anything is written."""
    from srcdob.io import add_to_output

    files = report_files(data, save_data=save_data)
    return add_to_output(Path(out), files)


def load_report_data(run_dir: str | Path) -> dict[str, Any]:
    """The report data a run saved in ``run_dir/report/report.json``, checked
    (:func:`check_report`); an :class:`srcdob.errors.InputError` naming ``run_dir`` when it
    is missing, too large, not UTF-8 JSON or not report data."""
    path = Path(run_dir) / REPORT_DATA
    if not path.is_file():
        why = "not a file" if path.exists() else "no such file"
        raise InputError(
            "run_dir",
            str(run_dir),
            f"no report data ({path.as_posix()}: {why}); run srcdob run first",
        )
    text = read_text_file(path, "run_dir", REPORT_DATA_LIMIT, "report data")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise InputError("run_dir", path.as_posix(), f"not valid JSON ({err})") from None
    except RecursionError:
        raise InputError("run_dir", path.as_posix(), "not valid JSON (nested too deeply)") from None
    return check_report(data, "run_dir", path.as_posix())


def roundtrip(data: Mapping[str, Any]) -> dict[str, Any]:
    """The data as ``report.json`` holds it (what ``--from`` reads back): printing from this
    makes a fresh build and a rebuild byte-identical."""
    return dict(json.loads(dumps_json(data)))
