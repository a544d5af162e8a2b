"""Imports run one way down the pipeline (issue 23): the import graph read from the source.

Every module of ``src/skyroute`` is parsed with :mod:`ast`; every import counts, wherever it
stands: module level, inside a function (the lazy imports that hide a cycle from Python but not
from the design), under ``if TYPE_CHECKING:``, relative (``from . import x``, ``from ..graph
import cost``), dotted (``import skyroute.graph.cost``) and ``importlib.import_module("skyroute.x")``
with a literal name. From them the tests build

- the module graph (``skyroute.graph.cost -> skyroute.decomposition.quadtree``) and fail on any
  cycle, naming it edge by edge with file and line;
- the package graph (top-level stages: ``map``, ``field``, ..., top-level modules such as
  ``build`` and ``demo`` are their own) and fail on any cycle, and on any import that goes up
  the pipeline order of :data:`LAYERS`;
- the private-name rule of ``STYLE.md``: no module or name starting with ``_`` is imported from
  another package (``skyroute._errors``, the one error tree, is meant for everyone).

A lazy import that only serves a deprecated alias is listed in :data:`DEPRECATED_ALIASES`
with the release it goes in; it must stay function-level, and the list must not go stale.
"""

from __future__ import annotations

import ast
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import pytest

import skyroute

ROOT = Path(skyroute.__file__).resolve().parent
"""The ``skyroute`` package folder (``src/skyroute`` in a checkout)."""

LAYERS: tuple[tuple[str, ...], ...] = (
    ("_errors",),
    ("common", "kernel_cache"),  # kernel_cache: numba's compile events and cache, for every kernel
    ("field",),  # units, kernels, RiskField; below map: a CityMap carries the field its buildings make
    ("map",),
    ("decomposition",),
    ("graph",),
    ("route",),
    ("build",),  # saved builds: a decomposition with its map and the graph's landmarks
    ("airspace",),  # live zones, others' operational intents, deconfliction
    ("store",),  # the USS airspace store: flight plans and their 4D volumes (SQLite, PostgreSQL)
    ("export", "baselines", "web"),
    ("serve", "viz", "batch", "bench"),
    ("demo",),
    ("cli",),
)
"""The pipeline, bottom to top: a package imports only packages of lower tiers (never its own
tier). The root facade ``skyroute/__init__.py`` and ``__main__`` are left out of this order (the
facade re-exports from several tiers and ``serve``/``batch`` read its ``__version__``); the cycle
tests still cover them."""

UNORDERED = ("skyroute", "__main__")

DEPRECATED_ALIASES: dict[tuple[str, str], str] = {
    ("skyroute.decomposition", "skyroute.build"): (
        "skyroute.decomposition.SavedBuild / load_build / save_build (PEP 562 __getattr__), until 0.2"
    ),
    ("skyroute.decomposition.build_file", "skyroute.build"): (
        "the old saved-build module skyroute.decomposition.build_file, until 0.2"
    ),
}
"""(importer, imported) edges that exist only for a deprecated alias: lazy, upward, temporary."""

PUBLIC_PRIVATE = ("skyroute._errors",)
"""Private-looking modules every package may import (STYLE.md: errors come from ``_errors``)."""


@dataclass(frozen=True)
class Import:
    """One import statement's edge: ``source`` imports ``target`` (both module names)."""

    source: str
    target: str
    names: tuple[str, ...]  # the names taken from the target (``from target import a, b``)
    line: int
    lazy: bool  # inside a function (or method)
    path: str  # the importing file, relative to the package's parent folder

    def where(self) -> str:
        return f"{self.path}:{self.line}"


# -- reading the source ---------------------------------------------------------------------------


