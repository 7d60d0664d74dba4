"""No private name crosses a module boundary: checked on the source, parsed with ``ast``."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest

import save_odd

ROOT = Path(save_odd.__file__).resolve().parent
REPO = ROOT.parent.parent
PACKAGE_FILES = sorted(ROOT.rglob("*.py"))
OTHER_FILES = sorted(p for folder in ("tests", "benchmarks") for p in (REPO / folder).rglob("*.py"))


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _absolute(node: ast.ImportFrom, importer: str, is_package: bool) -> str:
    """The module an ``ImportFrom`` reads from, with relative imports resolved."""
    if not node.level:
        return node.module or ""
    base = importer.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def _is_module(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def crossings(source: str, importer: str, is_package: bool = False) -> list[str]:
    """Private save_odd names that ``source`` (module ``importer``) takes from other modules.

    Two forms count: ``from save_odd.x import _y`` (also relative), and ``m._y`` where ``m`` is
    a save_odd module bound by ``import save_odd.x as m`` or ``from save_odd import x``.

    Example:
        >>> crossings("from save_odd.engine.native import _x", "save_odd.engine.check")
        ['line 1: save_odd.engine.native._x']
    """
    tree = ast.parse(source)
    found: list[str] = []
    modules: dict[str, str] = {}  # local name -> save_odd module it is bound to
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            origin = _absolute(node, importer, is_package)
            if origin != "save_odd" and not origin.startswith("save_odd."):
                continue
            for alias in node.names:
                if _private(alias.name) and origin != importer:
                    found.append(f"line {node.lineno}: {origin}.{alias.name}")
                elif _is_module(f"{origin}.{alias.name}"):
                    modules[alias.asname or alias.name] = f"{origin}.{alias.name}"
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("save_odd") and alias.asname:
                    modules[alias.asname] = alias.name
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in modules
            and _private(node.attr)
            and modules[node.value.id] != importer
        ):
            found.append(f"line {node.lineno}: {modules[node.value.id]}.{node.attr}")
    return found


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from save_odd.engine.native import _products", ["save_odd.engine.native._products"]),
        ("from .native import _workers, prepared_matrix", ["save_odd.engine.native._workers"]),
        ("from ..scg.model import _make_absorbing", ["save_odd.scg.model._make_absorbing"]),
        (
            "import save_odd.engine.native as nat\nnat._strategy(1, 2)",
            ["save_odd.engine.native._strategy"],
        ),
        ("from save_odd.engine import native\nnative._pool(1)", ["save_odd.engine.native._pool"]),
        ("from save_odd.cli import ais as _ais", []),  # a public module under a private alias
        ("from save_odd.engine.native import prepared_matrix", []),
        ("from save_odd import __version__", []),
        ("from numpy import _NoValue", []),  # not ours
        ("from save_odd.engine.check import _SinkLabels", []),  # the module itself
    ],
)
def test_the_scan_finds_crossings(source: str, expected: list[str]) -> None:
    found = crossings(source, "save_odd.engine.check")
    assert [f.split(": ", 1)[1] for f in found] == expected


def test_the_package_takes_no_private_name_from_another_module() -> None:
    assert len(PACKAGE_FILES) > 50
    bad = [
        f"{path.relative_to(REPO)} {hit}"
        for path in PACKAGE_FILES
        for hit in crossings(
            path.read_text(encoding="utf-8"), _module_name(path), path.name == "__init__.py"
        )
    ]
    assert bad == []


def test_tests_and_benchmarks_take_no_private_name_from_the_package() -> None:
    assert OTHER_FILES
    bad = [
        f"{path.relative_to(REPO)} {hit}"
        for path in OTHER_FILES
        for hit in crossings(path.read_text(encoding="utf-8"), "tests")
    ]
    assert bad == []
