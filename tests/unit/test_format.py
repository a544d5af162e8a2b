"""The one formatter and linter (ruff, configured in pyproject.toml) hold on the whole tree.

``ruff format --check`` and ``ruff check`` over ``src``, ``tests``, ``benchmarks`` and
``scripts``; ``# fmt: skip`` stands only on hand-laid tables (literal assignments, array
literals, decorator tables such as ``pytest.mark.parametrize``), never on a call or a signature.
"""

from __future__ import annotations

import ast
import io
import os
import shutil
import subprocess
import sys
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TREES = ["src", "tests", "benchmarks", "scripts"]


def _ruff() -> list[str]:
    exe = Path(sys.executable).with_name("ruff")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("ruff")
    if found:
        return [found]
    if os.environ.get("CI") == "true":
        pytest.fail("ruff is not installed: CI checks the formatter (pip install '.[test]')")
    pytest.skip("ruff is not installed (pip install '.[test]')")


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*_ruff(), *args, *TREES], cwd=ROOT, capture_output=True, text=True, check=False)


def test_ruff_format_check() -> None:
    r = _run("format", "--check")
    assert r.returncode == 0, f"ruff format would change files:\n{r.stdout}{r.stderr}"


def test_ruff_check() -> None:
    r = _run("check", "--output-format", "concise")
    assert r.returncode == 0, f"ruff check:\n{r.stdout}{r.stderr}"


def _is_table(node: ast.AST) -> bool:
    value = getattr(node, "value", None)
    if isinstance(value, ast.Tuple | ast.List | ast.Dict | ast.Set):
        return isinstance(node, ast.Assign | ast.AnnAssign)
    if isinstance(node, ast.Assign | ast.AnnAssign) and isinstance(value, ast.Call) and value.args:
        return isinstance(value.args[0], ast.List | ast.Tuple | ast.Dict | ast.Set)
    return False


def test_fmt_skip_only_on_tables() -> None:
    wrong = []
    for tree in TREES:
        for path in sorted((ROOT / tree).rglob("*.py")):
            src = path.read_text(encoding="utf-8")
            tokens = tokenize.generate_tokens(io.StringIO(src).readline)
            marked = {
                t.start[0]
                for t in tokens
                if t.type == tokenize.COMMENT and t.string.startswith("# fmt: skip")
            }
            if not marked:
                continue
            ok: set[int] = set()
            for node in ast.walk(ast.parse(src)):
                if isinstance(node, ast.stmt) and _is_table(node):
                    ok.add(node.end_lineno or 0)
                for d in getattr(node, "decorator_list", []):
                    ok.add(d.end_lineno or 0)
            wrong += [f"{path.relative_to(ROOT)}:{n}" for n in sorted(marked - ok)]
    assert not wrong, "`# fmt: skip` on something that is not a hand-laid table:\n" + "\n".join(wrong)
