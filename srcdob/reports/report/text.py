"""What the sections are made of: numbers at their precision, the program's prose with its
notation typeset, and the blocks of :mod:`srcdob.reports.document` (paragraphs, notes, tables,
equations, figures)."""

from __future__ import annotations

import datetime as _dt
import math
import os
import re
from collections.abc import Sequence
from typing import Any

from srcdob.reports.document import Block, Inline
from srcdob.reports.maths import Node, break_lines, identifier, subscript
from srcdob.validate import epoch_seconds

TWO_PI = 2 * math.pi
LINE = 40.0  # width of a display line, in em (see maths.width)
RATIO_WARN = 3.0  # neighbouring schedule rows whose ω_C differ by more than this are flagged

# ---------------------------------------------------------------------------------------------
# formatting


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


# how the JSON outputs write non-finite numbers (srcdob.io)
_NON_FINITE = ("inf", "-inf", "nan")


def number(value: Any) -> float:
    """A number of an output file: a float, or one of the strings JSON writes for ±∞ and NaN.

    >>> number("-inf"), number(2)
    (-inf, 2.0)
    """
    return float(value) if not isinstance(value, str) or value in _NON_FINITE else math.nan


def fmt(value: Any, digits: int = 4, *, zeros: bool = False, zero: float = 0.0) -> str:
    """A number for a table: ``digits`` significant figures, powers of ten as ×10ⁿ;
    ``zeros`` keeps trailing zeros (a measured 2.00 is not a limit of 2); magnitudes below
    ``zero`` (the stated fraction of their scale) print as 0.

    >>> fmt(65.4524880896181), fmt(1.7056e-10), fmt(None), fmt(math.inf), fmt(1.99986, 3)
    ('65.45', '1.706×10⁻¹⁰', '–', '∞', '2')
    >>> fmt(1.99986, 3, zeros=True), fmt(8.4e-13, zero=1e-9)
    ('2.00', '0')
    """
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, str) and value not in _NON_FINITE:
        return value
    x = float(value)
    if math.isnan(x):
        return "n/a"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if x == 0 or abs(x) < zero:
        return "0"
    alt = "#" if zeros else ""
    if 1e-3 <= abs(x) < 1e6:
        text = f"{x:{alt}.{digits}g}".rstrip(".")
        if "e" not in text:
            return text.replace("-", "−")
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    if not zeros and "." in mantissa:
        mantissa = mantissa.rstrip("0").rstrip(".")
    power = f"10{str(int(exponent)).translate(_SUPERSCRIPT)}"
    text = power if mantissa in ("1", "-1") else f"{mantissa}×{power}"
    return ("−" + text if mantissa == "-1" else text).replace("-", "−")


def cell(
    value: Any, src: str | None = None, digits: int = 4, unit: str = "", zero: float = 0.0
) -> dict[str, Any]:
    """A table cell showing a number (3 digits: a measured value, trailing zeros kept;
    magnitudes below ``zero`` as 0) and holding it exactly, with the output file and path it
    comes from (``src``)."""
    shown = fmt(value, digits, zeros=digits <= 3, zero=zero)
    cell: dict[str, Any] = {"c": [shown + (unit if shown not in ("–", "n/a") else "")]}
    if isinstance(value, int | float) and not isinstance(value, bool):
        cell["v"] = float(value) if math.isfinite(float(value)) else repr(float(value))
    elif isinstance(value, str) and value in _NON_FINITE:  # ±∞, NaN as the JSON files write them
        cell["v"] = value
    if src is not None:
        cell["src"] = src
    return cell


def m(node: Node) -> dict[str, Node]:
    return {"m": node}


class User(str):
    """A user-provided string (study name, file name, a warning quoting a value): always
    shown as plain text, never read for notation."""

    __slots__ = ()


# X_Y, θ_L^ref, ΔP_XY, d̂_SRC, θ̇_SRC, ω_a² in the program's own prose
_NOTATION = re.compile(
    r"(?:(?<![\w.\-])|(?<=±j)|(?<=[\s(=]n)|(?<=[²³]))"
    r"(Δ?)([A-Za-zα-ωθ])([\u0302\u0307]?)_([A-Za-z0-9]+)"
    r"(?:\^([A-Za-z0-9]+)|([²³]))?(?![\w])"
)
_GREEK_NAMES = {"α", "β", "γ", "δ", "ζ", "θ", "ω", "λ"}


