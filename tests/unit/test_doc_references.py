"""Every ``skyroute.`` cross-reference in docstrings and docs resolves to a real object.

A reference is a dotted name starting with ``skyroute.`` (as in ``:func:`~skyroute.x.y```,
or plain text in the README and docs/). It resolves when its longest importable module prefix
imports and the rest are attributes (dataclass fields and annotated class attributes count).
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "src" / "skyroute"
REF = re.compile(r"(?<![\w./-])skyroute(?:\.[A-Za-z_]\w*)+")
# words that follow "skyroute." without being Python names: file suffixes and hosts
NOT_NAMES = {"skyroute.egg", "skyroute.plan", "skyroute.json", "skyroute.geojson"}


def _docstrings(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                out.append((getattr(node, "lineno", 1), doc))
        # attribute docstrings: a string expression right after an assignment
        body = getattr(node, "body", None)
        if isinstance(body, list):
            for prev, cur in zip(body[:-1], body[1:], strict=True):
                if (
                    isinstance(prev, ast.Assign | ast.AnnAssign)
                    and isinstance(cur, ast.Expr)
                    and isinstance(cur.value, ast.Constant)
                    and isinstance(cur.value.value, str)
                ):
                    out.append((cur.lineno, cur.value.value))
    return out


def _references() -> list[tuple[str, str]]:
    refs: list[tuple[str, str]] = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for line, doc in _docstrings(path):
            refs += [(f"{path.relative_to(ROOT)}:{line}", m) for m in REF.findall(doc)]
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        for i, text in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            refs += [(f"{path.relative_to(ROOT)}:{i}", m) for m in REF.findall(text)]
    return [(where, ref.rstrip(".")) for where, ref in refs if ref.rstrip(".") not in NOT_NAMES]


def _has(obj: object, name: str) -> tuple[bool, object]:
    if hasattr(obj, name):
        return True, getattr(obj, name)
    if dataclasses.is_dataclass(obj) and name in {f.name for f in dataclasses.fields(obj)}:  # type: ignore[arg-type]
        return True, None
    for klass in getattr(obj, "__mro__", ()):
        if name in getattr(klass, "__annotations__", {}):
            return True, None
    return False, None


def resolve(ref: str) -> bool:
    """True when ``ref`` names an importable module or an attribute chain under one."""
    parts = ref.split(".")
    obj: object = None
    i = len(parts)
    while i > 0:
        try:
            obj = importlib.import_module(".".join(parts[:i]))
            break
        except ModuleNotFoundError:
            i -= 1
    if obj is None:
        return False
    for name in parts[i:]:
        if obj is None:  # a field without a class-level value: nothing further to check
            return True
        ok, obj = _has(obj, name)
        if not ok:
            return False
    return True


def test_resolver_rejects_a_dead_reference():
    assert resolve("skyroute.route.verify.verify_route")
    assert not resolve("skyroute.smoothing.segment_allowed")
    assert not resolve("skyroute.route.verify.no_such_function")


def test_every_reference_resolves():
    refs = _references()
    assert len(refs) > 50, "the scan found almost no references: the pattern is broken"
    dead = sorted({f"{where}: {ref}" for where, ref in refs if not resolve(ref)})
    if dead:
        pytest.fail(f"{len(dead)} dead skyroute. references:\n" + "\n".join(dead))
