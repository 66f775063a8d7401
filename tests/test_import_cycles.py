"""No import cycle inside the package ``teleop_live``, counting every import.

The graph is read from the source with :mod:`ast`, nothing is imported. Every ``import`` and
``from ... import`` of a module counts, wherever it stands: at the top, inside a function or a
method, under ``if TYPE_CHECKING:``, in a ``try``. A lazy import only postpones a cycle, it
does not remove one, so it is not an excuse.

The rules (one node per module; a package is the node of its ``__init__.py``):

- ``import a.b.c`` is an edge to ``a.b.c`` (to its longest prefix that is a module of the
  package, if ``a.b.c`` itself is not one).
- ``from X import Y`` is an edge to ``X.Y`` if that is a module (a submodule imported by
  name), else to ``X``; relative imports are resolved against the importing module's package.
- The packages that Python initialises on the way (``a`` and ``a.b`` before ``a.b.c``) are
  *not* edges. An ``__init__.py`` is a module like any other, with the edges of its own
  imports: a package that re-exports its submodules is not a cycle with each of them, but
  an ``__init__.py`` that imports a module which imports the package's name back is.

Imports of modules outside the package are left out. A failure names each cycle as a path.
"""

from __future__ import annotations

import ast
from pathlib import Path

import teleop_live

PACKAGE_DIR = Path(teleop_live.__file__).parent


