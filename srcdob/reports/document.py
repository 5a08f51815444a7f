"""The report as data, and its two printers: one self-contained HTML file, and typst source
for the PDF.

A report is a JSON object (``report.json``): a title block and a list of sections, each a
list of blocks.  Everything it shows is in it, figures as SVG text and equations as trees of
:mod:`srcdob.reports.maths`, so that ``srcdob report --from DIR`` prints the same bytes as the
run that wrote it.  Block types (``{"type": …}``):

* ``p`` (``content``: inline), ``note`` (``level``: ``"warning"``, ``"error"`` or ``"ok"``;
  ``content``), ``ul`` (``items``: list of inline), ``pre`` (``text``),
* ``eq`` (``lines``: list of math trees, ``tag``: the paper's equation number or ``""``),
* ``table`` (``id``, ``caption``: inline, ``head``: list of cells, ``rows``: list of list of
  cells, ``align``: one of ``l``/``r``/``c`` per column, ``size``: ``"small"`` for wide ones),
* ``fig`` (``id``, ``svg``: the figure, ``caption``: inline).

Inline content is a list of runs: a string (plain text), ``{"m": tree}`` (mathematics),
``{"dm": lines}`` (displayed mathematics, a list of trees, e.g. in a table cell), ``{"b":
text}`` (bold), ``{"code": text}`` (monospace), ``{"ref": id, "t": text}`` (a link to a
section, table or figure).  A table cell is inline content, or ``{"c": inline, "v": number,
"src": "file:path"}`` when it shows a number of an output file (``"gains:rows/0/omega_C"``:
``rows[0]["omega_C"]`` of ``gains.json``); the HTML keeps ``v`` exactly in ``data-value`` so
that a reader (or a test) can compare it with the file.

Every string is text: the HTML printer escapes it, the typst printer passes it as a string
literal (``#"…"``), which typst shows verbatim — a study named ``#set page(width: 1pt)`` is
printed, not obeyed.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

from srcdob.reports.escape import html_text, typst_string
from srcdob.reports.maths import to_mathml, to_typst
from srcdob.reports.sanitise import sanitise_svg

__all__ = ["Block", "Inline", "resolve_links", "to_html", "to_typst_source", "typst_string"]

Block = dict[str, Any]
Inline = list[Any]

# ---------------------------------------------------------------------------------------------
# HTML

_CSS = """
:root { --ink: #1d232a; --muted: #5b6570; --rule: #c9d0d6; --accent: #8a1c1c;
  --warn-bg: #fff6e0; --warn: #946200; --err-bg: #fdecec; --err: #a3191f;
  --ok-bg: #eaf6ec; --ok: #1f6b32; }
* { box-sizing: border-box; }
html { font-size: 16px; }
body { margin: 0; color: var(--ink); background: #fff;
  font-family: "Libertinus Serif", "Linux Libertine", Georgia, "DejaVu Serif", serif;
  line-height: 1.45; }
main { max-width: 60rem; margin: 0 auto; padding: 1.5rem 2rem 4rem; }
header.title { border-bottom: 2px solid var(--ink); margin-bottom: 1rem; padding-bottom: .6rem; }
header.title h1 { font-size: 1.9rem; margin: 0 0 .2rem; line-height: 1.2; }
header.title p { margin: .1rem 0; color: var(--muted); }
nav.toc { border: 1px solid var(--rule); padding: .6rem 1.2rem; margin: 1rem 0 2rem;
  background: #fafbfc; }
nav.toc h2 { font-size: 1.05rem; margin: .2rem 0 .3rem; border: 0; }
nav.toc ol { margin: 0; padding-left: 1.4rem; columns: 2; column-gap: 2rem; }
nav.toc li { margin: .1rem 0; break-inside: avoid; }
a { color: var(--accent); text-decoration: none; }
a:hover { text-decoration: underline; }
h2 { font-size: 1.45rem; margin: 2.4rem 0 .6rem; padding-bottom: .2rem;
  border-bottom: 1px solid var(--rule); }
h3 { font-size: 1.15rem; margin: 1.6rem 0 .4rem; }
h2 .num, h3 .num { color: var(--muted); margin-right: .5rem; }
p { margin: .5rem 0; }
ul { margin: .4rem 0; padding-left: 1.4rem; }
code, pre { font-family: "DejaVu Sans Mono", Menlo, Consolas, monospace; font-size: .85rem; }
pre { background: #f5f6f8; border: 1px solid var(--rule); padding: .6rem .8rem;
  overflow-x: auto; white-space: pre-wrap; word-break: break-word; }
.note { border-left: 4px solid; padding: .5rem .8rem; margin: .7rem 0; }
.note.warning { background: var(--warn-bg); border-color: var(--warn); }
.note.error { background: var(--err-bg); border-color: var(--err); }
.note.ok { background: var(--ok-bg); border-color: var(--ok); }
.note .label { font-weight: bold; margin-right: .4rem; }
.table-wrap { overflow-x: auto; margin: .8rem 0 1.2rem; }
table { border-collapse: collapse; font-size: .9rem; margin: 0 auto; }
table.small { font-size: .8rem; }
caption { caption-side: top; text-align: left; font-size: .9rem; color: var(--muted);
  padding-bottom: .3rem; }
caption .label, figcaption .label { color: var(--ink); font-weight: bold; }
thead th { border-top: 1.5px solid var(--ink); border-bottom: 1px solid var(--ink);
  font-weight: 600; vertical-align: bottom; }
tbody tr:last-child td { border-bottom: 1.5px solid var(--ink); }
th, td { padding: .22rem .55rem; }
td.r, th.r { text-align: right; font-variant-numeric: tabular-nums; }
td.l, th.l { text-align: left; }
td.c, th.c { text-align: center; }
tbody tr:nth-child(even) td { background: #f7f8fa; }
.eq { display: flex; align-items: center; gap: 1rem; margin: .6rem 0; overflow-x: auto; }
.eq math { flex: 1; }
.eq .tag { color: var(--muted); white-space: nowrap; }
math[display="block"] { margin: .2rem 0; }
mtable.lines mtd { text-align: left; padding: .1rem 0; }
mtable.lines mtd.lhs { text-align: right; }
figure { margin: 1.2rem 0; text-align: center; break-inside: avoid; }
figure svg { width: 100%; max-width: 46rem; height: auto; }
figure svg * { stroke-linejoin: round; stroke-linecap: butt; }
figcaption { text-align: left; font-size: .9rem; color: var(--muted); max-width: 46rem;
  margin: .3rem auto 0; }
footer { margin-top: 3rem; color: var(--muted); font-size: .85rem;
  border-top: 1px solid var(--rule); padding-top: .5rem; }
@media (max-width: 44rem) { main { padding: 1rem; } nav.toc ol { columns: 1; } }
@media print {
  @page { size: A4; margin: 18mm 16mm; }
  html { font-size: 10.5pt; }
  main { max-width: none; padding: 0; }
  nav.toc { break-after: page; }
  h2 { break-before: page; }
  h2, h3 { break-after: avoid; }
  table, figure, .eq, .note { break-inside: avoid; }
  a { color: var(--ink); }
  tbody tr:nth-child(even) td { background: none; }
}
"""

_SVG_STYLE = re.compile(r"<style>[^<]*</style>\s*")


_e = html_text


def _inline_html(content: Inline) -> str:
    out = []
    for run in content:
        if isinstance(run, str):
            out.append(_e(run))
        elif "m" in run:
            out.append(to_mathml(run["m"]))
        elif "dm" in run:
            out.append(to_mathml(run["dm"][0], display=True, lines=run["dm"]))
        elif "b" in run:
            out.append(f"<strong>{_e(run['b'])}</strong>")
        elif "code" in run:
            out.append(f"<code>{_e(run['code'])}</code>")
        elif "ref" in run:
            out.append(f'<a href="#{_e(run["ref"])}">{_e(run["t"])}</a>')
        else:
            raise ValueError(f"unknown inline run {sorted(run)}")
    return "".join(out)


def _cell_html(cell: Any, tag: str, align: str) -> str:
    if isinstance(cell, dict) and "c" in cell:
        attrs = f' class="{align}"'
        if "v" in cell:
            value = cell["v"]
            attrs += f' data-value="{_e(value if isinstance(value, str) else repr(value))}"'
        if "src" in cell:
            attrs += f' data-src="{_e(cell["src"])}"'
        return f"<{tag}{attrs}>{_inline_html(cell['c'])}</{tag}>"
    return f'<{tag} class="{align}">{_inline_html(cell)}</{tag}>'


def _table_html(block: Block, number: int) -> str:
    align = block["align"]
    size = ' class="small"' if block.get("size") == "small" else ""
    head = "".join(_cell_html(c, "th", align[k]) for k, c in enumerate(block["head"]))
    body = "".join(
        "<tr>" + "".join(_cell_html(c, "td", align[k]) for k, c in enumerate(row)) + "</tr>"
        for row in block["rows"]
    )
    caption = (
        f'<caption><span class="label">Table {number}.</span> '
        f"{_inline_html(block['caption'])}</caption>"
    )
    return (
        f'<div class="table-wrap"><table id="{_e(block["id"])}"{size}>{caption}'
        f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>"
    )


def _svg_inline(svg: str) -> str:
    """A figure inline: sanitised (:func:`srcdob.reports.sanitise.sanitise_svg`), without the
    style sheet (the page's CSS gives the same line joins)."""
    return _SVG_STYLE.sub("", sanitise_svg(svg)).strip()


def _block_html(block: Block, counters: dict[str, int]) -> str:
    kind = block["type"]
    if kind == "p":
        return f"<p>{_inline_html(block['content'])}</p>"
    if kind == "note":
        label = {"warning": "Warning.", "error": "Attention.", "ok": "Verified."}[block["level"]]
        return (
            f'<div class="note {block["level"]}"><span class="label">{label}</span>'
            f"{_inline_html(block['content'])}</div>"
        )
    if kind == "ul":
        items = "".join(f"<li>{_inline_html(item)}</li>" for item in block["items"])
        return f"<ul>{items}</ul>"
    if kind == "pre":
        return f"<pre>{_e(block['text'])}</pre>"
    if kind == "eq":
        lines = block["lines"]
        math = to_mathml(lines[0], display=True, lines=lines)
        tag = f'<span class="tag">{_e(block["tag"])}</span>' if block["tag"] else ""
        return f'<div class="eq">{math}{tag}</div>'
    if kind == "table":
        counters["table"] += 1
        return _table_html(block, counters["table"])
    if kind == "fig":
        counters["figure"] += 1
        svg = _svg_inline(block["svg"])
        if block.get("label") and svg.startswith("<svg "):
            svg = f'<svg role="img" aria-label="{_e(block["label"])}" ' + svg[5:]
        return (
            f'<figure id="{_e(block["id"])}">{svg}'
            f'<figcaption><span class="label">Figure {counters["figure"]}.</span> '
            f"{_inline_html(block['caption'])}</figcaption></figure>"
        )
    raise ValueError(f"unknown block type {kind!r}")


def _numbers(sections: Sequence[Mapping[str, Any]]) -> list[str]:
    top, sub, out = 0, 0, []
    for section in sections:
        if section["level"] == 1:
            top, sub = top + 1, 0
            out.append(f"{top}")
        else:
            sub += 1
            out.append(f"{top}.{sub}")
    return out


def _labels(report: Mapping[str, Any]) -> dict[str, str]:
    """The number of every section, table and figure by id, as both printers number them."""
    labels = dict(
        zip(
            (section["id"] for section in report["sections"]),
            _numbers(report["sections"]),
            strict=True,
        )
    )
    counters = {"table": 0, "fig": 0}
    for section in report["sections"]:
        for block in section["blocks"]:
            if block["type"] in counters:
                counters[block["type"]] += 1
                labels[block["id"]] = str(counters[block["type"]])
    return labels


def _resolved(node: Any, labels: Mapping[str, str]) -> Any:
    if isinstance(node, list):
        return [_resolved(n, labels) for n in node]
    if isinstance(node, dict):
        if "ref" in node and "t" in node and isinstance(node["t"], str):
            if node["ref"] not in labels:
                raise ValueError(f"a link to {node['ref']!r}, which the report does not hold")
            return {**node, "t": node["t"].replace("{}", labels[node["ref"]])}
        return {k: v if k in ("svg", "m", "dm") else _resolved(v, labels) for k, v in node.items()}
    return node


def resolve_links(report: Mapping[str, Any]) -> dict[str, Any]:
    """The report with ``{}`` in the text of each link (``{"ref": id, "t": "section {}"}``)
    replaced by the number of its target, so that links say "section 9" or "Table 3" in the
    document they are in (a robot report numbers a joint's sections differently from the
    joint's own report). A link to an id the report does not hold is an error."""
    labels = _labels(report)
    return {**report, "sections": _resolved(report["sections"], labels)}


def to_html(report: Mapping[str, Any]) -> str:
    """One self-contained HTML5 file: inline CSS, SVG and MathML; no script, no external
    resource of any kind."""
    report = resolve_links(report)
    title = report["title"]
    numbers = _numbers(report["sections"])
    toc = []
    for section in report["sections"]:
        if section["level"] == 1:
            toc.append(f'<li><a href="#{_e(section["id"])}">{_e(section["title"])}</a></li>')
    counters = {"table": 0, "figure": 0}
    body = []
    for section, number in zip(report["sections"], numbers, strict=True):
        tag = "h2" if section["level"] == 1 else "h3"
        body.append(
            f'<section id="{_e(section["id"])}"><{tag}><span class="num">{number}</span>'
            f"{_e(section['title'])}</{tag}>"
        )
        body.extend(_block_html(b, counters) for b in section["blocks"])
        body.append("</section>")
    subtitle = "".join(f"<p>{_inline_html(line)}</p>" for line in report["subtitle"])
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f'<meta name="generator" content="{_e(report["generator"])}">\n'
        f"<title>{_e(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n<main>\n"
        f'<header class="title"><h1>{_e(title)}</h1>{subtitle}</header>\n'
        f'<nav class="toc" aria-label="Contents"><h2>Contents</h2><ol>{"".join(toc)}</ol></nav>\n'
        + "\n".join(body)
        + f"\n<footer>{_e(report['footer'])}</footer>\n</main>\n</body>\n</html>\n"
    )


# ---------------------------------------------------------------------------------------------
# typst

_TYPST_PREAMBLE = """#set page(paper: "a4", margin: (x: 2cm, top: 2.2cm, bottom: 2.4cm),
  numbering: "1 / 1",
  header: context { if counter(page).get().first() > 1 [
    #set text(size: 8pt, fill: luma(90)); #report-title #h(1fr) #report-date
    #v(-4pt) #line(length: 100%, stroke: 0.4pt + luma(150)) ] })
#set text(font: "Libertinus Serif", size: 10pt, lang: "en")
#show math.equation: set text(font: "New Computer Modern Math")
#show raw: set text(font: "DejaVu Sans Mono", size: 7.5pt)
#set par(justify: true, leading: 0.6em, spacing: 0.9em)
#set heading(numbering: "1.1")
#show heading.where(level: 1): it => { pagebreak(weak: true); v(0.4em); it; v(0.3em) }
#show heading: set block(above: 1.3em, below: 0.7em)
#show figure.where(kind: table): set block(breakable: true)
#show figure.where(kind: table): set figure.caption(position: top)
#show figure.caption: set text(size: 9pt)
#show figure.caption: set align(left)
#set table(stroke: none, inset: (x: 4pt, y: 2.6pt))
#show table: set par(justify: false)
#show table.cell.where(y: 0): set text(weight: "semibold")
#show link: set text(fill: rgb("#8a1c1c"))
#let note(fill, stroke, label, body) = block(width: 100%, fill: fill,
  stroke: (left: 2.5pt + stroke), inset: (x: 8pt, y: 6pt), radius: 0pt,
  [#text(weight: "bold")[#label] #body])
"""


def _t(text: str) -> str:
    """Text in markup: a string literal, shown verbatim (never markup or code)."""
    return f"#{typst_string(text)}" if text else ""


def _inline_typst(content: Inline) -> str:
    out = []
    for run in content:
        if isinstance(run, str):
            out.append(_t(run.replace("\n", " ")))
        elif "m" in run:
            out.append(to_typst(run["m"]))
        elif "dm" in run:
            out.append(to_typst(run["dm"][0], display=True, lines=run["dm"]))
        elif "b" in run:
            out.append(f"#strong({typst_string(run['b'])})")
        elif "code" in run:
            out.append(f"#raw({typst_string(run['code'])})")
        elif "ref" in run:
            out.append(f"#link(<{run['ref']}>)[{_t(run['t'])}]")
        else:
            raise ValueError(f"unknown inline run {sorted(run)}")
    return "".join(out)


def _cell_typst(cell: Any) -> str:
    content = cell["c"] if isinstance(cell, dict) and "c" in cell else cell
    return f"[{_inline_typst(content)}]"


_ALIGN = {"l": "left", "r": "right", "c": "center"}


def _text_length(cell: Any) -> int:
    content = cell["c"] if isinstance(cell, dict) and "c" in cell else cell
    if isinstance(content, str):
        return len(content)
    total = 0
    for run in content if isinstance(content, list) else []:
        if isinstance(run, str):
            total += len(run)
        elif isinstance(run, dict):
            total += len(str(run.get("b", run.get("code", run.get("t", ""))))) + (
                4 if "m" in run else 0
            )
    return total


# a table whose columns together hold more characters than this in a row is set to the page
# width, its longest column (prose) wrapping
_WIDE = 95
# tables with more rows than this may break across pages (their header repeats); shorter
# ones (every table of a single study's report: the errata have 27 rows) stay whole, with
# their caption: typst would otherwise leave a caption alone at a page's foot
_LONG_TABLE = 30


def _columns_typst(block: Block) -> str:
    """typst column widths: ``auto`` each, or, for a table too wide for the page, ``1fr`` for
    every column with long text (prose, long heads: they wrap, sharing the page's width) and
    ``auto`` for the short ones (numbers)."""
    rows = [block["head"], *block["rows"]]
    widths = [max(_text_length(row[k]) for row in rows) for k in range(len(block["head"]))]
    if sum(widths) <= _WIDE:
        return str(len(widths))
    longest = max(widths)
    long = [w > 12 or w == longest for w in widths]
    return "(" + ", ".join("1fr" if wrap else "auto" for wrap in long) + ")"


def _table_typst(block: Block) -> str:
    cols = _columns_typst(block)
    align = ", ".join(f"{_ALIGN[a]} + horizon" for a in block["align"])
    rows = [
        "table.hline(stroke: 0.9pt)",
        "table.header(" + ", ".join(_cell_typst(c) for c in block["head"]) + ")",
        "table.hline(stroke: 0.5pt)",
    ]
    for row in block["rows"]:
        rows.append(", ".join(_cell_typst(c) for c in row))
    rows.append("table.hline(stroke: 0.9pt)")
    size = "7.5pt" if block.get("size") == "small" else "9pt"
    body = ",\n    ".join(rows)
    table = (
        f"#figure(kind: table, caption: [{_inline_typst(block['caption'])}],\n"
        f"  text(size: {size})[#table(columns: {cols}, align: ({align},),\n    {body})]"
        f") <{block['id']}>"
    )
    if len(block["rows"]) > _LONG_TABLE:
        return table
    # a short table stays whole, its caption with it
    return f"#block(breakable: false, width: 100%)[{table}]"


def _block_typst(block: Block, figures: dict[str, str]) -> str:
    kind = block["type"]
    if kind == "p":
        return _inline_typst(block["content"])
    if kind == "note":
        fill, stroke, label = {
            "warning": ('rgb("#fff6e0")', 'rgb("#946200")', "Warning."),
            "error": ('rgb("#fdecec")', 'rgb("#a3191f")', "Attention."),
            "ok": ('rgb("#eaf6ec")', 'rgb("#1f6b32")', "Verified."),
        }[block["level"]]
        return f"#note({fill}, {stroke}, [{label}], [{_inline_typst(block['content'])}])"
    if kind == "ul":
        return "\n".join(f"- {_inline_typst(item)}" for item in block["items"])
    if kind == "pre":
        text = typst_string(block["text"])
        return f"#block(width: 100%, fill: luma(246), inset: 6pt, raw(block: true, {text}))"
    if kind == "eq":
        math = to_typst(block["lines"][0], display=True, lines=block["lines"])
        if block["tag"]:
            return (
                "#grid(columns: (1fr, auto), align: (center + horizon, right + horizon), "
                f"[{math}], [{_t(block['tag'])}])"
            )
        return math
    if kind == "table":
        return _table_typst(block)
    if kind == "fig":
        name = f"{block['id']}.svg"
        figures[name] = sanitise_svg(block["svg"])
        caption = _inline_typst(block["caption"])
        # in the flow, beside its text (a float may land above its own heading), and at most
        # 10.5 cm tall, so that two share a page and a figure that does not fit leaves little
        return (
            f'#figure(image("{name}", width: {_figure_width(block["svg"])}), '
            f"caption: [{caption}]) <{block['id']}>"
        )
    raise ValueError(f"unknown block type {kind!r}")


_FIGURE_HEIGHT_CM = 10.5
_TEXT_WIDTH_CM = 17.0


def _figure_width(svg: str) -> str:
    """The width of a figure in the PDF: 86 % of the text width, less for a tall figure so
    that it is at most :data:`_FIGURE_HEIGHT_CM` high."""
    match = re.search(r'<svg[^>]*\bwidth="([\d.]+)pt"[^>]*\bheight="([\d.]+)pt"', svg)
    if match is None:
        return "86%"
    aspect = float(match[2]) / float(match[1])
    width = min(0.86 * _TEXT_WIDTH_CM, _FIGURE_HEIGHT_CM / aspect)
    return f"{width:.2f}cm"


def to_typst_source(report: Mapping[str, Any], date: Sequence[int]) -> tuple[str, dict[str, str]]:
    """The typst source of the PDF and the figure files it reads (name → SVG text).
    ``date``: year, month, day, hour, minute, second (UTC) of the document."""
    report = resolve_links(report)
    figures: dict[str, str] = {}
    y, mo, d, h, mi, s = date
    lines = [
        f'#set document(title: {typst_string(report["title"])}, author: "srcdob", '
        f"date: datetime(year: {y}, month: {mo}, day: {d}, hour: {h}, minute: {mi}, "
        f"second: {s}))",
        f"#let report-title = {typst_string(report['title'])}",
        f"#let report-date = {typst_string(report['date'])}",
        _TYPST_PREAMBLE,
        "#align(left)[",
        f'  #text(size: 20pt, weight: "bold")[{_t(report["title"])}]',
        "  #v(2pt)",
        *(f"  #text(fill: luma(70))[{_inline_typst(line)}] \\" for line in report["subtitle"]),
        "]",
        "#line(length: 100%, stroke: 1pt)",
        "#v(0.6em)",
        '#text(size: 14pt, weight: "bold")[Contents]',  # not a heading: no page break
        "#outline(title: none, indent: auto, depth: 2)",
        "",
    ]
    for section in report["sections"]:
        marks = "=" if section["level"] == 1 else "=="
        lines.append(f"{marks} {_t(section['title'])} <{section['id']}>")
        lines.append("")
        for block in section["blocks"]:
            lines.append(_block_typst(block, figures))
            lines.append("")
    lines.append(f"#v(1em) #text(size: 8pt, fill: luma(90))[{_t(report['footer'])}]")
    return "\n".join(lines) + "\n", figures
