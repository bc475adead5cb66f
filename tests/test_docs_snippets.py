"""Every ```python block in the README and the docs is executed, so the docs cannot drift.

A block preceded by the line ``<!-- no-run -->`` is only compiled (for code that needs hardware).
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("**/*.md"))]
BLOCK = re.compile(r"(<!-- no-run -->\s*\n)?```python\n(.*?)```", re.S)


def _blocks():
    for path in FILES:
        text = path.read_text(encoding="utf-8")
        for i, match in enumerate(BLOCK.finditer(text)):
            yield pytest.param(path, match.group(2), bool(match.group(1)), id=f"{path.name}-{i}")


@pytest.mark.parametrize(("path", "code", "compile_only"), list(_blocks()))
def test_snippet_runs(path, code, compile_only, tmp_path, monkeypatch):
    compiled = compile(code, f"{path.name}:snippet", "exec")
    if compile_only:
        return
    monkeypatch.chdir(tmp_path)
    exec(compiled, {"__name__": "__snippet__"})