def _notation(match: re.Match[str]) -> Node:
    delta, base, accent, sub, sup, sup_digit = match.groups()
    node: Node = ["i", base]
    if accent:
        node = ["acc", "hat" if accent == "\u0302" else "dot", node]
    sub_node = subscript(sub)
    exponent: Node | None = None
    if sup:
        exponent = ["n", sup] if sup.isdigit() else ["i", sup]
    elif sup_digit:
        exponent = ["n", "23"["²³".index(sup_digit)]]
    tree: Node = (
        ["sub", node, sub_node] if exponent is None else ["subsup", node, sub_node, exponent]
    )
    return ["row", [["i", "Δ"], tree]] if delta else tree


def rich(text: str) -> Inline:
    """The program's prose with its notation typeset: ``J_L`` becomes J with subscript L
    (user strings, :class:`User`, are kept as they are).

    >>> rich("at J_L = 0.3")
    ['at ', {'m': ['sub', ['i', 'J'], ['i', 'L']]}, ' = 0.3']
    """
    if isinstance(text, User):
        return [str(text)]
    out: Inline = []
    pos = 0
    for match in _NOTATION.finditer(text):
        if match.start() > pos:
            out.append(text[pos : match.start()])
        out.append(m(_notation(match)))
        pos = match.end()
    if pos < len(text):
        out.append(text[pos:])
    return out


def inline(runs: Sequence[Any]) -> Inline:
    out: Inline = []
    for run in runs:
        if isinstance(run, str):
            out.extend(rich(run))
        else:
            out.append(run)
    return out


def sym(name: str) -> dict[str, Node]:
    return m(identifier(name))


def p(*runs: Any) -> Block:
    return {"type": "p", "content": inline(runs)}


def note(level: str, *runs: Any) -> Block:
    return {"type": "note", "level": level, "content": inline(runs)}


def ul(items: Sequence[Inline]) -> Block:
    return {"type": "ul", "items": [inline(i) for i in items]}


def cellify(c: Any) -> Any:
    if isinstance(c, dict) and "c" in c:
        return c
    if isinstance(c, str):
        return rich(c)
    return inline(c)


def eq(node: Node, tag: str = "") -> Block:
    return {"type": "eq", "lines": break_lines(node, LINE), "tag": tag}


def table(
    ident: str,
    caption: Inline,
    head: Sequence[Any],
    rows: Sequence[Sequence[Any]],
    align: str,
    *,
    size: str = "",
) -> Block:
    if len(align) != len(head) or any(len(r) != len(head) for r in rows):
        raise ValueError(f"table {ident}: columns do not match")
    return {
        "type": "table",
        "id": ident,
        "caption": inline(caption),
        "head": [cellify(h) for h in head],
        "rows": [[cellify(c) for c in r] for r in rows],
        "align": align,
        "size": size,
    }


def eqn(lhs: str | Node, rhs: Node) -> Node:
    left = identifier(lhs) if isinstance(lhs, str) else lhs
    return ["row", [left, ["o", "="], rhs]]


def hz(omega: float) -> str:
    return fmt(number(omega) / TWO_PI)


def interval(lo: float, hi: float) -> str:
    return f"[{fmt(lo)}, {fmt(hi)}]"


# ---------------------------------------------------------------------------------------------
# designs, named for a reader: the controller and whose gains

CONTROLLER_NAMES = {"src+srcdob": "SRC+SRCDOB", "pid+dob": "PID+DOB", "src": "SRC", "pid": "PID"}
# where the paper gives each hand-picked setting (srcdob.paper keys): section IV (simulations)
# gives ω_C = 50π and ω_Q = 600·2π for SRC+SRCDOB, 30·2π and 25·2π for PID+DOB; the
# conclusion (section VI) ω_C = 50·2π for SRC
PAPER_SECTIONS = {"src+srcdob": "§IV", "src+srcdob (conclusion)": "§VI", "pid+dob": "§IV"}


def design_name(controller: str, whose: str, paper_key: str | None = None) -> str:
    """The name under which the report shows a design: the controller, then whose gains
    (``whose``: ``"tuned"`` by srcdob, ``"paper"``'s hand-picked ones — ``paper_key``, a
    :data:`srcdob.paper.PAPER_SETTINGS` key, says which — or ``"given"`` on the command line).

    >>> design_name("src+srcdob", "tuned"), design_name("pid+dob", "paper")
    ('SRC+SRCDOB, tuned', 'PID+DOB, paper §IV')
    >>> design_name("src+srcdob", "paper", "src+srcdob (conclusion)")
    'SRC+SRCDOB, paper §VI'
    """
    name = CONTROLLER_NAMES.get(controller, controller.upper())
    if whose == "paper":
        return f"{name}, paper {PAPER_SECTIONS.get(paper_key or controller, '')}".rstrip()
    if whose == "given":
        return f"{name}, given gains"
    return f"{name}, {whose}"