def discover(root: Path) -> dict[str, Path]:
    """Module name -> file for every ``.py`` file under the package folder ``root``."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _resolve(name: str, modules: dict[str, Path] | set[str]) -> str | None:
    """The longest prefix of the dotted ``name`` that is a module of ours (or None)."""
    parts = name.split(".")
    while parts:
        candidate = ".".join(parts)
        if candidate in modules:
            return candidate
        parts.pop()
    return None


def parse_imports(
    name: str, source: str, modules: dict[str, Path] | set[str], *, is_package: bool, path: str = ""
) -> list[Import]:
    """Every import of ``skyroute`` modules in ``source`` (the text of module ``name``)."""
    tree = ast.parse(source)
    package = name.split(".") if is_package else name.split(".")[:-1]
    found: list[Import] = []

    def add(target: str, names: tuple[str, ...], line: int, lazy: bool) -> None:
        resolved = _resolve(target, modules)
        if resolved is not None and resolved != name:
            found.append(Import(name, resolved, names, line, lazy, path or name))

    def visit(node: ast.AST, lazy: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = lazy or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
            if isinstance(child, ast.Import):
                for alias in child.names:
                    if alias.name == "skyroute" or alias.name.startswith("skyroute."):
                        add(alias.name, (), child.lineno, lazy)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base_parts = package[: len(package) - (child.level - 1)]
                    base = ".".join([*base_parts, child.module] if child.module else base_parts)
                else:
                    base = child.module or ""
                if not (base == "skyroute" or base.startswith("skyroute.")):
                    continue
                plain = []
                for alias in child.names:
                    sub = f"{base}.{alias.name}"
                    if sub in modules:  # ``from skyroute.graph import cost``: the module itself
                        add(sub, (), child.lineno, lazy)
                    else:
                        plain.append(alias.name)
                if plain or not child.names:
                    add(base, tuple(plain), child.lineno, lazy)
            elif (
                isinstance(child, ast.Call)
                and isinstance(child.func, ast.Attribute | ast.Name)
                and (child.func.attr if isinstance(child.func, ast.Attribute) else child.func.id)
                == "import_module"
                and child.args
                and isinstance(child.args[0], ast.Constant)
                and isinstance(child.args[0].value, str)
                and child.args[0].value.startswith("skyroute")
            ):
                add(child.args[0].value, (), child.lineno, lazy)
            visit(child, inner)

    visit(tree, False)
    return found


def all_imports(root: Path = ROOT) -> list[Import]:
    modules = discover(root)
    out: list[Import] = []
    for name, path in modules.items():
        rel = str(path.relative_to(root.parent))
        text = path.read_text(encoding="utf-8")
        out += parse_imports(name, text, modules, is_package=path.name == "__init__.py", path=rel)
    return out


def package_of(module: str) -> str:
    """The stage of a module: ``skyroute.graph.cost`` -> ``graph``; the root ``skyroute`` -> ``skyroute``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


