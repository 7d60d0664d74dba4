"""docs/architecture.md lists every module of the package (regenerate it when one is added)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "save_odd"


def _listed() -> set[str]:
    """Dotted module names the page lists: section `save_odd.x.y` headings and `- `m`` items."""
    names: set[str] = set()
    section = ""
    for line in (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8").splitlines():
        heading = re.fullmatch(r"## `([\w.]+)`", line)
        if heading:
            section = "" if heading[1] == "save_odd" else heading[1]
            if section:
                names.add(section)
            continue
        item = re.match(r"- `(\w+)(?:\.py)?`:", line)
        if item:
            stem = item[1]
            names.add(f"{section}.{stem}" if section else stem)
    return names


def _modules() -> set[str]:
    names: set[str] = set()
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if parts:
            names.add(".".join(parts))
    return names


def test_every_module_is_on_the_architecture_page() -> None:
    missing = sorted(_modules() - _listed())
    assert not missing, f"docs/architecture.md does not list: {', '.join(missing)}"


def test_the_page_lists_no_module_that_is_gone() -> None:
    gone = sorted(_listed() - _modules())
    assert not gone, f"docs/architecture.md lists modules that do not exist: {', '.join(gone)}"