def paper_key(label: str) -> str | None:
    """The :data:`srcdob.paper.PAPER_SETTINGS` key of a setting's label (``None``: not one)."""
    from srcdob.paper import PAPER_SETTINGS

    return next((p.key for p in PAPER_SETTINGS if p.label == label), None)


def sec(ident: str) -> dict[str, str]:
    """A link to a section, its number filled in by the printers (``{}``)."""
    return {"ref": ident, "t": "section {}"}


def tab(ident: str) -> dict[str, str]:
    return {"ref": ident, "t": "Table {}"}


def figref(ident: str) -> dict[str, str]:
    return {"ref": ident, "t": "Figure {}"}


_LONG_NUMBER = re.compile(r"(?<![\w.])(\d+\.\d{4,}(?:e[-+]?\d+)?|\d+(?:\.\d+)?e[-+]?\d+)(?![\w.])")


def round_numbers(text: str, digits: int = 4) -> str:
    """Numbers a stage wrote into a message with more digits than a reader needs, at
    ``digits`` significant figures.

    >>> round_numbers("mode at 67.2 Hz (ζ = 0.102) at J_L = 0.0978987, 1.5e-05 s")
    'mode at 67.2 Hz (ζ = 0.102) at J_L = 0.0979, 1.5×10⁻⁵ s'
    """
    return _LONG_NUMBER.sub(lambda m: fmt(float(m[1]), digits), text)


CONSTRAINT_TEXT = {
    "max_Ms": ("peak sensitivity", "Ms", "≤", ""),
    "min_disk_margin": ("disk margin", "α", "≥", ""),
    "min_gain_margin_dB": ("gain margin (both directions)", "GM", "≥", " dB"),
    "min_phase_margin_deg": ("phase margin", "PM", "≥", "°"),
    "min_decay_rate": ("closed-loop decay rate", "σ", "≥", " 1/s"),
    "min_damping": ("closed-loop damping ratio", "ζ", "≥", ""),
}


def true_plant_text(J_L: float, J_Ln: float, rule: str, lo: float, hi: float) -> str:
    """Which plant the single-plant margins and simulations use, and why (the rule of
    :func:`srcdob.pipeline.true_plant_rule`)."""
    value = f"J_L = {fmt(J_L, 6)} kg·m²"
    if rule == "paper":
        return (
            f"the true plant {value} = 2 J_Ln, the paper's (section IV), which lies inside the "
            f"study's range {interval6(lo, hi)} kg·m²"
        )
    if rule == "farthest":
        return (
            f"the true plant {value}, the end of the study's range {interval6(lo, hi)} kg·m² "
            f"farthest from the nominal J_Ln = {fmt(J_Ln, 6)} kg·m² (a factor "
            f"{fmt(J_L / J_Ln, 3)}): the largest load-inertia error the study admits (the "
            f"paper's true plant, 2 J_Ln = {fmt(2 * J_Ln, 6)} kg·m², lies outside the range)"
        )
    if rule == "nominal":
        return f"the nominal plant {value} (the study gives no J_L range)"
    return f"the true plant {value} = {fmt(J_L / J_Ln, 4)} J_Ln, as given on the command line"


def interval6(lo: float, hi: float) -> str:
    """A range of study values, quoted as given (up to 6 significant figures)."""
    return f"[{fmt(lo, 6)}, {fmt(hi, 6)}]"


_TUNER_WORDS = (
    # the design goals' keys ([tuning] goals, limits): hard ones first (they contain soft ones)
    ("max_torque_noise", "torque-noise limit"),
    ("max_peak_torque", "peak-torque limit"),
    ("load_step", "load-side step"),
    ("motor_step", "motor-side step"),
    ("torque_noise", "torque noise"),
    ("peak_torque", "peak torque"),
    ("= inf N·m", "= ∞ N·m (none)"),
    ("omega_C_bounds", "the ω_C search range"),
    ("omega_Q_bounds", "the ω_Q search range"),
    ("omega_C", "ω_C"),
    ("omega_Q", "ω_Q"),
    ("worst_Ms", "worst Ms"),
    ("worst_disk_margin", "worst disk margin"),
    ("worst_gain_margin_dB", "worst gain margin (dB)"),
    ("worst_phase_margin_deg", "worst phase margin (°)"),
    ("worst_decay_rate", "worst decay rate (1/s)"),
    ("worst_damping", "worst damping"),
    ("max_Ms", "Ms limit"),
    ("min_disk_margin", "disk-margin limit"),
    ("min_gain_margin_dB", "gain-margin limit (dB)"),
    ("min_phase_margin_deg", "phase-margin limit (°)"),
    ("min_decay_rate", "decay-rate limit (1/s)"),
    ("min_damping", "damping limit"),
    ("src+srcdob", "SRC+SRCDOB"),
    ("pid+dob", "PID+DOB"),
)


