"""YAML loading that remembers the line of every field, so errors can name it."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from save_odd.errors import SaveOddError
from save_odd.io.text import read_text

__all__ = [
    "MAX_YAML_ALIASES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_NODES",
    "LocatedYaml",
    "describe_validation_error",
    "format_loc",
    "load_located_yaml",
    "read_located_yaml",
]

FieldPath = tuple[str | int, ...]

MAX_YAML_DEPTH = 64
"""Deepest nesting of a YAML document, aliases expanded (our files need about 6)."""
MAX_YAML_ALIASES = 100
"""Most aliases (``*name``) one YAML document may use."""
MAX_YAML_NODES = 200_000
"""Most nodes of a YAML document once its aliases are expanded (a billion laughs has 10^9)."""


@dataclass(frozen=True)
class LocatedYaml:
    """A parsed YAML document with the 1-based line of each field path."""

    data: Any
    lines: dict[FieldPath, int] = field(default_factory=dict)
    source: str = "<string>"

    def line_of(self, path: Sequence[str | int]) -> int | None:
        """Line of the deepest known prefix of ``path`` (None if unknown)."""
        p = tuple(path)
        while p:
            if p in self.lines:
                return self.lines[p]
            p = p[:-1]
        return self.lines.get(())


def format_loc(path: Sequence[str | int]) -> str:
    """Render a field path like ``attributes[2].bins.edges``."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out or "<document>"


def describe_validation_error(located: LocatedYaml, exc: ValidationError) -> str:
    """One line for a pydantic error on a located document: ``file, line N, field: message``."""
    err = exc.errors()[0]
    loc = [p for p in err["loc"] if isinstance(p, str | int)]
    line = located.line_of(loc)
    where = f"{located.source}, line {line}" if line else located.source
    msg = err["msg"].removeprefix("Value error, ")
    more = f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
    return f"{where}, {format_loc(loc)}: {msg}{more}"


class _BoundedLoader(yaml.SafeLoader):
    """PyYAML's safe composer with a nesting bound and an alias budget."""

    max_depth = MAX_YAML_DEPTH
    max_aliases = MAX_YAML_ALIASES

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self.depth = 0
        self.aliases = 0

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node:
        event = self.peek_event()  # type: ignore[no-untyped-call]
        line = event.start_mark.line + 1
        if isinstance(event, yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > self.max_aliases:
                raise _YamlBound(
                    f"line {line}: more than {self.max_aliases} aliases (*name), the limit"
                )
            return super().compose_node(parent, index)
        self.depth += 1
        try:
            if self.depth > self.max_depth:
                raise _YamlBound(f"line {line}: nested deeper than the limit of {self.max_depth}")
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1


class _YamlBound(Exception):
    """A YAML document exceeds a size bound (raised inside the loader, reported with the file)."""


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _check_expansion(root: yaml.Node, max_depth: int, max_nodes: int) -> None:
    """Refuse documents whose aliases expand past the bounds, or refer to themselves."""
    known: dict[int, tuple[int, int]] = {}  # id -> (expanded nodes, height)
    open_nodes: set[int] = set()

    def visit(node: yaml.Node, depth: int) -> tuple[int, int]:
        key = id(node)
        line = node.start_mark.line + 1
        if key in known:
            size, height = known[key]
        elif key in open_nodes:
            raise _YamlBound(f"line {line}: an alias refers to a node that contains it")
        else:
            open_nodes.add(key)
            size, height = 1, 1
            for child in _children(node):
                child_size, child_height = visit(child, depth + 1)
                size += child_size
                height = max(height, child_height + 1)
                if size > max_nodes:
                    break
            open_nodes.discard(key)
            known[key] = (size, height)
        if depth + height - 1 > max_depth:
            raise _YamlBound(
                f"line {line}: aliases nest the document deeper than the limit of {max_depth}"
            )
        if size > max_nodes:
            raise _YamlBound(
                f"line {line}: aliases expand the document past the limit of {max_nodes} nodes"
            )
        return size, height

    visit(root, 1)


def _convert(node: yaml.Node, path: FieldPath, lines: dict[FieldPath, int], source: str) -> Any:
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            raw_key = _scalar(key_node)
            key = raw_key if isinstance(raw_key, str) else str(raw_key)
            if key in out:
                raise _YamlBound(
                    f"line {key_node.start_mark.line + 1}, {format_loc((*path, key))}: "
                    "key given twice"
                )
            out[key] = _convert(value_node, (*path, key), lines, source)
            lines[(*path, key)] = key_node.start_mark.line + 1
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_convert(item, (*path, i), lines, source) for i, item in enumerate(node.value)]
    return _scalar(node)


