"""SVG made safe to inline in a report: an allow-list of the elements and attributes that
matplotlib's SVG backend writes, everything else dropped, and the document written again from
its parsed tree.

The report's figures are SVG text in ``report.json``; ``srcdob report --from DIR`` prints
them into ``report.html`` (inline) and ``report.pdf`` (typst reads them as images). A
``report.json`` is a file like any other: whoever can edit it could put a ``<script>``, an
``onload`` handler, a ``<foreignObject>`` with HTML, or a link to ``javascript:`` or another
site into a figure. :func:`sanitise_svg` keeps only

* the elements of :data:`ELEMENTS` (drawing, grouping, clipping, gradients, text; no script,
  ``foreignObject``, ``a``, animation, ``image`` from elsewhere …), with their subtrees;
* the attributes of :data:`ATTRIBUTES` (geometry and presentation; no ``on*`` handler, no
  ``xml:base``), each value checked: a reference (``href``, ``url(…)``) must point into the
  document (``#id``), an ``<image>`` may hold only an inline PNG or JPEG (``data:``), a
  ``style`` attribute keeps the declarations of :data:`PROPERTIES` whose values are plain;
* the one style sheet matplotlib writes (:data:`MATPLOTLIB_STYLE`), no other;

and drops comments, processing instructions, the prologue and the metadata. The result is
written from the tree (text and attribute values escaped), so that an HTML parser, which
reads inline SVG by other rules than an XML parser, sees exactly the elements the allow-list
passed. It is idempotent (``sanitise_svg(sanitise_svg(s)) == sanitise_svg(s)``): the report
sanitises when it is first built and again when ``--from`` prints it, and the two are
identical byte for byte. A text that is not well-formed XML, or declares entities, is an
:class:`srcdob.errors.InputError` naming ``field``.
"""

from __future__ import annotations

import re
import threading
import xml.etree.ElementTree as ET

from srcdob.errors import InputError

__all__ = ["ATTRIBUTES", "ELEMENTS", "MATPLOTLIB_STYLE", "PROPERTIES", "sanitise_svg"]

SVG = "http://www.w3.org/2000/svg"
XLINK = "http://www.w3.org/1999/xlink"

ELEMENTS = frozenset(
    {
        "svg", "g", "defs", "path", "use", "clipPath", "rect", "circle", "ellipse", "line",
        "polyline", "polygon", "text", "tspan", "linearGradient", "radialGradient", "stop",
        "pattern", "mask", "image", "style", "title", "desc", "symbol",
    }
)  # fmt: skip
ATTRIBUTES = frozenset(
    {
        "id", "class", "d", "x", "y", "x1", "y1", "x2", "y2", "cx", "cy", "r", "rx", "ry",
        "width", "height", "viewBox", "version", "preserveAspectRatio", "points",
        "transform", "style", "clip-path", "clip-rule", "clipPathUnits", "mask", "fill",
        "fill-opacity", "fill-rule", "stroke", "stroke-width", "stroke-linecap",
        "stroke-linejoin", "stroke-miterlimit", "stroke-dasharray", "stroke-dashoffset",
        "stroke-opacity", "opacity", "offset", "stop-color", "stop-opacity",
        "gradientUnits", "gradientTransform", "patternUnits", "patternContentUnits",
        "patternTransform", "maskUnits", "maskContentUnits", "font-family", "font-size",
        "font-style", "font-weight", "text-anchor", "dominant-baseline", "dx", "dy",
        "type", "href", "xml:space",
    }
)  # fmt: skip
PROPERTIES = frozenset(
    {
        "fill", "fill-opacity", "fill-rule", "stroke", "stroke-width", "stroke-linecap",
        "stroke-linejoin", "stroke-miterlimit", "stroke-dasharray", "stroke-dashoffset",
        "stroke-opacity", "opacity", "clip-path", "clip-rule", "mask", "font-family",
        "font-size", "font-style", "font-weight", "text-anchor", "dominant-baseline",
        "stop-color", "stop-opacity", "white-space",
    }
)  # fmt: skip
MATPLOTLIB_STYLE = "*{stroke-linejoin: round; stroke-linecap: butt}"
_TEXT_ONLY = frozenset({"style", "title", "desc"})

_PROLOGUE = re.compile(r"\A\s*(<\?xml[^>]*\?>\s*)?(<!DOCTYPE[^>\[]*>\s*)?")
_LOCAL = re.compile(r"#[A-Za-z_][\w.:-]*")
_URL = re.compile(r"url\(([^)]*)\)")
_PLAIN = re.compile(r"[\w\s#.,%+\-'\"()]*")  # colours, lengths, lists, font names, url(#id)
_FUNCTION = re.compile(r"([A-Za-z][\w-]*)\s*\(")
_FUNCTIONS = frozenset(
    {"url", "translate", "matrix", "scale", "rotate", "skewX", "skewY", "rgb", "rgba", "hsl"}
)
_DATA_IMAGE = re.compile(r"data:image/(png|jpeg);base64,[A-Za-z0-9+/=\s]*")


def _name(tag: str) -> tuple[str | None, str]:
    if tag.startswith("{"):
        namespace, _, local = tag[1:].partition("}")
        return namespace, local
    return None, tag