def tuner_text(text: str) -> str:
    """A stage's message (its own words and numbers) in the report's vocabulary: ω for omega,
    settings by their meaning, numbers at 4 significant figures."""
    for word, said in _TUNER_WORDS:
        text = text.replace(word, said)
    return round_numbers(text)


def binding_text(binding: str, where: Any) -> str:
    if binding == "none":
        return "none (interior optimum)"
    name = binding.split(".", maxsplit=1)[0]
    text = CONSTRAINT_TEXT[name][1] + " limit" if name in CONSTRAINT_TEXT else binding
    symbol = {"omega_C_bounds": "ω_C", "omega_Q_bounds": "ω_Q"}.get(name, name)
    if binding.endswith(".lo"):
        text = f"lower end of the {symbol} search range"
    elif binding.endswith(".hi"):
        text = f"upper end of the {symbol} search range"
    if isinstance(where, float) and math.isfinite(where):
        text += f" at J_L = {fmt(where)} kg·m²"
    return text


def report_time() -> _dt.datetime:
    """The report's date: ``SOURCE_DATE_EPOCH`` when set (reproducible builds), else now."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch is not None:
        seconds = epoch_seconds("SOURCE_DATE_EPOCH", epoch)
        return _dt.datetime(1970, 1, 1, tzinfo=_dt.UTC) + _dt.timedelta(seconds=seconds)
    return _dt.datetime.now(tz=_dt.UTC).replace(microsecond=0)


# ---------------------------------------------------------------------------------------------
# figures


def svg(fig: Any, prefix: str) -> str:
    """The figure as SVG text, its element ids prefixed (several figures share one page)."""
    from srcdob.reports.figures import figure_bytes

    svg = compact_svg(figure_bytes(fig, "svg").decode("utf-8"))
    svg = re.sub(r'\bid="([^"]+)"', lambda m: f'id="{prefix}-{m[1]}"', svg)
    svg = re.sub(r'href="#([^"]+)"', lambda m: f'href="#{prefix}-{m[1]}"', svg)
    return re.sub(r"url\(#([^)]+)\)", lambda m: f"url(#{prefix}-{m[1]})", svg)


_PATH_DATA = re.compile(r'\bd="([^"]*)"')
_DIGITS = re.compile(r"(\d+\.\d\d)\d+")


def compact_svg(svg: str) -> str:
    """Matplotlib's SVG without what a reader never sees: comments, the indentation between
    elements, path coordinates beyond 0.01 pt (1/7000 of the figure's width), and the ids of
    groups nothing refers to; a report of several joints stays well under 5 MB."""
    svg = re.sub(r"<!--.*?-->", "", svg, flags=re.S)
    svg = _PATH_DATA.sub(lambda m: 'd="' + " ".join(_DIGITS.sub(r"\1", m[1]).split()) + '"', svg)
    svg = re.sub(r">\s+<", "><", svg)
    used = set(re.findall(r'(?:href="#|url\(#)([^")]+)', svg))
    return re.sub(r'<g id="([^"]+)">', lambda m: m[0] if m[1] in used else "<g>", svg)


_MATHTEXT = (
    (r"\theta", "θ"), (r"\alpha", "α"), (r"\omega", "ω"), (r"\to", "→"), (r"\cdot", "·"),
    (r"\mathrm", ""), ("$", ""), ("{", ""), ("}", ""), ("\\", ""),
)  # fmt: skip


def figure_texts(fig: Any) -> list[str]:
    """Every text a drawn figure shows (titles, axis and tick labels, legends, annotations),
    mathtext as written (``$...$``)."""
    from matplotlib.text import Text

    return [a.get_text() for a in fig.findobj(Text) if a.get_visible() and a.get_text().strip()]


def _spoken(text: str) -> str:
    for code, char in _MATHTEXT:
        text = text.replace(code, char)
    return text


def fig(ident: str, fig: Any, caption: Inline) -> Block:
    """A figure block: the SVG, the caption, and the figure's own texts (``texts``; the HTML
    gives the words among them to screen readers as the SVG's label)."""
    drawn = svg(fig, ident)  # draws the figure: tick labels exist from here on
    texts = figure_texts(fig)
    return {
        "type": "fig",
        "id": ident,
        "svg": drawn,
        "caption": inline(caption),
        "texts": texts,
        "label": "; ".join(
            dict.fromkeys(_spoken(x) for x in texts if not re.fullmatch(r"[\d.,−\-+ ]+", x))
        ),
    }
