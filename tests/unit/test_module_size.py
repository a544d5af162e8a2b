"""Size limits of the package (issue 23): no module over 700 lines, no function over 150 lines.

A function's length is its code: from the line after its docstring (or its first statement)
to its last line, so numpydoc documentation never counts against it. Compiled numba kernels
(decorated with ``njit``/``jit``) are exempt: they are written as one loop on purpose (a kernel
call per helper costs in the hot loop).
"""

from __future__ import annotations

import ast
from pathlib import Path

import skyroute

ROOT = Path(skyroute.__file__).resolve().parent
MAX_MODULE_LINES = 700
MAX_FUNCTION_LINES = 150


def _is_kernel(node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    return any("jit" in ast.unparse(d) for d in node.decorator_list)


def code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines of ``node``'s code, its docstring left out."""
    body = node.body
    has_doc = ast.get_docstring(node, clean=False) is not None
    if has_doc and len(body) == 1:
        return 0
    start = body[1].lineno if has_doc else body[0].lineno
    return node.end_lineno - start + 1  # type: ignore[operator]


def oversized() -> tuple[list[str], list[str]]:
    modules, functions = [], []
    for path in sorted(ROOT.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        rel = path.relative_to(ROOT.parent)
        n = len(text.splitlines())
        if n > MAX_MODULE_LINES:
            modules.append(f"{rel}: {n} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and not _is_kernel(node):
                k = code_lines(node)
                if k > MAX_FUNCTION_LINES:
                    functions.append(f"{rel}:{node.lineno} {node.name}: {k} lines of code")
    return modules, functions


def test_code_lines_leave_the_docstring_out():
    tree = ast.parse('def f():\n    """doc\n\n    more"""\n    a = 1\n    return a\n')
    assert code_lines(tree.body[0]) == 2  # type: ignore[arg-type]
    tree = ast.parse("def g():\n    return 1\n")
    assert code_lines(tree.body[0]) == 1  # type: ignore[arg-type]


def test_no_module_or_function_is_oversized():
    modules, functions = oversized()
    assert not modules, "modules over 700 lines:\n" + "\n".join(modules)
    assert not functions, "functions over 150 lines of code:\n" + "\n".join(functions)
