"""The last section: package versions, the command, the study file and its SHA-256."""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Mapping
from importlib import metadata
from typing import Any

from srcdob.reports.document import Block
from srcdob.reports.escape import toml_string
from srcdob.reports.report import text as t
from srcdob.reports.report.context import Context


def build_reproducibility(ctx: Context, study_text: str, source: str, command: str) -> None:
    digest = hashlib.sha256(study_text.encode("utf-8")).hexdigest()
    packages = [
        "srcdob",
        "numpy",
        "scipy",
        "sympy",
        "casadi",
        "cvxpy",
        "clarabel",
        "matplotlib",
        "control",
        "typst",
    ]
    rows = [["Python", sys.version.split()[0]]]
    for name in packages:
        try:
            version = metadata.version(name)
        except metadata.PackageNotFoundError:
            version = "not installed"
        rows.append([name, version])
    blocks: list[Block] = [
        t.p("Command: ", {"code": command}),
        t.p(
            "Study: ",
            source,
            "; SHA-256 of the study file's text (UTF-8): ",
            {"code": digest},
            ".",
        ),
        t.table("versions", ["Package versions of the run."], ["package", "version"], rows, "ll"),
        t.p("The study file:"),
        {"type": "pre", "text": study_text},
        t.p(
            "Rebuild this report from the run's files without recomputing: ",
            {"code": "srcdob report --from DIR"},
            " (it reads DIR/report/report.json). Set ",
            {"code": "SOURCE_DATE_EPOCH"},
            " to fix the report's date; the rest of both files is a function of the study.",
        ),
    ]
    ctx.section("reproducibility", "Reproducibility", blocks)


def canonical_toml(study: Any) -> str:
    """The study as TOML, when its file's text is not given."""

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return toml_string(v)
        if isinstance(v, list | tuple):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(v)

    lines = [f"name = {value(study.name)}", "", "[plant]"]
    lines += [f"{k} = {value(v)}" for k, v in study.plant.as_dict().items()]
    lines += ["", "[uncertainty]"]
    lines += [f"{k} = {value(list(v))}" for k, v in study.uncertainty.items()]
    lines += ["", "[implementation]"]
    lines += [
        f"{k} = {value(v)}" for k, v in study.implementation.as_dict().items() if v is not None
    ]
    lines += ["", "[tuning]"]
    lines += [f"{k} = {value(v)}" for k, v in study.tuning.items()]
    if study.source:
        lines += ["", "[source]"]
        for k, v in study.source.items():
            if isinstance(v, Mapping):
                inner = ", ".join(f"{a} = {value(b)}" for a, b in v.items())
                lines.append(f"{k} = {{ {inner} }}")
            else:
                lines.append(f"{k} = {value(v)}")
    return "\n".join(lines) + "\n"
