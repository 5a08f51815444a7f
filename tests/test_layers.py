"""The layers stay one-way: symbolic → core → optimise → pipeline → reports → commands.

Every ``srcdob.*`` import of every module (at the top or inside a function) must come from its
own layer or one before it; only the package facade (``srcdob/__init__.py``) re-exports from all.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("symbolic", "core", "optimise", "pipeline", "reports", "commands")


def _layer(module: str) -> str:
    parts = module.split(".")
    if parts[0] != "srcdob" or len(parts) == 1:
        raise ValueError(module)
    head = parts[1]
    if head in ("symbolic", "optimise", "reports", "commands", "pipeline"):
        return head
    return "commands" if head == "cli" else "core"


def _modules() -> list[tuple[str, Path]]:
    out = []
    for path in sorted((ROOT / "srcdob").rglob("*.py")):
        rel = path.relative_to(ROOT / "srcdob")
        out.append(("srcdob." + ".".join(rel.with_suffix("").parts), path))
    return [(name.removesuffix(".__init__"), path) for name, path in out]


def _imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("srcdob.")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.startswith("srcdob."):
                found.add(node.module)
            elif node.module == "srcdob":
                found |= {f"srcdob.{a.name}" for a in node.names}
    return found


MODULES = [(n, p) for n, p in _modules() if n not in ("srcdob", "srcdob._version")]


def test_every_module_is_seen() -> None:
    names = {n for n, _ in MODULES}
    assert {"srcdob.pipeline", "srcdob.symbolic.checks", "srcdob.optimise.tune"} <= names
    assert {"srcdob.reports.report", "srcdob.commands.run", "srcdob.digital"} <= names
    assert len(names) >= 40


@pytest.mark.parametrize(("name", "path"), MODULES, ids=[n for n, _ in MODULES])
def test_imports_go_one_way(name: str, path: Path) -> None:
    own = LAYERS.index(_layer(name))
    later = sorted(m for m in _imports(path) if LAYERS.index(_layer(m)) > own)
    assert not later, f"{name} ({LAYERS[own]}) imports from later layers: {later}"


def _command_graph() -> dict[str, set[str]]:
    names = {n for n, _ in MODULES if n.startswith("srcdob.commands")}
    return {n: _imports(p) & names - {n} for n, p in MODULES if n in names}


def test_a_command_never_imports_another_command() -> None:
    """Each sub-command module (``srcdob.commands.<command>``) imports only the shared ones
    (options, stages, reporting, robots, progress), and those import no command."""
    from srcdob.cli import COMMANDS

    commands = {f"srcdob.commands.{c}" for c in COMMANDS}
    graph = _command_graph()
    assert commands <= set(graph)
    for name, imported in sorted(graph.items()):
        assert not (imported & commands), f"{name} imports the commands {imported & commands}"


def test_no_import_cycle_among_the_commands() -> None:
    graph = _command_graph()
    done: set[str] = set()

    def visit(node: str, path: tuple[str, ...]) -> None:
        assert node not in path, f"import cycle: {' -> '.join((*path, node))}"
        if node in done:
            return
        for nxt in sorted(graph[node]):
            visit(nxt, (*path, node))
        done.add(node)

    for node in sorted(graph):
        visit(node, ())
