"""The library raises its own errors: no base ``SaveOddError`` and no bare built-in errors."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import save_odd
from save_odd import errors

PACKAGE = Path(save_odd.__file__).parent

BARE = ("ValueError", "TypeError", "RuntimeError")
"""Built-in errors a public function must not raise for bad input or a bad argument."""

PYDANTIC_VALIDATORS = ("field_validator", "model_validator")
"""Decorators whose function must raise ValueError: pydantic turns it into a ValidationError."""

PYDANTIC_WRAPPERS = ("AfterValidator", "BeforeValidator", "PlainValidator", "WrapValidator")
"""Annotations whose function argument must raise ValueError, as above."""

ALLOWED: dict[tuple[str, str], str] = {
    ("cli/common.py", "with_options"): "a programming error at import: like a bad keyword",
    ("io/numbers.py", "Limits.__call__"): "a pydantic AfterValidator: must raise ValueError",
    ("maritime/scenario.py", "_check_range"): "called only by the scenario's field validators",
    ("maritime/ais/nmea.py", "unix_seconds"): "a float()-like conversion; the reader reports it",
    ("maritime/ais/nmea.py", "_in_range"): "caught by the sentence reader, reported per line",
    ("maritime/ais/nmea.py", "_number_time"): "caught by the sentence reader, reported per line",
    ("maritime/ais/nmea.py", "_stamp_time"): "caught by the sentence reader, reported per line",
    ("maritime/ais/nmea.py", "_gatehouse_time"): "caught by the sentence reader, reported per line",
    ("pctl/evaluate.py", "state_mask"): "an invariant: the AST has no other state formulas",
    ("pctl/evaluate.py", "until_form"): "an invariant: every caller handles X before calling it",
    ("scg/states.py", "GridStates.index"): "the Sequence protocol: x not in it is a ValueError",
}
"""``(module, function)`` -> why a bare built-in error is right there (keep this short)."""


def _name(node: ast.expr) -> str | None:
    """The name a ``raise`` raises: ``X`` for ``raise X(...)`` and ``raise X``."""
    if isinstance(node, ast.Call):
        node = node.func
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return node.attr
    return None


def _decorator(node: ast.expr) -> str | None:
    return _name(node)


def _wrapped(tree: ast.Module) -> set[str]:
    """Names of the functions a module passes to pydantic's ``AfterValidator`` and kin."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and _name(node.func) in PYDANTIC_WRAPPERS:
            names |= {a.id for a in node.args if isinstance(a, ast.Name)}
    return names


def raises(path: Path) -> list[tuple[str, str, int, bool]]:
    """``(function, error, line, in_validator)`` for every ``raise`` of a name in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    wrapped = _wrapped(tree)
    found: list[tuple[str, str, int, bool]] = []

    def visit(node: ast.AST, scope: list[str], validator: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                decorated = any(_decorator(d) in PYDANTIC_VALIDATORS for d in child.decorator_list)
                inner = validator or decorated or (not scope and child.name in wrapped)
                visit(child, [*scope, child.name], inner)
            elif isinstance(child, ast.ClassDef):
                visit(child, [*scope, child.name], validator)
            else:
                if isinstance(child, ast.Raise) and child.exc is not None:
                    name = _name(child.exc)
                    if name is not None:
                        found.append((".".join(scope), name, child.lineno, validator))
                visit(child, scope, validator)

    visit(tree, [], False)
    return found


def _sources() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def test_the_scan_sees_the_package() -> None:
    assert len(_sources()) > 50
    assert any(e == "OptionError" for p in _sources() for _, e, _, _ in raises(p))


def test_no_raise_of_the_base_class() -> None:
    bad = [
        f"{p.relative_to(PACKAGE)}:{line} {fn}"
        for p in _sources()
        for fn, name, line, _ in raises(p)
        if name == "SaveOddError"
    ]
    assert bad == [], "raise a subclass of SaveOddError that says what went wrong"


def test_no_bare_builtin_errors_outside_the_allow_list() -> None:
    bad = []
    for p in _sources():
        rel = p.relative_to(PACKAGE).as_posix()
        for fn, name, line, validator in raises(p):
            if name in BARE and not validator and (rel, fn) not in ALLOWED:
                bad.append(f"{rel}:{line} {fn} raises {name}")
    assert bad == [], "raise a save_odd.errors class (OptionError is also a ValueError)"


def test_the_allow_list_is_current() -> None:
    """Every allowed function exists and still raises a bare built-in error."""
    for rel, fn in ALLOWED:
        names = {name for f, name, _, _ in raises(PACKAGE / rel) if f == fn}
        assert names & set(BARE), f"{rel} {fn}: drop it from ALLOWED"


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("def f():\n    raise SaveOddError('x')\n", [("f", "SaveOddError", 2, False)]),
        (
            "class C:\n    def m(self):\n        raise ValueError\n",
            [("C.m", "ValueError", 3, False)],
        ),
        (
            "@field_validator('a')\ndef v(cls, x):\n    raise ValueError('x')\n",
            [("v", "ValueError", 3, True)],
        ),
        (
            "def g(x):\n    raise TypeError('x')\nT = Annotated[int, AfterValidator(g)]\n",
            [("g", "TypeError", 2, True)],
        ),
        ("def h():\n    raise errors.OptionError('x')\n", [("h", "OptionError", 2, False)]),
        ("def k():\n    try:\n        pass\n    except OSError:\n        raise\n", []),
    ],
)
def test_the_scan_finds_raises(tmp_path: Path, source: str, expected: list[object]) -> None:
    path = tmp_path / "m.py"
    path.write_text(source, encoding="utf-8")
    assert raises(path) == expected


def test_every_error_is_in_the_tree_and_all() -> None:
    tree = errors.__doc__ or ""
    classes = [
        name
        for name, obj in vars(errors).items()
        if isinstance(obj, type) and issubclass(obj, errors.SaveOddError)
    ]
    assert sorted(classes) == sorted(errors.__all__)
    for name in classes:
        assert re.search(rf"^\s*(?:[├└]── )?{name}\b", tree, re.MULTILINE), name
        assert (getattr(errors, name).__doc__ or "").strip(), name


@pytest.mark.parametrize("name", ["OptionError", "FormulaError"])
def test_argument_errors_are_also_value_errors(name: str) -> None:
    cls = getattr(errors, name)
    assert issubclass(cls, errors.SaveOddError) and issubclass(cls, ValueError)
