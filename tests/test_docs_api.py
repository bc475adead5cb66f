"""The API reference (docs/api/*.md) covers every module of the package, and only real ones."""

import importlib
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
DIRECTIVE = re.compile(r"^::: ([\w.]+)\s*$", re.M)


def documented() -> list[str]:
    names: list[str] = []
    for page in sorted((ROOT / "docs" / "api").glob("*.md")):
        names += DIRECTIVE.findall(page.read_text(encoding="utf-8"))
    return names


def modules() -> set[str]:
    """Every non-package module under src/anchor (packages only re-export their modules)."""
    out = set()
    for path in (SRC / "anchor").rglob("*.py"):
        if path.name == "__init__.py" or any(p.startswith("_") for p in path.parts[-1:]):
            continue
        out.add(".".join(path.relative_to(SRC).with_suffix("").parts))
    return out


def test_every_module_has_an_api_page():
    missing = sorted(modules() - set(documented()))
    assert not missing, f"add these modules to a docs/api/*.md page: {missing}"


def test_directives_name_importable_modules_once():
    names = documented()
    assert len(names) == len(set(names)), "a module is documented twice"
    for name in names:
        importlib.import_module(name)
    assert not set(names) - modules(), "a directive names something that is not a module"


def test_every_api_page_is_in_the_nav():
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for page in (ROOT / "docs" / "api").glob("*.md"):
        assert f"api/{page.name}" in nav, f"docs/api/{page.name} is not in mkdocs.yml's nav"
