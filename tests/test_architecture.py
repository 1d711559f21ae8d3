"""The architecture, checked from the source with `ast` (nothing is imported):

- no import circle between modules of swarm/ (imports at module level, inside functions and under
  `if TYPE_CHECKING:` all count: a circle the type checker needs is a circle of the design);
- no import from a higher layer: core < scenario < results < sim, runtime < io < bench < cli, with
  agents/ (the entry points) on top; sim and runtime never import each other; swarm/ never imports
  agents/;
- inside the runtime: bus imports nothing else of swarm.runtime; protocol only bus and clock; node
  never imports supervisor, recording or launch; supervisor never imports node; recording never a
  node; the dashboard (swarm.io) never a node or the supervisor;
- no class over 250 lines, no module over 350 lines unless its docstring says why it is one thing
  (it contains "one thing:").

Run `python -m pytest tests/test_architecture.py` (or `python tests/test_architecture.py` for the
report alone).
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("swarm", "agents")
MAX_CLASS_LINES = 250
MAX_MODULE_LINES = 350
ONE_THING = "one thing:"

#: Layer of each top part of swarm (the longest matching prefix wins); a module may import its own
#: layer and those below. Layers of equal rank (sim, runtime) never import each other.
LAYERS: dict[str, tuple[int, str]] = {
    "swarm.exceptions": (0, "core"),
    "swarm.core": (0, "core"),
    "swarm.scenario": (1, "scenario"),
    "swarm.results": (2, "results"),
    "swarm.sim": (3, "sim"),
    "swarm.runtime": (3, "runtime"),
    "swarm.io": (4, "io"),
    "swarm.bench": (5, "bench"),
    "swarm.settings": (6, "cli"),
    "swarm.setting_types": (6, "cli"),
    "swarm.cli": (6, "cli"),
    "swarm": (6, "cli"),  # the package itself and swarm.__main__-like leftovers
    "agents": (7, "agents"),
}

#: (importer prefix, imported prefix) pairs that are forbidden whatever the layers say.
FORBIDDEN: tuple[tuple[str, str, str], ...] = (
    ("swarm", "agents", "swarm/ never imports agents/ (the library never depends on its entry points)"),
    ("swarm.runtime.bus", "swarm.runtime.", "bus imports nothing else of swarm.runtime"),
    ("swarm.runtime.node", "swarm.runtime.supervisor", "node never imports the supervisor"),
    ("swarm.runtime.node", "swarm.runtime.recording", "node never imports recording"),
    ("swarm.runtime.node", "swarm.runtime.launch", "node never imports launch"),
    ("swarm.runtime.supervisor", "swarm.runtime.node", "supervisor never imports node"),
    ("swarm.runtime.recording", "swarm.runtime.node", "recording never imports a node"),
    ("swarm.runtime.protocol", "swarm.runtime.node", "protocol imports only bus and clock of the runtime"),
    ("swarm.runtime.protocol", "swarm.runtime.supervisor", "protocol imports only bus and clock of the runtime"),
    ("swarm.runtime.protocol", "swarm.runtime.recording", "protocol imports only bus and clock of the runtime"),
    ("swarm.runtime.protocol", "swarm.runtime.launch", "protocol imports only bus and clock of the runtime"),
    ("swarm.io", "swarm.runtime.node", "the dashboard and io import the protocol, never a node"),
    ("swarm.io", "swarm.runtime.supervisor", "the dashboard and io never import the supervisor"),
)
#: What bus may import of swarm.runtime all the same: itself.
BUS_OWN = "swarm.runtime.bus"


@dataclass(frozen=True)
class Import:
    """One import statement's edge: importer -> imported module, at a line."""

    importer: str
    imported: str
    line: int


@dataclass
class Module:
    name: str
    path: Path
    tree: ast.Module
    lines: int
    imports: list[Import] = field(default_factory=list)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@cache
def modules() -> dict[str, Module]:
    """Every module of swarm/ and agents/, parsed, with its imports resolved to modules."""
    out: dict[str, Module] = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            text = path.read_text()
            out[_module_name(path)] = Module(_module_name(path), path, ast.parse(text), len(text.splitlines()))
    for module in out.values():
        module.imports = list(_imports(module, out))
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _statements(node: ast.AST, type_checking: bool = False) -> Iterator[ast.AST]:
    """Every node below `node`, except the bodies of `if TYPE_CHECKING:` (their else branch counts)
    unless `type_checking`."""
    for child in ast.iter_child_nodes(node):
        if not type_checking and isinstance(child, ast.If) and _is_type_checking(child.test):
            for other in child.orelse:
                yield other
                yield from _statements(other)
            continue
        yield child
        yield from _statements(child, type_checking)


