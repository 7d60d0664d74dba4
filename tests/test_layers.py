"""The layers: each imports only those below it, and the library below the domains none of them.

Every module under ``src/save_odd`` is parsed with ``ast`` (no import runs), its imports
resolved (relative ones included, ``TYPE_CHECKING`` ones and those inside functions too) and
compared by layer::

    io + odd  <  scg  <  pctl + engine  <  analysis  <  runtime  <  service  <  domain
              <  maritime, driving  <  experiments, report, cli

Inside every area, no cycle of files: a module that imports another (at any depth) is not
imported back by it, directly or through others.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import save_odd

ROOT = Path(save_odd.__file__).resolve().parent
FILES = sorted(ROOT.rglob("*.py"))

LAYERS: dict[str, int] = {
    "errors": 0,
    "lazy": 0,
    "io": 0,
    "odd": 0,
    "scg": 1,
    "pctl": 2,
    "engine": 2,
    "analysis": 3,
    "runtime": 4,
    "service": 5,
    "domain": 6,
    "maritime": 7,
    "driving": 7,
    "experiments": 8,
    "report": 8,
    "cli": 8,
}
"""First part of a module's name under ``save_odd`` -> its layer (higher imports lower)."""

DOMAINS = ("maritime", "driving")
GENERIC = ("odd", "scg", "engine", "analysis", "runtime", "domain")
"""What must never import a domain (whatever the layer numbers say)."""


def module_name(path: Path) -> str:
    """``save_odd.x.y`` of a file under the package."""
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def area(module: str) -> str | None:
    """The first part under ``save_odd`` (None: the package itself, the public facade)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "save_odd" else None


def imported(source: str, importer: str, is_package: bool) -> list[tuple[int, str]]:
    """``(line, module)`` of every ``save_odd`` module ``source`` imports, at any depth.

    ``from save_odd.x import y`` counts as ``save_odd.x.y`` (a module or a name in it: the
    area is the same); ``from save_odd import x`` as ``save_odd.x``.

    Example:
        >>> imported("from ..scg import AugmentedSCG", "save_odd.engine.check", False)
        [(1, 'save_odd.scg.AugmentedSCG')]
    """
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names if a.name.startswith("save_odd")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = importer.split(".")
                base = base if is_package else base[:-1]
                base = base[: len(base) - (node.level - 1)]
                origin = ".".join([*base, node.module] if node.module else base)
            else:
                origin = node.module or ""
            if origin == "save_odd" or origin.startswith("save_odd."):
                found += [(node.lineno, f"{origin}.{a.name}") for a in node.names]
    return found


def layer_violations(text: str, importer: str, is_package: bool, where: str) -> list[str]:
    """Why the imports of ``text`` (module ``importer``) break the layers (empty: they do not)."""
    mine = area(importer)
    if mine is None:  # save_odd/__init__.py: the facade over every layer
        return []
    assert mine in LAYERS, f"{importer}: no layer for save_odd.{mine} (add it to LAYERS)"
    bad = []
    for line, target in imported(text, importer, is_package):
        theirs = area(target)
        if theirs is None or theirs == mine or theirs not in LAYERS:
            continue  # its own area, or a name of the facade (from save_odd import check)
        what = f"{where}:{line} imports {target}"
        if theirs in DOMAINS and (mine in GENERIC or mine in DOMAINS):
            bad.append(f"{what} ({mine} imports no domain)")
        elif LAYERS[theirs] > LAYERS[mine]:
            bad.append(f"{what} (layer {theirs} is above {mine})")
    return bad


def violations(path: Path) -> list[str]:
    """Why the imports of the module at ``path`` break the layers."""
    text = path.read_text(encoding="utf-8")
    where = str(path.relative_to(ROOT.parent))
    return layer_violations(text, module_name(path), path.name == "__init__.py", where)


def test_every_area_has_a_layer() -> None:
    areas = {area(module_name(p)) for p in FILES} - {None}
    assert areas <= set(LAYERS), sorted(areas - set(LAYERS))


def test_no_module_imports_a_higher_layer() -> None:
    bad = [v for p in FILES for v in violations(p)]
    assert bad == [], "\n".join(bad)


@pytest.mark.parametrize(
    ("source", "importer", "expected"),
    [
        ("from save_odd.maritime import MARITIME", "save_odd.runtime.loop", "domain"),
        ("import save_odd.driving.domain", "save_odd.engine.check", "domain"),
        ("from ...maritime import x", "save_odd.domain.study.inner", "domain"),
        ("from save_odd.cli import app", "save_odd.runtime.loop", "above"),
        ("from save_odd.runtime import Knowledge", "save_odd.service.app", None),
        ("from save_odd.driving import DRIVING", "save_odd.maritime.deploy", "domain"),
    ],
)
def test_the_rule_itself(source: str, importer: str, expected: str | None) -> None:
    """The check flags what it should, TYPE_CHECKING imports included."""
    code = f"from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    {source}\n"
    found = layer_violations(code, importer, False, "fake.py")
    if expected is None:
        assert found == []
    else:
        assert len(found) == 1 and expected in found[0] and found[0].startswith("fake.py:3 ")


def test_the_library_loads_no_domain() -> None:
    """Importing every module of runtime, analysis, engine, scg, odd and domain loads none."""
    code = (
        "import importlib, pkgutil, sys\n"
        "for pkg in ('odd', 'scg', 'engine', 'analysis', 'runtime', 'domain'):\n"
        "    p = importlib.import_module('save_odd.' + pkg)\n"
        "    for info in pkgutil.walk_packages(p.__path__, p.__name__ + '.'):\n"
        "        importlib.import_module(info.name)\n"
        "print(sorted(m for m in sys.modules if m.startswith(('save_odd.maritime', "
        "'save_odd.driving'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


MODULES = {module_name(p) for p in FILES}


def _module_of(target: str) -> str:
    """The module an imported name lives in: the longest prefix of ``target`` that is a file."""
    parts = target.split(".")
    for end in range(len(parts), 0, -1):
        if ".".join(parts[:end]) in MODULES:
            return ".".join(parts[:end])
    return target


def import_graph() -> dict[str, set[str]]:
    """Module -> the modules of the same area it imports, at any depth (functions included)."""
    graph: dict[str, set[str]] = {}
    for path in FILES:
        importer = module_name(path)
        text = path.read_text(encoding="utf-8")
        found = imported(text, importer, path.name == "__init__.py")
        graph[importer] = {
            _module_of(t)
            for _, t in found
            if area(_module_of(t)) == area(importer) and _module_of(t) != importer
        }
    return graph


def cycles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected sets of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[frozenset[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            group = []
            while True:
                top = stack.pop()
                group.append(top)
                if top == node:
                    break
            if len(group) > 1:
                found.append(frozenset(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_cycle_finder_itself() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"}}
    assert cycles(graph) == [frozenset("abc")]


def test_no_cycle_of_files_inside_a_package() -> None:
    """No module imports, at any depth (function-level imports too), one that imports it back."""
    found = [sorted(c) for c in cycles(import_graph())]
    assert found == [], "\n".join(" <-> ".join(c) for c in found)


def test_function_level_imports_count() -> None:
    code = "def load():\n    from save_odd.scg.formats import read_scg\n    return read_scg\n"
    assert imported(code, "save_odd.scg.model", False) == [(2, "save_odd.scg.formats.read_scg")]
    found = layer_violations(code.replace("scg.formats", "cli"), "save_odd.engine.x", False, "f")
    assert len(found) == 1 and "above" in found[0]
