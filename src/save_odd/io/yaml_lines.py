"""YAML loading that remembers the line of every field, so errors can name it."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

__all__ = ["LocatedYaml", "describe_validation_error", "format_loc", "load_located_yaml"]

FieldPath = tuple[str | int, ...]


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


def _convert(node: yaml.Node, path: FieldPath, lines: dict[FieldPath, int]) -> Any:
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            raw_key = _scalar(key_node)
            key = raw_key if isinstance(raw_key, str) else str(raw_key)
            out[key] = _convert(value_node, (*path, key), lines)
            lines[(*path, key)] = key_node.start_mark.line + 1
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_convert(item, (*path, i), lines) for i, item in enumerate(node.value)]
    return _scalar(node)


def _scalar(node: yaml.Node) -> Any:
    value = yaml.SafeLoader("").construct_object(node, deep=True)
    # YAML 1.1 reads yes/no/on/off as booleans; an ODD value "on" should stay a word.
    if isinstance(value, bool) and str(node.value).lower() not in ("true", "false"):
        return str(node.value)
    return value


def load_located_yaml(text: str, *, source: str = "<string>") -> LocatedYaml:
    """Parse one YAML document keeping line numbers (raises ``yaml.YAMLError``)."""
    node = yaml.compose(text, Loader=yaml.SafeLoader)
    if node is None:
        return LocatedYaml(data=None, lines={}, source=source)
    lines: dict[FieldPath, int] = {}
    data = _convert(node, (), lines)
    return LocatedYaml(data=data, lines=lines, source=source)


def read_located_yaml(path: str | Path) -> LocatedYaml:
    """Read and parse a YAML file keeping line numbers."""
    p = Path(path)
    return load_located_yaml(p.read_text(encoding="utf-8"), source=str(p))