# -- graphs ---------------------------------------------------------------------------------------


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Components of more than one node (Tarjan, iterative), each sorted; sorted by first node."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    nodes = sorted(set(graph) | {w for ws in graph.values() for w in ws})
    counter = 0
    for root in nodes:
        if root in index:
            continue
        work = [(root, iter(sorted(graph.get(root, ()))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return sorted(out)


def a_cycle(graph: dict[str, set[str]], component: list[str]) -> list[str]:
    """One shortest cycle through the component's first node: ``[a, b, ..., a]``."""
    members, start = set(component), component[0]
    prev: dict[str, str] = {}
    queue = deque([start])
    while queue:
        v = queue.popleft()
        for w in sorted(graph.get(v, ())):
            if w not in members:
                continue
            if w == start:
                path = [v]
                while path[-1] != start:
                    path.append(prev[path[-1]])
                return [*reversed(path), start]
            if w not in prev:
                prev[w] = v
                queue.append(w)
    raise AssertionError(f"{component} is not a cycle")  # pragma: no cover


def _edges(imports: list[Import]) -> list[Import]:
    return [i for i in imports if (i.source, i.target) not in DEPRECATED_ALIASES]


def module_graph(imports: list[Import]) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for i in _edges(imports):
        graph.setdefault(i.source, set()).add(i.target)
    return graph


def package_graph(imports: list[Import]) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for i in _edges(imports):
        a, b = package_of(i.source), package_of(i.target)
        if a != b:
            graph.setdefault(a, set()).add(b)
    return graph


def describe_cycles(imports: list[Import], *, packages: bool) -> list[str]:
    """One line per cycle: ``a -> b -> a`` and, for each step, the import that makes it."""
    graph = package_graph(imports) if packages else module_graph(imports)
    key = package_of if packages else (lambda m: m)
    lines = []
    for comp in strongly_connected(graph):
        cycle = a_cycle(graph, comp)
        steps = []
        for a, b in zip(cycle, cycle[1:], strict=False):
            i = next(i for i in _edges(imports) if key(i.source) == a and key(i.target) == b)
            steps.append(f"{i.where()} imports {i.target}")
        lines.append(" -> ".join(cycle) + " (" + "; ".join(steps) + ")")
    return lines


def upward_imports(imports: list[Import]) -> list[str]:
    tier = {p: k for k, names in enumerate(LAYERS) for p in names}
    bad = []
    for i in _edges(imports):
        a, b = package_of(i.source), package_of(i.target)
        if a == b or a in UNORDERED or b in UNORDERED:
            continue
        if a not in tier or b not in tier:
            missing = a if a not in tier else b
            bad.append(f"{i.where()}: package {missing!r} has no place in LAYERS (add it to its tier)")
        elif tier[b] >= tier[a]:
            bad.append(f"{i.where()}: {a} (tier {tier[a]}) imports {i.target} ({b}, tier {tier[b]})")
    return bad


def private_imports(imports: list[Import]) -> list[str]:
    bad = []
    for i in imports:
        if package_of(i.source) == package_of(i.target) or i.target in PUBLIC_PRIVATE:
            continue
        private_module = any(p.startswith("_") for p in i.target.split(".")[1:])
        names = [n for n in i.names if n.startswith("_") and not (n.startswith("__") and n.endswith("__"))]
        if private_module or names:
            bad.append(f"{i.where()} imports {i.target} {names or ''}".rstrip())
    return bad


# -- the checks on skyroute -----------------------------------------------------------------------

IMPORTS = all_imports()


def test_the_source_is_read():
    modules = discover(ROOT)
    assert len(modules) > 100 and "skyroute.route.planner" in modules
    edges = {(i.source, i.target) for i in IMPORTS}
    assert ("skyroute.route.planner", "skyroute.graph.astar") in edges  # a module-level import
    assert any(i.lazy for i in IMPORTS)  # function-level imports are read too


def test_no_cycle_between_modules():
    cycles = describe_cycles(IMPORTS, packages=False)
    assert not cycles, "import cycles between modules:\n" + "\n".join(cycles)


def test_no_cycle_between_packages():
    cycles = describe_cycles(IMPORTS, packages=True)
    assert not cycles, "import cycles between packages:\n" + "\n".join(cycles)


def test_imports_run_down_the_pipeline():
    bad = upward_imports(IMPORTS)
    assert not bad, "imports against the pipeline order (LAYERS):\n" + "\n".join(bad)


def test_no_private_name_is_imported_across_packages():
    bad = private_imports(IMPORTS)
    assert not bad, f"{len(bad)} private names imported across packages:\n" + "\n".join(bad)


@pytest.mark.parametrize(("edge", "why"), sorted(DEPRECATED_ALIASES.items()))
def test_deprecated_alias_edges_are_lazy_and_still_there(edge, why):
    found = [i for i in IMPORTS if (i.source, i.target) == edge]
    assert found, f"{edge} ({why}) no longer exists: remove it from DEPRECATED_ALIASES"
    eager = [i.where() for i in found if not i.lazy]
    assert not eager, f"{edge} ({why}) must stay a lazy (function-level) import: {eager}"


# -- the checks check: synthetic modules ----------------------------------------------------------

FAKE = {
    "skyroute",
    "skyroute.map",
    "skyroute.map.load",
    "skyroute.field",
    "skyroute.field.unit",
    "skyroute.field._kernels",
    "skyroute.graph",
    "skyroute.graph.cost",
    "skyroute.build",
}


def test_every_import_form_is_read():
    src = """
import numpy
import skyroute.field.unit
from skyroute.map import load as l
from . import unit
from .. import map
from ..graph.cost import weights
from skyroute.field import Unit
if TYPE_CHECKING:
    from skyroute.build import SavedBuild

def lazy():
    from skyroute.graph import cost
    importlib.import_module("skyroute.build")
"""
    got = parse_imports("skyroute.field.risk", src, FAKE, is_package=False)
    edges = [(i.target, i.names, i.lazy) for i in got]
    assert edges == [
        ("skyroute.field.unit", (), False),
        ("skyroute.map.load", (), False),
        ("skyroute.field.unit", (), False),  # from . import unit
        ("skyroute.map", (), False),  # from .. import map
        ("skyroute.graph.cost", ("weights",), False),
        ("skyroute.field", ("Unit",), False),
        ("skyroute.build", ("SavedBuild",), False),  # TYPE_CHECKING imports count
        ("skyroute.graph.cost", (), True),
        ("skyroute.build", (), True),
    ]
    # in a package's __init__, ``from . import x`` is relative to the package itself
    init = parse_imports("skyroute.field", "from . import unit\n", FAKE, is_package=True)
    assert [(i.target, i.lazy) for i in init] == [("skyroute.field.unit", False)]


def _fake(*edges: tuple[str, str], lazy: bool = False) -> list[Import]:
    return [Import(a, b, (), k + 1, lazy, a.replace(".", "/") + ".py") for k, (a, b) in enumerate(edges)]


def test_a_module_cycle_is_found_and_named():
    imports = _fake(
        ("skyroute.map.load", "skyroute.field.unit"),
        ("skyroute.field.unit", "skyroute.graph.cost"),
        ("skyroute.graph.cost", "skyroute.map.load"),
        ("skyroute.build", "skyroute.map.load"),
    )
    (line,) = describe_cycles(imports, packages=False)
    cycle = "skyroute.field.unit -> skyroute.graph.cost -> skyroute.map.load -> skyroute.field.unit"
    assert line.startswith(cycle + " (")
    assert "skyroute/graph/cost.py:3 imports skyroute.map.load" in line
    assert not describe_cycles(imports[:2] + imports[3:], packages=False)


def test_a_package_cycle_without_a_module_cycle_is_found():
    # graph.cost -> field.unit and field._kernels -> graph: no module cycle, a package cycle
    imports = _fake(
        ("skyroute.graph.cost", "skyroute.field.unit"), ("skyroute.field._kernels", "skyroute.graph")
    )
    assert not describe_cycles(imports, packages=False)
    (line,) = describe_cycles(imports, packages=True)
    assert line.startswith("field -> graph -> field")


def test_an_upward_import_is_refused():
    assert not upward_imports(_fake(("skyroute.graph.cost", "skyroute.field.unit")))
    (bad,) = upward_imports(_fake(("skyroute.field.unit", "skyroute.graph.cost")))
    assert "field (tier 2) imports skyroute.graph.cost (graph, tier 5)" in bad
    (bad,) = upward_imports(_fake(("skyroute.export.kml", "skyroute.web.page")))  # same tier
    assert "export" in bad
    (bad,) = upward_imports(_fake(("skyroute.levels.stack", "skyroute.graph.cost")))
    assert "'levels' has no place in LAYERS" in bad


def test_a_private_import_across_packages_is_refused():
    ok = _fake(("skyroute.field.risk", "skyroute.field._kernels"), ("skyroute.map.load", "skyroute._errors"))
    assert not private_imports(ok)
    assert len(private_imports(_fake(("skyroute.graph.cost", "skyroute.field._kernels")))) == 1
    named = [Import("skyroute.build", "skyroute.field.unit", ("_validate", "Unit"), 7, False, "build.py")]
    assert private_imports(named) == ["build.py:7 imports skyroute.field.unit ['_validate']"]


def test_the_cycle_finder():
    assert strongly_connected({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert strongly_connected({"a": {"b"}, "b": set()}) == []
    assert strongly_connected({"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"c"}}) == [["a", "b"], ["c", "d"]]
    assert a_cycle({"a": {"b", "c"}, "b": {"c"}, "c": {"a"}}, ["a", "b", "c"]) == ["a", "c", "a"]
