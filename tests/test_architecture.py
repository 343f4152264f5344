"""The package's shape: no import cycle among its modules, no module too long to read.

The import graph is read from the source with `ast`, imports inside
functions included (a lazy import closes a cycle as surely as one at the top:
it only moves the failure to the first call).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = "ftdsc_blocks"
ROOT = Path(__file__).resolve().parent.parent / PACKAGE

#: The longest a module may be.
MAX_LINES = 600

#: Modules known to be longer than `MAX_LINES`. Any other module over the limit
#: fails the test; split it instead of adding it here.
LONG_MODULES = frozenset({f"{PACKAGE}.simulation"})


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    """Every module of the package, by dotted name."""
    return {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _resolve(importer: str, is_package: bool, level: int, module: str | None) -> str:
    """The absolute name of a relative import ``from .{module} import ...``."""
    if level == 0:
        return module or ""
    base = importer.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """The package's modules that ``name`` imports, anywhere in its source."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_package = path.name == "__init__.py"
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(name, is_package, node.level, node.module)
            # ``from . import x`` imports the module ``x`` where there is one
            targets = [f"{base}.{alias.name}" for alias in node.names] + [base]
        else:
            continue
        for target in targets:
            while target and target not in known:  # ``a.b.c`` imports ``a.b`` at least
                target = target.rpartition(".")[0]
            if target and target != name and target.startswith(PACKAGE):
                found.add(target)
    return found


def import_graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    graph = {name: imports(name, path, known) for name, path in mods.items()}
    for name in graph:  # importing a submodule runs its package's __init__ first: not an edge
        graph[name] = {t for t in graph[name] if not name.startswith(t + ".")}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def line_counts() -> dict[str, int]:
    return {name: len(path.read_text().splitlines()) for name, path in modules().items()}


def test_no_import_cycle_among_the_packages_modules():
    assert cycles(import_graph()) == []


def test_the_graph_sees_lazy_and_relative_imports():
    graph = import_graph()
    assert f"{PACKAGE}.sampling" in graph[f"{PACKAGE}.loop"]  # inside a function
    assert f"{PACKAGE}._expr" in graph[f"{PACKAGE}.export"]  # ``from . import _expr as ex``
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_new_module_over_the_line_limit():
    counts = line_counts()
    long = {name for name, n in counts.items() if n > MAX_LINES}
    assert long <= LONG_MODULES, f"over {MAX_LINES} lines: {sorted(long - LONG_MODULES)}"
    stale = LONG_MODULES - long
    assert not stale, f"now within {MAX_LINES} lines: drop {sorted(stale)} from LONG_MODULES"


@pytest.mark.parametrize("name", [f"{PACKAGE}.engine"])
def test_the_engine_is_a_package_of_short_modules(name):
    counts = line_counts()
    parts = {m: n for m, n in counts.items() if m == name or m.startswith(name + ".")}
    assert len(parts) > 1 and max(parts.values()) <= 400, parts
