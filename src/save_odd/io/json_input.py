"""JSON from user files: bounded nesting, and every problem one line naming file and line."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from save_odd.errors import SaveOddError
from save_odd.io.bounded import CONFIG_LIMIT
from save_odd.io.text import read_text

__all__ = ["MAX_JSON_DEPTH", "json_depth", "load_json", "read_json_file"]

MAX_JSON_DEPTH = 64
"""Deepest nesting of arrays and objects accepted (our files need 5)."""

_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_NOT_BRACKETS = bytes(b for b in range(256) if b not in b"[]{}")
_STEP = np.zeros(256, dtype=np.int64)
_STEP[list(b"[{")] = 1
_STEP[list(b"]}")] = -1


def json_depth(text: str) -> int:
    """Deepest bracket nesting of JSON text, ignoring brackets inside strings."""
    brackets = _STRING.sub('""', text).encode("utf-8", "replace").translate(None, _NOT_BRACKETS)
    if not brackets:
        return 0
    step = _STEP[np.frombuffer(brackets, dtype=np.uint8)]
    return max(int(np.cumsum(step).max()), 0)


def load_json(
    text: str,
    *,
    source: str,
    error: type[SaveOddError] = SaveOddError,
    max_depth: int = MAX_JSON_DEPTH,
) -> Any:
    """Parse JSON text, refusing nesting deeper than ``max_depth``.

    ``NaN`` and ``Infinity`` parse (as Python's json does); callers check numbers are finite.

    Raises:
        SaveOddError: (of class ``error``) The text is not JSON or is nested too deeply.
    """
    depth = json_depth(text)
    if depth > max_depth:
        raise error(
            f"{source}: JSON nested {depth} levels deep, more than the limit of {max_depth}"
        )
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(
            f"{source}, line {exc.lineno}: not valid JSON at column {exc.colno} ({exc.msg})"
        ) from None
    except RecursionError:  # pragma: no cover - the depth check comes first
        raise error(f"{source}: JSON nested too deeply (limit {max_depth})") from None


def read_json_file(
    path: str | Path,
    *,
    what: str = "JSON file",
    error: type[SaveOddError] = SaveOddError,
    max_depth: int = MAX_JSON_DEPTH,
    limit: int = CONFIG_LIMIT,
) -> Any:
    """Read a UTF-8 JSON file of at most ``limit`` bytes with :func:`load_json`.

    Errors name the file; a device, FIFO or larger file is refused before it is read.
    """
    text = read_text(path, what=what, error=error, limit=limit)
    return load_json(text, source=str(Path(path)), error=error, max_depth=max_depth)