def _plain(value: str) -> bool:
    """A geometry or presentation value that reaches nothing outside the document: plain
    characters, the functions of transforms and colours, ``url(#id)`` and no other url."""
    if not _PLAIN.fullmatch(value):
        return False
    if any(name not in _FUNCTIONS for name in _FUNCTION.findall(value)):
        return False
    if value.count("(") != len(_FUNCTION.findall(value)):  # a "(" after no function name
        return False
    return all(_LOCAL.fullmatch(ref.strip(" '\"")) for ref in _URL.findall(value))


def _style(value: str) -> str | None:
    kept = []
    for declaration in value.split(";"):
        prop, colon, text = declaration.partition(":")
        prop, text = prop.strip(), text.strip()
        if colon and prop in PROPERTIES and _plain(text):
            kept.append(f"{prop}: {text}")
    return "; ".join(kept) if kept else None


def _attribute(element: str, name: str, value: str) -> str | None:
    """The value kept for attribute ``name`` of ``element``, or ``None`` (dropped)."""
    if name == "href":
        if element == "image":
            return value if _DATA_IMAGE.fullmatch(value) else None
        return value if _LOCAL.fullmatch(value) else None
    if name == "style":
        return _style(value)
    if name in ("id", "class"):
        return value if re.fullmatch(r"[\w.:\- ]*", value) else None
    return value if _plain(value) else None


def _escape(text: str, attribute: bool) -> str:
    text = text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    text = text.replace("\r", "&#13;")
    if attribute:  # a parser normalises literal white space in attributes to spaces
        text = text.replace('"', "&quot;").replace("\n", "&#10;").replace("\t", "&#9;")
    return text


def _write(node: ET.Element, out: list[str], root: bool) -> None:
    local = _name(node.tag)[1]
    attrs = []
    if root:
        attrs += [f'xmlns="{SVG}"', f'xmlns:xlink="{XLINK}"']
    for key, value in node.attrib.items():
        space, attr = _name(key)
        if space == XLINK and attr == "href":
            shown = "xlink:href"
        elif space == "http://www.w3.org/XML/1998/namespace" and attr == "space":
            attr, shown = "xml:space", "xml:space"
        elif space is None:
            shown = attr
        else:
            continue
        if attr not in ATTRIBUTES and shown not in ATTRIBUTES:
            continue
        kept = _attribute(local, "href" if shown == "xlink:href" else attr, value)
        if kept is not None:
            attrs.append(f'{shown}="{_escape(kept, True)}"')
    head = " ".join([local, *attrs])
    children = [c for c in node if _allowed(c)]
    text = node.text or ""
    if local == "style":
        text = MATPLOTLIB_STYLE
    if local in _TEXT_ONLY:  # HTML reads their content as HTML: text, never elements
        children = []
    if not children and not text:
        out.append(f"<{head}/>")
    else:
        out.append(f"<{head}>{_escape(text, False)}")
        for child in children:
            _write(child, out, False)
        out.append(f"</{local}>")
    if not root and node.tail:
        out.append(_escape(node.tail, False))


def _allowed(node: ET.Element) -> bool:
    tag: object = node.tag  # a comment or processing instruction has a function as its tag
    if not isinstance(tag, str):
        return False
    namespace, local = _name(tag)
    if namespace != SVG or local not in ELEMENTS:
        return False
    return local != "style" or (node.text or "").strip() == MATPLOTLIB_STYLE


def sanitise_svg(text: str, field: str = "svg") -> str:
    """``text`` (an SVG document) with only what the allow-lists pass, written afresh.

    >>> sanitise_svg('<svg xmlns="http://www.w3.org/2000/svg" onload="alert(1)">'
    ...              '<script>alert(2)</script><path d="M0 0" style="fill: red; '
    ...              'background: url(http://x/)"/></svg>')
    '<svg xmlns="http://www.w3.org/2000/svg" xmlns:xlink="http://www.w3.org/1999/xlink"><path \
d="M0 0" style="fill: red"/></svg>'
    """
    with _LOCK:
        done = _DONE.get(text)
    if done is not None:
        return done
    out = _sanitise(text, field)
    with _LOCK:
        while len(_DONE) > _KEPT - 2:  # room for the two entries below
            del _DONE[next(iter(_DONE))]  # the oldest first
        _DONE[text] = out
        _DONE[out] = out  # idempotent: sanitising the result gives it back
    return out


# the report sanitises each figure when it is built and again where the HTML and the PDF print
# it: the documents already sanitised (and their results) are kept, the oldest dropped first
_KEPT = 64
_DONE: dict[str, str] = {}
_LOCK = threading.Lock()


def _sanitise(text: str, field: str) -> str:
    body = text[_PROLOGUE.match(text).end() :]  # type: ignore[union-attr]  # \A… always matches
    if "<!DOCTYPE" in body or "<!ENTITY" in body:
        raise InputError(field, "<!DOCTYPE …>", "an SVG figure may not declare a document type")
    try:
        root = ET.fromstring(body)
    except ET.ParseError as err:
        raise InputError(field, body[:40], f"not an SVG document ({err})") from None
    if root.tag != f"{{{SVG}}}svg":
        raise InputError(field, str(root.tag)[:40], "not an SVG document (its root is no <svg>)")
    out: list[str] = []
    _write(root, out, True)
    return "".join(out)
