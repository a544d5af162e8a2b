"""The README's Python example runs as written, and its two commands are the ones CI uses."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[2] / "README.md"


def test_ten_line_example_runs(capsys):
    text = README.read_text(encoding="utf-8")
    section = text.split("## Python in ten lines", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    exec(compile(code, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert re.search(r"\d+ m, peak risk 0\.\d\d, collides: False", out), out


def test_ci_reads_the_readme_test_command():
    text = README.read_text(encoding="utf-8")
    after = text.split("<!-- test-command -->", 1)[1]
    command = next(line for line in after.splitlines() if line and not line.startswith("`"))
    assert "pytest" in command and ".[test]" in command
    ci = (README.parent / ".ci" / "run").read_text(encoding="utf-8")
    assert "<!-- test-command -->" in ci
