"""Printing trees: long equations broken into aligned lines, MathML for the HTML report and
typst's math syntax for the PDF."""

from __future__ import annotations

from collections.abc import Sequence

from srcdob.reports.escape import html_text, typst_string
from srcdob.reports.maths.nodes import MINUS, Node, row, width

# ---------------------------------------------------------------------------------------------
# line breaking


def break_lines(node: Node, limit: float) -> list[Node]:
    """A long equation as lines: the first up to and including its first ``=``, the right
    side broken before a ``+`` or ``−`` outside brackets where the width passes ``limit``.
    Lines after the first start with the operator.  A short equation is one line."""
    if width(node) <= limit or node[0] != "row":
        return [node]
    parts = node[1]
    eq = next((k for k, p in enumerate(parts) if p == ["o", "="]), -1)
    head, rest = parts[: eq + 1], parts[eq + 1 :]
    if len(rest) == 1 and rest[0][0] == "row":
        rest = rest[0][1]
    lines: list[list[Node]] = [list(head)]
    used, depth = sum(width(p) for p in head), 0
    for k, part in enumerate(rest):
        if part[0] == "o" and part[1] in "([{":
            depth += 1
        elif part[0] == "o" and part[1] in ")]}":
            depth -= 1
        if (
            depth == 0
            and part[0] == "o"
            and part[1] in ("+", MINUS)
            and used + _next_term(rest, k) > limit
            and lines[-1]
        ):
            lines.append([])
            used = 2.0  # the indent of a continuation line
        lines[-1].append(part)
        used += width(part)
    return [row(line) for line in lines if line]


def _next_term(parts: Sequence[Node], start: int) -> float:
    """The width of the term that starts at ``parts[start]`` (to the next top-level + or −)."""
    total, depth = width(parts[start]), 0
    for part in parts[start + 1 :]:
        if part[0] == "o" and part[1] in "([{":
            depth += 1
        elif part[0] == "o" and part[1] in ")]}":
            depth -= 1
        elif depth == 0 and part[0] == "o" and part[1] in ("+", MINUS):
            break
        total += width(part)
    return total


# ---------------------------------------------------------------------------------------------
# printers


_esc = html_text


def _mathml(node: Node) -> str:
    kind = node[0]
    if kind == "i":
        name = node[1]
        variant = ' mathvariant="normal"' if len(name) == 1 and not name.isalpha() else ""
        return f"<mi{variant}>{_esc(name)}</mi>"
    if kind == "n":
        return f"<mn>{_esc(node[1])}</mn>"
    if kind == "o":
        stretchy = "" if node[1] in "()[]{}|" else ' stretchy="false"'
        return f"<mo{stretchy}>{_esc(node[1])}</mo>"
    if kind == "t":
        return f"<mtext>{_esc(node[1])}</mtext>"
    if kind == "sp":
        return f'<mspace width="{node[1]:g}em"></mspace>'
    if kind == "row":
        return "<mrow>" + "".join(_mathml(n) for n in node[1]) + "</mrow>"
    if kind == "frac":
        return f"<mfrac>{_mathml(node[1])}{_mathml(node[2])}</mfrac>"
    if kind == "sub":
        return f"<msub>{_mathml(node[1])}{_mathml(node[2])}</msub>"
    if kind == "sup":
        return f"<msup>{_mathml(node[1])}{_mathml(node[2])}</msup>"
    if kind == "subsup":
        return f"<msubsup>{_mathml(node[1])}{_mathml(node[2])}{_mathml(node[3])}</msubsup>"
    if kind == "paren":
        return f"<mrow><mo>{_esc(node[1])}</mo>{_mathml(node[3])}<mo>{_esc(node[2])}</mo></mrow>"
    if kind == "acc":
        # spacing marks (U+02D9, U+00A8, U+02C6) as an over-script, not accent="true":
        # Chromium sets an accent flush on its base's box, where the dots touch a θ and a
        # caret floats detached; an over-script sits a gap above the base's ink, centred
        mark = {"dot": "\u02d9", "ddot": "\u00a8", "hat": "\u02c6"}[node[1]]
        return f'<mover>{_mathml(node[2])}<mo stretchy="false">{mark}</mo></mover>'
    raise ValueError(f"unknown node {kind!r}")


def _split_at_equals(line: Node) -> tuple[Node, Node] | None:
    """``(left side, "=" and right side)`` of a row with an ``=``."""
    if line[0] != "row":
        return None
    parts = line[1]
    k = next((i for i, p in enumerate(parts) if p == ["o", "="]), None)
    if k is None or k == 0:
        return None
    return row(parts[:k]), row(parts[k:])


