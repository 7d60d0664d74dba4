"""Checks of the fields of a foreign encounter file: each problem is one line naming the field."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from save_odd.errors import ScenarioError
from save_odd.io.yaml_lines import format_loc
from save_odd.maritime.encounters.case import DEFAULT_LENGTH_M, MAX_LENGTH_M

__all__ = ["FieldReader"]

Path = tuple[str | int, ...]


@dataclass(frozen=True)
class FieldReader:
    """Reads typed fields out of parsed JSON/YAML and names file, line and field on a problem.

    Attributes:
        source: The file, as named in messages.
        line_of: Line of a field path where the format keeps lines (YAML), else None.
    """

    source: str
    line_of: Callable[[Sequence[str | int]], int | None] = lambda _path: None

    def fail(self, path: Path, problem: str) -> ScenarioError:
        """The error for ``problem`` at ``path`` (raise it)."""
        line = self.line_of(path)
        where = f"{self.source}, line {line}" if line is not None else self.source
        return ScenarioError(f"{where}: {format_loc(path)}: {problem}")

    def get(self, data: Any, path: Path, key: str, *, required: bool = True) -> Any:
        """``data[key]`` of a mapping at ``path`` (None when optional and absent)."""
        if not isinstance(data, dict):
            raise self.fail(path, f"expected a mapping, got {type(data).__name__}")
        if key not in data:
            if required:
                raise self.fail(path, f"missing field {key!r}")
            return None
        return data[key]

    def seq(self, value: Any, path: Path, *, low: int = 0, high: int = 10**6) -> list[Any]:
        """A list of ``low``..``high`` items."""
        if not isinstance(value, list):
            raise self.fail(path, f"expected a list, got {type(value).__name__}")
        if not low <= len(value) <= high:
            raise self.fail(path, f"expected {low} to {high} items, got {len(value)}")
        return value

    def number(
        self, value: Any, path: Path, *, low: float = -math.inf, high: float = math.inf
    ) -> float:
        """A finite number in ``[low, high]``."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(path, f"expected a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v) or not low <= v <= high:
            raise self.fail(path, f"{value!r} is out of range [{low:g}, {high:g}]")
        return v

    def text(self, value: Any, path: Path) -> str:
        """A string (numbers are accepted and written out)."""
        if isinstance(value, str):
            return value
        if isinstance(value, int | float) and not isinstance(value, bool):
            return f"{value:g}"
        raise self.fail(path, f"expected text, got {type(value).__name__}")

    def whole(self, value: Any, path: Path, *, low: int = 0, high: int = 10**9) -> int:
        """A whole number in ``[low, high]`` (MMSI, ids)."""
        if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
            raise self.fail(path, f"expected a whole number in [{low}, {high}], got {value!r}")
        return int(value)

    def length(self, value: Any, path: Path) -> float:
        """A ship's length overall, 1 m to :data:`MAX_LENGTH_M` (None: :data:`DEFAULT_LENGTH_M`)."""
        return (
            DEFAULT_LENGTH_M
            if value is None
            else self.number(value, path, low=1.0, high=MAX_LENGTH_M)
        )
