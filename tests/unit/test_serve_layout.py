"""The service package stays thin: short functions and modules, a create_app of a few dozen lines."""

from __future__ import annotations

import ast
from pathlib import Path

import skyroute.serve

SERVE = Path(skyroute.serve.__file__).resolve().parent


def _functions(path: Path) -> list[tuple[str, int]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [
        (node.name, node.end_lineno - node.lineno + 1)  # type: ignore[operator]
        for node in ast.walk(tree)
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
    ]


def test_no_long_function_or_module_in_serve() -> None:
    files = sorted(SERVE.rglob("*.py"))
    assert any(f.parent.name == "routes" for f in files)
    sizes = {f.relative_to(SERVE).as_posix(): len(f.read_text(encoding="utf-8").splitlines()) for f in files}
    long_modules = [(name, n) for name, n in sizes.items() if n > 700]
    long_functions = [(f.name, name, n) for f in files for name, n in _functions(f) if n > 150]
    assert long_modules == [] and long_functions == []


def test_create_app_is_short() -> None:
    tree = ast.parse((SERVE / "app.py").read_text(encoding="utf-8"))
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "create_app")
    body = fn.body[1:] if isinstance(fn.body[0], ast.Expr) else fn.body  # without the docstring
    lines = body[-1].end_lineno - body[0].lineno + 1  # type: ignore[operator]
    assert lines <= 40, f"create_app has {lines} lines of code"