def _imports(module: Module, known: dict[str, Module], type_checking: bool = False) -> Iterator[Import]:
    package = module.name if module.path.name == "__init__.py" else module.name.rpartition(".")[0]
    for node in _statements(module.tree, type_checking):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in PACKAGES:
                    yield Import(module.name, _nearest(alias.name, known), node.lineno)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            if base.split(".")[0] not in PACKAGES:
                continue
            for alias in node.names:
                full = f"{base}.{alias.name}"
                yield Import(module.name, full if full in known else _nearest(base, known), node.lineno)


def _nearest(name: str, known: dict[str, Module]) -> str:
    """The module a dotted name lands in (a name inside a module is that module)."""
    while name not in known and "." in name:
        name = name.rpartition(".")[0]
    return name


def _within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def layer(name: str) -> tuple[int, str]:
    best = max((p for p in LAYERS if _within(name, p)), key=len)
    return LAYERS[best]


@cache
def _circle_imports(name: str) -> list[Import]:
    """A module's imports as circle detection counts them: those under `if TYPE_CHECKING:` too."""
    return list(_imports(modules()[name], modules(), type_checking=True))


def _edges() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {name: set() for name in modules()}
    for module in modules().values():
        for imp in _circle_imports(module.name):
            if imp.imported in graph and imp.imported != module.name:
                graph[module.name].add(imp.imported)
    return graph


def import_circles() -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each as a sorted list."""
    graph = {name: edges for name, edges in _edges().items() if name.startswith("swarm")}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []

    def visit(v: str) -> None:  # recursion depth is bounded by the number of modules (~200)
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(circles)


def _circle_edges(circle: list[str]) -> list[str]:
    members = set(circle)
    return [
        f"    {imp.importer} -> {imp.imported} (line {imp.line})"
        for name in circle
        for imp in _circle_imports(name)
        if imp.imported in members and imp.imported != name
    ]


def layer_violations() -> list[str]:
    out = []
    for module in modules().values():
        rank, name = layer(module.name)
        for imp in module.imports:
            if imp.imported == module.name:
                continue
            other_rank, other = layer(imp.imported)
            rel = f"{module.path.relative_to(ROOT)}:{imp.line}: {module.name} imports {imp.imported}"
            if other_rank > rank or (other_rank == rank and other != name):
                out.append(f"{rel}: {name} may not import {other}")
            for importer, imported, why in FORBIDDEN:
                if (
                    _within(module.name, importer)
                    and (imp.imported.startswith(imported) or _within(imp.imported, imported))
                    and not (importer == BUS_OWN and _within(imp.imported, BUS_OWN))
                ):
                    out.append(f"{rel}: {why}")
    return sorted(set(out))


def long_classes() -> list[str]:
    out = []
    for module in modules().values():
        for node in ast.walk(module.tree):
            if isinstance(node, ast.ClassDef) and node.end_lineno is not None:
                length = node.end_lineno - node.lineno + 1
                if length > MAX_CLASS_LINES:
                    out.append(f"{module.path.relative_to(ROOT)}:{node.lineno}: class {node.name} has {length} lines")
    return sorted(out)


def long_modules() -> list[str]:
    out = []
    for module in modules().values():
        doc = ast.get_docstring(module.tree) or ""
        if module.lines > MAX_MODULE_LINES and ONE_THING not in " ".join(doc.split()):
            out.append(
                f"{module.path.relative_to(ROOT)}: {module.lines} lines and no docstring sentence with {ONE_THING!r}"
            )
    return sorted(out)


def _report(title: str, lines: list[str], count: int | None = None) -> str:
    return f"{title} ({len(lines) if count is None else count}):\n" + "\n".join(lines)


def circles_report() -> str:
    circles = import_circles()
    lines = [line for c in circles for line in [" <-> ".join(c), *_circle_edges(c)]]
    return _report("import circles", lines, len(circles))


def test_no_import_circle() -> None:
    assert not import_circles(), circles_report()


def test_no_import_from_a_higher_layer() -> None:
    bad = layer_violations()
    assert not bad, _report("imports against the layers", bad)


def test_no_long_class() -> None:
    bad = long_classes()
    assert not bad, _report(f"classes over {MAX_CLASS_LINES} lines", bad)


def test_no_long_module_without_a_reason() -> None:
    bad = long_modules()
    assert not bad, _report(f"modules over {MAX_MODULE_LINES} lines", bad)


if __name__ == "__main__":
    found = [import_circles(), layer_violations(), long_classes(), long_modules()]
    print(
        "\n\n".join(
            [
                circles_report(),
                _report("imports against the layers", found[1]),
                _report(f"classes over {MAX_CLASS_LINES} lines", found[2]),
                _report(f"modules over {MAX_MODULE_LINES} lines", found[3]),
            ]
        )
    )
    sys.exit(1 if any(found) else 0)