def to_mathml(node: Node, *, display: bool = False, lines: Sequence[Node] | None = None) -> str:
    """MathML (Core) of the tree; ``lines`` (from :func:`break_lines`) as a table aligned at
    the first line's ``=``, later lines indented after it."""
    attrs = ' display="block"' if display else ""
    if lines is not None and len(lines) > 1:
        split = _split_at_equals(lines[0])
        rows = []
        for k, line in enumerate(lines):
            if k == 0 and split is not None:
                left, right = split
                cells = f'<mtd class="lhs">{_mathml(left)}</mtd><mtd>{_mathml(right)}</mtd>'
            else:
                indent = '<mspace width="2em"></mspace>' if k else ""
                first = '<mtd class="lhs"></mtd>' if split is not None else ""
                cells = f"{first}<mtd>{indent}{_mathml(line)}</mtd>"
            rows.append(f"<mtr>{cells}</mtr>")
        body = '<mtable class="lines">' + "".join(rows) + "</mtable>"
        return f"<math{attrs}>{body}</math>"
    return f"<math{attrs}>{_mathml(node)}</math>"


_typst_string = typst_string


_TYPST_OPERATORS = {
    "(": "(",
    ")": ")",
    "[": "[",
    "]": "]",
    "{": "\\{",
    "}": "\\}",
    "/": "\\/",
    "|": "|",
    ",": ",",
    ";": ";",
    ":": ":",
    "=": "=",
    "+": "+",
    MINUS: "-",
    "-": "-",
    "<": "<",
    ">": ">",
    "'": "'",
    "!": "!",
    ".": ".",
}


def _typst(node: Node) -> str:
    kind = node[0]
    if kind == "i":
        name = node[1]
        if len(name) == 1:
            return name if name.isalpha() or name == "∞" else _typst_string(name)
        return _typst_string(name)
    if kind == "n":
        return str(node[1])
    if kind == "o":
        op = str(node[1])
        return _TYPST_OPERATORS.get(op, op)
    if kind == "t":
        return _typst_string(node[1])
    if kind == "sp":
        return {0.17: "thin", 0.33: "med", 1.0: "quad"}.get(node[1], "thin")
    if kind == "row":
        out, previous = "", ""
        for part in (_typst(n) for n in node[1]):
            # a string and a letter touch: typst spaces "SRC" n, not "SRC"n
            touch = (previous.endswith('"') and part.isalpha() and len(part) == 1) or (
                part.startswith('"') and previous.isalpha() and len(previous) == 1
            )
            out += ("" if not out or touch else " ") + part
            previous = part
        return out
    if kind == "frac":
        return f"frac({_typst(node[1])}, {_typst(node[2])})"
    if kind == "sub":
        return f"{_typst_base(node[1])}_({_typst(node[2])})"
    if kind == "sup":
        return f"{_typst_base(node[1])}^({_typst(node[2])})"
    if kind == "subsup":
        return f"{_typst_base(node[1])}_({_typst(node[2])})^({_typst(node[3])})"
    if kind == "paren":
        opening = _TYPST_OPERATORS.get(node[1], node[1])
        closing = _TYPST_OPERATORS.get(node[2], node[2])
        return f"lr({opening} {_typst(node[3])} {closing})"
    if kind == "acc":
        accent = {"dot": "dot", "ddot": "dot.double", "hat": "hat"}[node[1]]
        return f"{accent}({_typst(node[2])})"
    raise ValueError(f"unknown node {kind!r}")


def _typst_base(node: Node) -> str:
    text = _typst(node)
    atomic = node[0] in ("i", "n", "t", "acc", "paren", "sub") or node == ["o", "∑"]
    return text if atomic else f"({text})"


def to_typst(node: Node, *, display: bool = False, lines: Sequence[Node] | None = None) -> str:
    """typst math of the tree (``$ … $`` for display, ``$…$`` inline); ``lines`` aligned at
    the first line's ``=``, later lines indented after it."""
    if lines is not None and len(lines) > 1:
        split = _split_at_equals(lines[0])
        out = []
        for k, line in enumerate(lines):
            if k == 0 and split is not None:
                out.append(f"{_typst(split[0])} & {_typst(split[1])}")
            else:
                out.append(("& quad " if k else "& ") + _typst(line))
        body = " \\\n  ".join(out)
        return f"$ {body} $"
    text = _typst(node)
    return f"$ {text} $" if display else f"${text}$"
