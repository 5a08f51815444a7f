"""One escaping function per output format: how a string of the user's (a study or robot name,
a file name, a label read from a gains file, a message quoting a value) reaches a file.

Every writer that prints such a string passes it through the function of its format, never
by hand, so that the text stays text: it cannot end a C comment or a line, add a column to a
Markdown table, start a LaTeX command, add a key to a TOML file, or become markup in HTML or
typst.

* :func:`c_comment` — inside ``/* … */``: printable ASCII only (anything else as ``U+XXXX``),
  no ``*/`` or ``/*``, no backslash (a backslash-newline would splice lines) and no ``??``
  (a trigraph under ``-std=c99``); the text is for reading, not for reading back;
* :func:`c_string` — a C string literal: the UTF-8 bytes, ``"``, ``\\`` and ``?`` (trigraphs)
  and everything outside printable ASCII as three-digit octal escapes (exact);
* :func:`md_text` — a Markdown table cell or inline text (CommonMark / GFM): the characters
  that start markup backslash-escaped, line breaks as spaces;
* :func:`toml_string` — a TOML basic string (``"…"``), which reads back to the same text;
* :func:`latex_text` — LaTeX text mode: the ten special characters and ``<``, ``>``, ``|``
  (which OT1 prints as other glyphs) as commands, line breaks and control characters as
  spaces;
* :func:`html_text` — HTML text and attribute values (:func:`html.escape` with quotes);
* :func:`typst_string` — a typst string literal (``"…"``), which typst shows verbatim.

>>> print(c_comment("knee */ #error x"))
knee * / #error x
>>> print(md_text("a | b `c` *d*"))
a \\| b \\`c\\` \\*d\\*
>>> print(toml_string('say "hi"\\n'))
"say \\"hi\\"\\n"
"""

from __future__ import annotations

import html
import re

__all__ = [
    "c_comment",
    "c_string",
    "html_text",
    "latex_text",
    "md_text",
    "toml_string",
    "typst_string",
]

_LINE_BREAKS = re.compile(r"\r\n|[\n\r\v\f\x85\u2028\u2029]")


def c_comment(text: str) -> str:
    """``text`` made safe inside a C block comment.

    >>> c_comment("θ_L\\\\\\n/*")
    'U+03B8_LU+005CU+000A/ *'
    >>> c_comment("what??/")
    'what? ?/'
    """
    out = []
    for char in text:
        code = ord(char)
        out.append(char if 32 <= code < 127 and char != "\\" else f"U+{code:04X}")
    safe = "".join(out).replace("*/", "* /").replace("/*", "/ *")
    return re.sub(r"\?(?=\?)", "? ", safe)


def c_string(text: str) -> str:
    """A C99 string literal holding the UTF-8 bytes of ``text``.

    >>> print(c_string('a"b\\\\c?é'))
    "a\\"b\\\\c\\077\\303\\251"
    """
    out = []
    for byte in text.encode("utf-8", "surrogatepass"):
        char = chr(byte)
        if char in '"\\':
            out.append("\\" + char)
        elif 32 <= byte < 127 and char != "?":  # "?" could start a trigraph
            out.append(char)
        else:
            out.append(f"\\{byte:03o}")  # at most three digits: never runs into what follows
    return '"' + "".join(out) + '"'


# what starts or ends inline markup, a table cell, a link, raw HTML, an entity, a heading,
# maths (GitHub's $…$) or strikethrough, and the backslash itself; "_" only where it could
# emphasise (an underscore between two letters or digits never does, so J_L stays J_L)
_MD_SPECIAL = re.compile(r"[\\`*{}\[\]<>#|!&$~]|(?<![^\W_])_|_(?![^\W_])")


def md_text(text: str) -> str:
    """``text`` as literal Markdown inline content (a table cell stays one cell).

    >>> print(md_text("<script>|# [x](y)\\nz"))
    \\<script\\>\\|\\# \\[x\\](y) z
    >>> print(md_text("max_Ms at J_L, _not emphasis_"))
    max_Ms at J_L, \\_not emphasis\\_
    """
    one_line = _LINE_BREAKS.sub(" ", text)
    one_line = "".join(c if c.isprintable() or c == " " else " " for c in one_line)
    return _MD_SPECIAL.sub(lambda match: "\\" + match[0], one_line)


_TOML_ESCAPES = {"\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f", "\r": "\\r"}


def toml_string(text: str) -> str:
    """A TOML basic string that :mod:`tomllib` reads back as ``text`` (a lone surrogate,
    which no UTF-8 file can hold, becomes U+FFFD).

    >>> import tomllib
    >>> name = 'x"\\\\\\n\\x7f\\u00e9'
    >>> tomllib.loads(f"name = {toml_string(name)}")["name"] == name
    True
    """
    out = []
    for char in text:
        code = ord(char)
        if char in '"\\':
            out.append("\\" + char)
        elif char in _TOML_ESCAPES:
            out.append(_TOML_ESCAPES[char])
        elif code < 32 or code == 127:
            out.append(f"\\u{code:04X}")
        elif 0xD800 <= code <= 0xDFFF:
            out.append("\ufffd")
        else:
            out.append(char)
    return '"' + "".join(out) + '"'


_TEX_SPECIAL = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
    "<": r"\textless{}",
    ">": r"\textgreater{}",
    "|": r"\textbar{}",
}


def latex_text(text: str) -> str:
    r"""``text`` for LaTeX's text mode: printed as it is, never read as commands.

    >>> print(latex_text(r"50% of $x \input{y}"))
    50\% of \$x \textbackslash{}input\{y\}
    """
    one_line = _LINE_BREAKS.sub(" ", text)
    return "".join(_TEX_SPECIAL.get(c, c) if c.isprintable() or c == " " else " " for c in one_line)


def html_text(text: str) -> str:
    """``text`` for HTML text or a quoted attribute value.

    >>> html_text('<b title="x">&')
    '&lt;b title=&quot;x&quot;&gt;&amp;'
    """
    return html.escape(text, quote=True)


def typst_string(text: str) -> str:
    """A typst string literal: ``\\`` and ``"`` escaped, control characters as escapes.

    >>> print(typst_string('#set page(width: 1pt) "q"'))
    "#set page(width: 1pt) \\"q\\""
    """
    out = []
    for char in text:
        if char == "\\":
            out.append("\\\\")
        elif char == '"':
            out.append('\\"')
        elif char == "\n":
            out.append("\\n")
        elif char == "\t":
            out.append("\\t")
        elif ord(char) < 32 or ord(char) == 127:
            out.append(f"\\u{{{ord(char):x}}}")
        else:
            out.append(char)
    return '"' + "".join(out) + '"'
