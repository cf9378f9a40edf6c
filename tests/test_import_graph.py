"""larkit's modules import each other without cycles (issue 13, item 5).

The graph is built from the source with ``ast``: every ``import`` and ``from ... import``
of a larkit module, at the top level or inside a function (a deferred import is still a
dependency), except those under ``if TYPE_CHECKING:`` (annotations only). An import of a
package counts as an import of its ``__init__``; ``from pkg import name`` counts as an
import of ``pkg.name`` when that is a module, else of ``pkg``. Importing ``a.b.c`` runs
``a/b/__init__`` first, so it also counts as an import of each enclosing package below
``larkit`` that does not enclose the importer too (the way ``plotting`` reached ``render``
through ``render._data`` before they became one package, larkit.outputs).
"""

from __future__ import annotations

import ast
from pathlib import Path

import larkit

ROOT = Path(larkit.__file__).parent


def module_names() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = path.relative_to(ROOT.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def imports_of(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The larkit modules that module ``name`` (at ``path``) imports."""
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.orelse:
                    visit(sub)
                continue
            if isinstance(child, ast.Import):
                found.update(a.name for a in child.names if a.name.split(".")[0] == "larkit")
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[: len(base) - (child.level - 1)]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                if target.split(".")[0] != "larkit":
                    continue
                for alias in child.names:
                    sub = f"{target}.{alias.name}"
                    found.add(sub if sub in modules else target)
            visit(child)

    visit(ast.parse(path.read_text(), str(path)))
    own = {name.rsplit(".", k)[0] for k in range(name.count("."))}  # the importer's enclosing packages
    implied = set()
    for m in found:
        parts = m.split(".")
        implied.update(".".join(parts[:k]) for k in range(2, len(parts)))
    implied -= own
    return {m for m in found | implied if m in modules and m != name}


def import_graph() -> dict[str, set[str]]:
    modules = module_names()
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph (as a path that returns to its start), or None."""
    WHITE, GREY, BLACK = 0, 1, 2
    colour = dict.fromkeys(graph, WHITE)
    stack: list[str] = []

    def dfs(u: str) -> list[str] | None:
        colour[u] = GREY
        stack.append(u)
        for v in sorted(graph[u]):
            if colour[v] == GREY:
                return [*stack[stack.index(v) :], v]
            if colour[v] == WHITE and (found := dfs(v)):
                return found
        stack.pop()
        colour[u] = BLACK
        return None

    for u in sorted(graph):
        if colour[u] == WHITE and (found := dfs(u)):
            return found
    return None


def test_find_cycle_finds_a_planted_cycle() -> None:
    """The detector itself: a cycle is found, an acyclic graph passes."""
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_graph_sees_known_edges() -> None:
    """The parser resolves relative, deferred and package imports (edges known to exist)."""
    g = import_graph()
    assert "larkit.kinematics" in g["larkit.rigidity"]  # from .kinematics import ...
    assert "larkit.step.driver" in g["larkit.step"]  # from .driver import next_config
    assert "larkit.step" in g["larkit.locomotion.controller"]  # deferred: from ..step import ...
    assert "larkit.qp" in g["larkit.step.types"]  # implied by from ..qp.schur import ...
    assert "larkit.step" not in g["larkit.step.driver"]  # its own package: not implied


def test_no_import_cycles() -> None:
    """No module reaches itself through imports."""
    cycle = find_cycle(import_graph())
    assert cycle is None, " -> ".join(cycle or [])