def _scalar(node: yaml.Node) -> Any:
    try:
        value = yaml.SafeLoader("").construct_object(node, deep=True)
    except (ValueError, TypeError, AttributeError, OverflowError):  # PyYAML's own slips
        raise _YamlBound(
            f"line {node.start_mark.line + 1}: cannot read the value tagged {node.tag}"
        ) from None
    # YAML 1.1 reads yes/no/on/off as booleans; an ODD value "on" should stay a word.
    if isinstance(value, bool) and str(node.value).lower() not in ("true", "false"):
        return str(node.value)
    return value


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """PyYAML's multi-line message as ``, line L: not valid YAML at column C (problem)``."""
    if isinstance(exc, yaml.reader.ReaderError):
        return (
            f", character {exc.position + 1}: not valid YAML "
            f"({exc.reason}: code point {exc.character!r})"
        )
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    problem = getattr(exc, "problem", None) or getattr(exc, "context", None) or str(exc)
    problem = " ".join(str(problem).split())
    if mark is None:
        return f": not valid YAML ({problem})"
    return f", line {mark.line + 1}: not valid YAML at column {mark.column + 1} ({problem})"


def load_located_yaml(
    text: str,
    *,
    source: str = "<string>",
    error: type[SaveOddError] = SaveOddError,
    max_depth: int = MAX_YAML_DEPTH,
    max_aliases: int = MAX_YAML_ALIASES,
    max_nodes: int = MAX_YAML_NODES,
) -> LocatedYaml:
    """Parse one YAML document keeping line numbers, within bounds on size.

    Args:
        text: The YAML text.
        source: The file, as named in messages.
        error: The exception raised for text that is not YAML or exceeds a bound.
        max_depth: Deepest nesting of mappings and sequences, aliases expanded.
        max_aliases: Most aliases (``*name``) in the document.
        max_nodes: Most nodes of the document with its aliases expanded.

    Returns:
        The data with the line of every field.

    Raises:
        SaveOddError: (of class ``error``) One line naming the source, line and column.
    """
    loader_class = type(
        "_Loader", (_BoundedLoader,), {"max_depth": max_depth, "max_aliases": max_aliases}
    )
    lines: dict[FieldPath, int] = {}
    try:
        loader = loader_class(text)
        try:
            node = loader.get_single_node()
        finally:
            loader.dispose()
        if node is None:
            return LocatedYaml(data=None, lines={}, source=source)
        _check_expansion(node, max_depth, max_nodes)
        data = _convert(node, (), lines, source)
    except _YamlBound as exc:
        raise error(f"{source}, {exc}") from None
    except yaml.YAMLError as exc:
        raise error(f"{source}{_yaml_problem(exc)}") from None
    return LocatedYaml(data=data, lines=lines, source=source)


def read_located_yaml(
    path: str | Path,
    *,
    what: str = "YAML file",
    error: type[SaveOddError] = SaveOddError,
) -> LocatedYaml:
    """Read and parse a YAML file keeping line numbers (UTF-8, or UTF-16/32 with a BOM).

    Raises:
        SaveOddError: (of class ``error``) The file cannot be read, is not text or not YAML.
    """
    p = Path(path)
    text = read_text(p, what=what, error=error, utf16_32=True)
    return load_located_yaml(text, source=str(p), error=error)
