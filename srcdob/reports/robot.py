"""The outputs of a robot study (:mod:`srcdob.robot`) across its joints.

* :func:`robot_summary` — ``robot.json``: per joint its resonance, J_L range, the tuned robust
  ω_C and ω_Q, the worst Ms and disk margin, the certificates' verdict and the exit status;
  :func:`robot_markdown` — the same as ``robot.md``;
* :func:`combined_header` — ``gains.h``: every joint's gain table as the single-study writer
  :func:`srcdob.reports.gain_tables.to_c_header` prints it (prefix ``srcdob_joint_<name>``), then
  one ``struct`` per joint gathering that joint's arrays and constants;
* :func:`robot_report_data` — one report: the summary across joints first, then every section
  of each joint's own report (ids prefixed ``<joint>--``, titles ``<joint>: …``).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from srcdob.errors import InputError
from srcdob.reports.escape import c_comment, c_string, md_text
from srcdob.robot import Robot, c_identifier

if TYPE_CHECKING:
    from srcdob.pipeline import CertificateSet, StudyResults

__all__ = [
    "combined_header",
    "joint_prefix",
    "robot_markdown",
    "robot_report_data",
    "robot_summary",
]


def joint_prefix(joint: str) -> str:
    """The C prefix of a joint's arrays in the combined header.

    >>> joint_prefix("left-knee")
    'srcdob_joint_left_knee'
    """
    return f"srcdob_joint_{c_identifier(joint)}"


def _certificates_verdict(certs: CertificateSet | None) -> str | None:
    if certs is None:
        return None
    total = len(certs.certificates)
    proven = sum(1 for _, c in certs.certificates if c.proven)
    if certs.unstable:
        return f"unstable at a sampled J_L ({proven} of {total} proven)"
    if proven == total:
        return f"all {total} proven"
    return f"{proven} of {total} proven"


def _number(value: Any) -> float | None:
    if value is None:
        return None
    x = float(value)
    return x if math.isfinite(x) else None


def robot_summary(robot: Robot, results: Sequence[StudyResults]) -> dict[str, Any]:
    """``robot.json``: one entry per joint (in the file's order) and the worst exit code."""
    from srcdob.plant import antiresonance, resonance

    joints = []
    for (name, study), res in zip(robot.joints, results, strict=True):
        lo, hi = study.range_of("J_L")
        row = res.tuning.table.rows[0] if res.tuning is not None else None
        entry: dict[str, Any] = {
            "name": name,
            "folder": name,
            "exit_code": res.exit_code,
            "resonance_rad_s": resonance(study.plant),
            "resonance_Hz": resonance(study.plant) / (2 * math.pi),
            "antiresonance_rad_s": antiresonance(study.plant),
            "J_L_nominal": study.plant.J_L,
            "J_L_range": [lo, hi],
            "J_L_from_posture": name in robot.postures,
            "controller": res.tuning.spec.controller if res.tuning is not None else None,
            "bins": res.tuning.spec.bins if res.tuning is not None else None,
            "omega_C": row.omega_C if row is not None else None,
            "omega_Q": row.omega_Q if row is not None else None,
            "worst_Ms": row.worst_Ms if row is not None else None,
            "worst_disk_margin": row.worst_disk_margin if row is not None else None,
            "certificates": _certificates_verdict(res.certificates),
            "failures": dict(res.failures),
            "notes": list(robot.notes.get(name, ())),
            "warnings": list(study.warnings),
        }
        if name in robot.postures:
            entry["posture"] = robot.postures[name].as_dict()
        joints.append(entry)
    worst = max((j["exit_code"] for j in joints), default=0)
    return {"robot": robot.name, "exit_code": worst, "joints": joints}


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


_HEAD = (
    "joint",
    "resonance (Hz)",
    "J_L range (kg·m²)",
    "ω_C (rad/s)",
    "ω_Q (rad/s)",
    "worst Ms",
    "worst disk margin",
    "certificates",
    "exit",
)


def _rows(summary: Mapping[str, Any]) -> list[list[str]]:
    rows = []
    for j in summary["joints"]:
        lo, hi = j["J_L_range"]
        where = " (posture)" if j["J_L_from_posture"] else ""
        rows.append(
            [
                j["name"],
                _fmt(j["resonance_Hz"]),
                f"[{lo:g}, {hi:g}]{where}",
                _fmt(j["omega_C"]),
                _fmt(j["omega_Q"]),
                _fmt(j["worst_Ms"]),
                _fmt(j["worst_disk_margin"]),
                _fmt(j["certificates"]),
                str(j["exit_code"]),
            ]
        )
    return rows


def robot_markdown(summary: Mapping[str, Any]) -> str:
    """``robot.md``: the summary as a Markdown table, then each joint's notes and failures
    (every string of the summary as Markdown text, :func:`srcdob.reports.escape.md_text`)."""
    lines = [
        f"# Robot {md_text(str(summary['robot']))}: summary across joints",
        "",
        "Tuned robust design (whole J_L range) of each joint; its files are in the joint's "
        "folder, the C structs of every joint in `gains.h`.",
        "",
        "| " + " | ".join(_HEAD) + " |",
        "|" + "|".join("---" for _ in _HEAD) + "|",
    ]
    lines += ["| " + " | ".join(md_text(c) for c in r) + " |" for r in _rows(summary)]
    lines.append("")
    for j in summary["joints"]:
        remarks = [*j["notes"], *j["warnings"]]
        remarks += [
            f"{stage} failed: {(msg.splitlines() or [''])[0]}"
            for stage, msg in j["failures"].items()
        ]
        if remarks:
            lines.append(f"- {md_text(str(j['name']))}: " + md_text("; ".join(remarks)))
    lines.append("")
    lines.append(f"Exit code: {summary['exit_code']} (the worst of the joints').")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------
# the combined C header

# the declarations to_c_header prints, and the #defines of its constants
_ARRAY = re.compile(
    r"^static const (double|int|char \*const) (\w+)\[(\w+)\](?:\[(\w+)\])? = ", re.MULTILINE
)
_CONSTANTS = (
    ("ROWS", "int", "rows"),
    ("SAMPLE_TIME", "double", "sample_time"),
    ("DELAY_SAMPLES", "int", "delay_samples"),
    ("OBSERVER_MATCHED", "int", "observer_matched"),
)


def _struct(joint: str, header: str) -> str:
    prefix = joint_prefix(joint)
    macro = prefix.upper()
    fields = [("const char *", "joint", c_string(joint))]
    fields += [(ctype, name, f"{macro}_{define}") for define, ctype, name in _CONSTANTS]
    for ctype, ident, _, length in _ARRAY.findall(header):
        member = ident.removeprefix(f"{prefix}_")
        if length:  # [rows][length] coefficients: a pointer to rows of that length
            fields.append((f"const double (*{member})[{length}]", "", ident))
        else:
            pointer = "const char *const *" if ctype.startswith("char") else f"const {ctype} *"
            fields.append((pointer, member, ident))
    decl = [f"struct {prefix}_gains {{"]
    init = [f"static const struct {prefix}_gains {prefix} = {{"]
    for ctype, member, value in fields:
        if member:
            decl.append(f"    {ctype}{'' if ctype.endswith('*') else ' '}{member};")
            init.append(f"    .{member} = {value},")
        else:  # the declarator holds the member's name
            name = re.search(r"\(\*(\w+)\)", ctype)
            assert name is not None
            decl.append(f"    {ctype};")
            init.append(f"    .{name.group(1)} = {value},")
    decl.append("};")
    init.append("};")
    return "\n".join(
        [
            f"/* joint {c_comment(joint)}: the arrays and constants of {prefix}_* above */",
            *decl,
            *init,
        ]
    )


def combined_header(robot: Robot, tables: Sequence[tuple[str, Any]]) -> str:
    """``gains.h`` of a robot: ``tables`` are ``(joint, GainTable)`` pairs of the joints that
    were tuned; each joint's table printed by :func:`srcdob.reports.gain_tables.to_c_header`
    with the prefix :func:`joint_prefix`, then a ``struct`` per joint."""
    from srcdob.reports.gain_tables import to_c_header

    tuned = [name for name, _ in tables]
    missing = [name for name, _ in robot.joints if name not in tuned]
    parts = [
        f"/* Gain tables of srcdob for the robot {c_comment(robot.name)}: one struct per joint.",
        f" * Joints: {c_comment(', '.join(tuned)) if tuned else 'none'}"
        + (f"; not tuned (see robot.md): {c_comment(', '.join(missing))}" if missing else "")
        + ".",
        " * Generated file: regenerate with `srcdob tune` or `srcdob run` rather than editing. */",
        "#ifndef SRCDOB_ROBOT_H",
        "#define SRCDOB_ROBOT_H",
        "",
        f"#define SRCDOB_ROBOT_JOINTS {len(tuned)}",
        "",
    ]
    structs = []
    for name, table in tables:
        header = to_c_header(table, prefix=joint_prefix(name))
        parts.append(header)
        structs.append(_struct(name, header))
    text = "\n".join([*parts, *structs, "", "#endif /* SRCDOB_ROBOT_H */", ""])
    idents = [m[1] for m in _ARRAY.findall(text)] + re.findall(r"^#define (\w+)", text, re.M)
    idents += [joint_prefix(n) for n in tuned] + [f"{joint_prefix(n)}_gains" for n in tuned]
    dupes = sorted({i for i in idents if idents.count(i) > 1})
    if dupes:
        raise InputError("joint", tuned, f"joint names collide as C identifiers ({dupes[0]})")
    return text


# ---------------------------------------------------------------------------------------------
# the robot report


# the sections of a joint's report that do not depend on the joint (the derivation is
# symbolic; its checks and the errata are of the paper): printed once in a robot report
SHARED_SECTIONS = ("derivation", "transfer-functions", "src-plant", "srcdob", "verification",
                   "errata")  # fmt: skip


def _shared_sections(joint_reports: Sequence[tuple[str, Mapping[str, Any]]]) -> list[Any]:
    """The derivation sections, once, when every joint's are the same (else none: each joint
    keeps its own)."""

    def pick(data: Mapping[str, Any]) -> list[Any]:
        return [sec for sec in data["sections"] if sec["id"] in SHARED_SECTIONS]

    first = pick(joint_reports[0][1])
    if not first or any(pick(data) != first for _, data in joint_reports[1:]):
        return []
    return [dict(sec) for sec in first]


def _prefixed(node: Any, prefix: str, keep: set[str] | frozenset[str] = frozenset()) -> Any:
    """A copy of report data with every ``id`` and ``ref`` given ``prefix`` (a ``ref`` to one
    of ``keep`` is left as it is: a section printed once for every joint), the element ids of
    figures' SVG text included (mathematics is left alone)."""
    if isinstance(node, list):
        return [_prefixed(n, prefix, keep) for n in node]
    if isinstance(node, dict):
        out = {}
        for key, value in node.items():
            if key == "ref" and value in keep:
                out[key] = value
            elif key in ("id", "ref") and isinstance(value, str):
                out[key] = prefix + value
            elif key == "svg" and isinstance(value, str):  # its element ids too, consistently
                svg = re.sub(r'\bid="', f'id="{prefix}', value)
                svg = svg.replace('href="#', f'href="#{prefix}')
                out[key] = svg.replace("url(#", f"url(#{prefix}")
            elif key in ("m", "dm"):
                out[key] = value
            else:
                out[key] = _prefixed(value, prefix, keep)
        return out
    return node


def robot_report_data(
    robot: Robot,
    summary: Mapping[str, Any],
    joint_reports: Sequence[tuple[str, Mapping[str, Any]]],
    *,
    robot_text: str,
    source: str,
    command: str,
) -> dict[str, Any]:
    """One report of the robot: a summary section across joints, then each joint's report
    (``joint_reports``: ``(joint, report data)`` of the joints that have one) section by
    section, then the robot file."""
    from srcdob._version import __version__
    from srcdob.reports.report import FORMAT
    from srcdob.reports.report.text import rich

    if not joint_reports:
        raise InputError("out", None, "no joint produced a result: nothing to report")
    first = joint_reports[0][1]
    links = []
    for name, data in joint_reports:
        own = data["sections"]
        if own:
            links.append([{"ref": f"{name}--{own[0]['id']}", "t": name}, f": {data['title']}"])
    caption = [
        "Summary across joints: the tuned robust design of each joint over its whole J_L range "
        "(J_L ranges marked posture follow from the joint's posture table)."
    ]
    table = {
        "type": "table",
        "id": "robot-joints",
        "caption": caption,
        "head": [rich(h) for h in _HEAD],
        "rows": [[[c] for c in r] for r in _rows(summary)],
        "align": "lrlrrrrll",
        "size": "small",
    }
    notes: list[list[Any]] = []
    for j in summary["joints"]:
        remarks = [*j["notes"], *j["warnings"]]
        remarks += [
            f"{stage} failed: {(msg.splitlines() or [''])[0]}"
            for stage, msg in j["failures"].items()
        ]
        if remarks:
            notes.append([{"b": j["name"]}, *rich(": " + "; ".join(remarks))])
    code = summary["exit_code"]
    blocks: list[dict[str, Any]] = [
        {
            "type": "note",
            "level": "ok" if code == 0 else "error",
            "content": [
                f"{len(summary['joints'])} joints; exit code {code} (the worst of the joints')."
            ],
        },
        table,
    ]
    if notes:
        blocks.append({"type": "ul", "items": notes})
    shared = _shared_sections(joint_reports)
    once: list[Any] = (
        [
            "); the derivation, its verification and the errata of the paper do not depend on "
            "the joint and are printed once, in ",
            {"ref": shared[0]["id"], "t": "section {}"},
            ". ",
        ]
        if shared
        else ["). "]
    )
    blocks += [
        {
            "type": "p",
            "content": [
                "Each joint's own report follows, section by section (also written alone as ",
                {"code": "<joint>/report.html"},
                *once,
                "Links in the joints' text point into this document. The C structs of every "
                "joint are in ",
                {"code": "gains.h"},
                "; the summary as data in ",
                {"code": "robot.json"},
                ".",
            ],
        },
        {"type": "ul", "items": links},
    ]
    sections: list[dict[str, Any]] = [
        {"id": "robot-summary", "title": "Summary across joints", "level": 1, "blocks": blocks},
        *shared,
    ]
    shared_ids = {section["id"] for section in shared}
    for name, data in joint_reports:
        own = [sec for sec in data["sections"] if sec["id"] not in shared_ids]
        for section in _prefixed(own, f"{name}--", keep=shared_ids):
            sections.append({**section, "title": f"{name}: {section['title']}"})
    sections.append(
        {
            "id": "robot-file",
            "title": "The robot file",
            "level": 1,
            "blocks": [
                {"type": "p", "content": ["Command: ", {"code": command}]},
                {"type": "p", "content": [f"Robot file: {source}"]},
                {"type": "pre", "text": robot_text},
            ],
        }
    )
    status = "all checks hold" if code == 0 else "see the summary"
    return {
        "format": FORMAT,
        "title": f"Robot report: {robot.name}",
        "subtitle": [
            [
                f"{len(robot.joints)} two-inertia joints, each with SRC + SRCDOB tuned against "
                "PID + DOB"
            ],
            [f"Robot “{robot.name}” · {status} · srcdob {__version__} · {first['date']}"],
        ],
        "date": first["date"],
        "timestamp": first["timestamp"],
        "generator": f"srcdob {__version__}",
        "footer": f"Generated by srcdob {__version__} from the robot “{robot.name}”.",
        "sections": sections,
    }
