"""The shape of the code: imports point one way (down the layers), no module imports itself
back through others, and an import left inside a function says why.

The imports are read from the source (every ``import`` anywhere in a module, also
inside functions and ``if TYPE_CHECKING:`` blocks: a module that names a type
depends on it), not from what happens to be loaded.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("backend", "viewer")

CORE = ("backend.world", "backend.sight", "backend.learning", "backend.planning", "backend.ioc",
        "backend.evaluation", "backend.robot", "backend.lru")  # fmt: skip
"""The numpy core (and the one LRU it shares with the services)."""

LAYERS: dict[str, tuple[str, ...]] = {
    # layer: what it may import besides itself (prefixes of module names)
    "core": CORE,
    # what the package carries besides code (the pages, the migrations): below all but the core
    "backend.resources": (),
    "backend.store": ("backend.resources",),
    "backend.config": ("backend.resources",),
    "backend.services": ("backend.store", "backend.config", *CORE),
    "viewer": CORE,
    "backend.api": ("backend.services", "backend.config", "viewer", *CORE),
}
"""Who may import whom: down the picture of DESIGN.md (viewer and pages over the API, the API
over the services, the services over the store and the core). ``backend.app`` and
``backend.cli`` compose everything and may import anything."""

WEB = ("fastapi", "starlette", "sqlalchemy", "alembic", "pydantic", "pydantic_settings",
       "uvicorn", "viser", "httpx", "psycopg")  # fmt: skip
"""What the numpy core never imports: the web, the database, the 3D viewer."""


@dataclass(frozen=True)
class Import:
    module: str
    """The importing module."""
    target: str
    """The imported name, absolute (a module, or a name inside one)."""
    line: int
    in_function: bool


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _imports(module: str, path: Path) -> Iterator[Import]:
    tree = ast.parse(path.read_text(), str(path))
    is_package = path.name == "__init__.py"

    def walk(node: ast.AST, in_function: bool) -> Iterator[Import]:
        for child in ast.iter_child_nodes(node):
            inner = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.Import):
                for alias in child.names:
                    yield Import(module, alias.name, child.lineno, in_function)
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    package = module.split(".") if is_package else module.split(".")[:-1]
                    package = package[: len(package) - (child.level - 1)]
                    base = ".".join([*package, base] if base else package)
                for alias in child.names:
                    yield Import(module, f"{base}.{alias.name}", child.lineno, in_function)
            yield from walk(child, inner)

    yield from walk(tree, False)


IMPORTS = [imp for module, path in MODULES.items() for imp in _imports(module, path)]


def _internal(target: str) -> str | None:
    """The module of ours that ``target`` names or lies in (None for a library)."""
    parts = target.split(".")
    while parts:
        name = ".".join(parts)
        if name in MODULES:
            return name
        parts.pop()
    return None


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for imp in IMPORTS:
        target = _internal(imp.target)
        if target is not None and target != imp.module:
            graph[imp.module].add(target)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    sys.setrecursionlimit(max(10_000, sys.getrecursionlimit()))
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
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
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _layer(module: str) -> str | None:
    if any(module == c or module.startswith(c + ".") for c in CORE):
        return "core"
    for layer in LAYERS:
        if module == layer or module.startswith(layer + "."):
            return layer
    return None  # backend, backend.app, backend.cli: the composition


def _within(module: str, prefixes: tuple[str, ...]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def test_the_import_walk_sees_the_whole_package() -> None:
    assert {"backend.app", "backend.planning.search", "backend.services.sessions.labelling",
            "viewer.live"} <= set(MODULES)  # fmt: skip
    graph = _graph()
    assert "backend.planning.search" in graph["backend.planning.planner"]
    assert "backend.services.runtime" in graph["backend.services.sessions.labelling"]


def test_no_import_circle_in_backend_and_viewer() -> None:
    cycles = _cycles(_graph())
    assert not cycles, "Modules that import each other (through others): " + "; ".join(
        " <-> ".join(c) for c in cycles
    )


def test_the_walk_finds_a_circle_when_there_is_one() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]


def test_imports_point_down_the_layers() -> None:
    wrong = []
    for module, targets in _graph().items():
        layer = _layer(module)
        if layer is None:
            continue
        own = CORE if layer == "core" else (layer,)
        allowed = (*own, *LAYERS[layer])
        for target in sorted(targets):
            # ``backend`` itself (the package's version) is below everything but the core.
            if not (_within(target, allowed) or (target == "backend" and layer != "core")):
                wrong.append(f"{module} -> {target}")
    assert not wrong, "Imports against the layers: " + ", ".join(wrong)


def test_the_numpy_core_imports_nothing_from_the_web_the_database_or_viser() -> None:
    wrong = [
        f"{imp.module}:{imp.line} imports {imp.target}"
        for imp in IMPORTS
        if _layer(imp.module) == "core" and imp.target.split(".")[0] in WEB
    ]
    assert not wrong, "; ".join(wrong)


def _comment_near(lines: list[str], line: int) -> bool:
    """A comment on the import's line or on the lines just above its block of imports."""
    if "#" in lines[line - 1]:
        return True
    k = line - 2
    while k >= 0 and (not lines[k].strip() or lines[k].strip().startswith(("import ", "from "))):
        if "#" in lines[k]:
            return True
        k -= 1  # the imports above it in the same block
    return k >= 0 and lines[k].strip().startswith("#")


@pytest.mark.parametrize("module", sorted(MODULES))
def test_an_import_inside_a_function_says_why(module: str) -> None:
    lines = MODULES[module].read_text().splitlines()
    silent = [
        f"{MODULES[module].relative_to(ROOT)}:{imp.line} {imp.target}"
        for imp in IMPORTS
        if imp.module == module and imp.in_function and not _comment_near(lines, imp.line)
    ]
    assert not silent, "Imports inside functions without a comment saying why: " + ", ".join(silent)