def module_names(root: Path, package: str) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` under ``root / package``."""
    out: dict[str, Path] = {}
    base = root / package
    for path in sorted(base.rglob("*.py")):
        parts = path.relative_to(root).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _known(name: str, modules: dict[str, Path]) -> str | None:
    """``name`` if it is a module, else its longest prefix that is one (None: outside)."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


def _targets(node: ast.AST, module: str, is_package: bool, modules: dict[str, Path]) -> set[str]:
    """The modules one ``import`` / ``from ... import`` statement names."""
    out: set[str] = set()
    if isinstance(node, ast.Import):
        for alias in node.names:
            hit = _known(alias.name, modules)
            if hit is not None:
                out.add(hit)
    elif isinstance(node, ast.ImportFrom):
        if node.level:
            # the package the module sits in (a package's own __init__ is that package)
            parts = module.split(".") if is_package else module.split(".")[:-1]
            parts = parts[: len(parts) - (node.level - 1)] if node.level > 1 else parts
            base = ".".join([*parts, node.module] if node.module else parts)
        else:
            base = node.module or ""
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            if sub in modules:
                out.add(sub)
                continue
            hit = _known(base, modules)
            if hit is not None:
                out.add(hit)
    return out


def import_graph(root: Path, package: str) -> dict[str, set[str]]:
    """Module -> the modules of ``package`` it imports (anywhere in its source)."""
    modules = module_names(root, package)
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        edges: set[str] = set()
        for node in ast.walk(tree):  # every statement, at any depth
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                edges |= _targets(node, name, is_package, modules)
        edges.discard(name)
        graph[name] = edges
    return graph


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components with more than one module (iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    top = stack.pop()
                    on_stack.discard(top)
                    component.append(top)
                    if top == node:
                        break
                if len(component) > 1:
                    components.append(sorted(component))
    return sorted(components)


def cycle_path(graph: dict[str, set[str]], component: list[str]) -> list[str]:
    """One cycle through the component's first module: [a, b, ..., a] (shortest, by BFS)."""
    members = set(component)
    start = component[0]
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for child in sorted(graph[node] & members):
                if child == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return [start, *reversed(path[:-1]), start] if node != start else [start]
                if child not in previous:
                    previous[child] = node
                    following.append(child)
        frontier = following
    raise AssertionError(f"{component} is not a cycle")


def describe_cycles(graph: dict[str, set[str]]) -> list[str]:
    """One line per cycle (a strongly connected component): its size and one path round it,
    then the component's other modules, if the path does not pass them all."""
    lines = []
    for component in strongly_connected(graph):
        path = cycle_path(graph, component)
        rest = [m for m in component if m not in path]
        also = f" (and {', '.join(rest)} in the same tangle)" if rest else ""
        lines.append(f"{len(component)} modules: {' -> '.join(path)}{also}")
    return lines


# --- the package ------------------------------------------------------------------------------
def test_the_package_has_no_import_cycle():
    graph = import_graph(PACKAGE_DIR.parent, "teleop_live")
    assert len(graph) > 50  # the walk found the package
    cycles = describe_cycles(graph)
    assert not cycles, "import cycles in teleop_live:\n" + "\n".join(cycles)


# --- the graph builder, on a package written for the test --------------------------------------
def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def test_a_cycle_through_a_function_level_import_is_caught(tmp_path):
    _write(tmp_path, {
        "fake/__init__.py": "",
        "fake/a.py": "from fake.b import g\n",
        "fake/b.py": "def g():\n    from fake import a  # a lazy import\n    return a\n",
        "fake/c.py": "import fake.a\n",
    })  # fmt: skip
    graph = import_graph(tmp_path, "fake")
    assert graph["fake.b"] == {"fake.a"}  # `from fake import a` names the submodule
    assert describe_cycles(graph) == ["2 modules: fake.a -> fake.b -> fake.a"]


def test_a_cycle_under_type_checking_is_caught(tmp_path):
    _write(tmp_path, {
        "fake/__init__.py": "",
        "fake/sub/__init__.py": "",
        "fake/sub/x.py": (
            "from typing import TYPE_CHECKING\n"
            "if TYPE_CHECKING:\n    from ..y import Y\n"
        ),
        "fake/y.py": "from .sub import x\nclass Y: ...\n",
    })  # fmt: skip
    graph = import_graph(tmp_path, "fake")
    assert graph["fake.sub.x"] == {"fake.y"}  # relative, two levels up
    assert graph["fake.y"] == {"fake.sub.x"}
    assert describe_cycles(graph) == ["2 modules: fake.sub.x -> fake.y -> fake.sub.x"]


def test_the_rules_of_the_edges(tmp_path):
    _write(tmp_path, {
        "fake/__init__.py": "from fake.p import q\nfrom . import util\n",
        "fake/util.py": "import os\nimport fake.p.q\nfrom fake.p import NAME\n",
        "fake/p/__init__.py": "NAME = 1\n",
        "fake/p/q.py": "try:\n    from .. import util as u\nexcept ImportError:\n    pass\n",
        "fake/r.py": "import fake.p.q.nothing\nfrom fake.missing import z\n",
    })  # fmt: skip
    graph = import_graph(tmp_path, "fake")
    assert graph["fake"] == {"fake.p.q", "fake.util"}
    # `import fake.p.q` is an edge to fake.p.q alone (not to fake or fake.p); a name that is
    # not a submodule is an edge to the module it comes from; os is outside the package
    assert graph["fake.util"] == {"fake.p.q", "fake.p"}
    assert graph["fake.p.q"] == {"fake.util"}
    assert graph["fake.r"] == {"fake.p.q", "fake"}  # the longest prefix that is a module
    assert graph["fake.p"] == set()
    # a package's __init__ is a node: its re-export of q is no cycle, util <-> q is one
    assert describe_cycles(graph) == ["2 modules: fake.p.q -> fake.util -> fake.p.q"]


def test_a_three_module_cycle_is_named_in_order(tmp_path):
    _write(tmp_path, {
        "fake/__init__.py": "",
        "fake/a.py": "import fake.b\n",
        "fake/b.py": "class B:\n    def m(self):\n        import fake.c\n",
        "fake/c.py": "from fake import a\n",
        "fake/d.py": "import fake.a\n",
    })  # fmt: skip
    graph = import_graph(tmp_path, "fake")
    assert describe_cycles(graph) == ["3 modules: fake.a -> fake.b -> fake.c -> fake.a"]
