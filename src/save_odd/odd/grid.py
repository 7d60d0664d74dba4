"""The Situation Coverage Grid as a lazy sequence: situations built on demand, not up front."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from functools import cached_property
from typing import overload

import numpy as np
import numpy.typing as npt

from save_odd.io.memory import require_memory
from save_odd.odd.situation import Situation

__all__ = ["GRID_BYTES", "SituationGrid"]

GRID_BYTES = 25
"""Bytes per grid cell while a grid is built: the keep mask (1), the cell -> index lookup
(8), the situations' cells (8) and ``flatnonzero``'s temporary (8). A grid that would not fit
is refused by this size before numpy allocates (8 attributes of 40 values: 149 TiB)."""


class SituationGrid(Sequence[Situation]):
    """Every valid combination of attribute values, in row-major order, ids ``s1..sN``.

    Only two integer arrays are held (each situation's flat grid cell, and the cell -> index
    lookup); a :class:`Situation` is built when it is indexed or iterated, and lookups by id
    or name are arithmetic, so a grid of a million situations costs a few megabytes.

    Args:
        attributes: Attribute names, in declared order.
        values: Each attribute's values, in declared order.
        exclude: Partial assignments ``{attribute: value}`` whose cells are not situations.

    Example:
        >>> g = SituationGrid(("a", "b"), (("x", "y"), ("u", "v")), [{"a": "x", "b": "u"}])
        >>> len(g), g[0].id, g[0].name, g.index_of("a=y,b=v"), g.index_of("s2")
        (3, 's1', 'a=x,b=v', 2, 1)
    """

    def __init__(
        self,
        attributes: tuple[str, ...],
        values: tuple[tuple[str, ...], ...],
        exclude: Sequence[dict[str, str]] = (),
    ) -> None:
        self.attributes = attributes
        self.values = values
        self.shape = tuple(len(v) for v in values)
        size = math.prod(self.shape)
        shape = " x ".join(map(str, self.shape))
        require_memory(f"a situation grid of {size:,} cells ({shape})", GRID_BYTES * size)
        keep = np.ones(self.shape, dtype=bool)
        position = {a: k for k, a in enumerate(attributes)}
        for entry in exclude:  # each exclusion is a sub-block of the grid: blank it at once
            block: list[int | slice] = [slice(None)] * len(attributes)
            for attr, value in entry.items():
                k = position[attr]
                block[k] = values[k].index(value)
            keep[tuple(block)] = False
        self.cells: npt.NDArray[np.int64] = np.flatnonzero(keep.reshape(-1)).astype(np.int64)
        self.lookup: npt.NDArray[np.int64] = np.full(size, -1, dtype=np.int64)
        self.lookup[self.cells] = np.arange(self.cells.size, dtype=np.int64)
        self.cells.setflags(write=False)
        self.lookup.setflags(write=False)
        self._value_index = [{v: i for i, v in enumerate(vs)} for vs in values]

    # -- the sequence -----------------------------------------------------------------------
    def __len__(self) -> int:
        return int(self.cells.size)

    @overload
    def __getitem__(self, index: int) -> Situation: ...

    @overload
    def __getitem__(self, index: slice) -> tuple[Situation, ...]: ...

    def __getitem__(self, index: int | slice) -> Situation | tuple[Situation, ...]:
        if isinstance(index, slice):
            return tuple(self._build(i) for i in range(*index.indices(len(self))))
        i = int(index)
        n = len(self)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError(f"situation index {index} out of range for {n} situations")
        return self._build(i)

    def __iter__(self) -> Iterator[Situation]:
        for i in range(len(self)):
            yield self._build(i)

    def __contains__(self, item: object) -> bool:
        if not isinstance(item, Situation):
            return False
        return 0 <= item.index < len(self) and self._build(item.index) == item

    def __eq__(self, other: object) -> bool:
        if isinstance(other, SituationGrid):
            return (self.attributes, self.values) == (other.attributes, other.values) and bool(
                np.array_equal(self.cells, other.cells)
            )
        if isinstance(other, tuple | list):
            return len(other) == len(self) and all(a == b for a, b in zip(self, other, strict=True))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]  # mutable-looking sequence semantics, like list

    def __repr__(self) -> str:
        return f"SituationGrid({len(self)} situations of {self.attributes})"

    def _build(self, i: int) -> Situation:
        codes = np.unravel_index(int(self.cells[i]), self.shape)
        vals = tuple(self.values[k][int(c)] for k, c in enumerate(codes))
        return Situation(f"s{i + 1}", i, self.attributes, vals)

    # -- vectorised views -------------------------------------------------------------------
    @cached_property
    def codes(self) -> npt.NDArray[np.int64]:
        """(situations x attributes) value index of each attribute (read-only)."""
        if not self.attributes:
            return np.zeros((len(self), 0), dtype=np.int64)
        out = np.stack(np.unravel_index(self.cells, self.shape), axis=1).astype(np.int64)
        out.setflags(write=False)
        return out

    def ids(self) -> list[str]:
        """Every situation id ``s1..sN``, in order, without building a Situation."""
        return list(map("s{}".format, range(1, len(self) + 1)))

    def names(self) -> list[str]:
        """Every situation name ``attr=value,...``, in order, without building a Situation."""
        if not self.attributes:
            return [""] * len(self)
        words = [
            [f"{a}={v}" for v in vs] for a, vs in zip(self.attributes, self.values, strict=True)
        ]
        full = words[0]
        for level in words[1:]:  # row-major: the last attribute varies fastest
            full = [f"{head},{tail}" for head in full for tail in level]
        if len(self) == len(full):
            return full
        return [full[c] for c in self.cells.tolist()]

    # -- lookup -----------------------------------------------------------------------------
    def index_of(self, key: str) -> int:
        """The index of a situation by id (``s3``) or name (``a=x,b=v``); -1 when none."""
        digits = key[1:]
        if key[:1] == "s" and digits.isascii() and digits.isdigit() and digits[:1] != "0":
            i = int(digits) - 1
            if i < len(self):
                return i
        parts = key.split(",")
        if len(parts) != len(self.attributes):
            return -1
        flat = 0
        for k, (attr, part) in enumerate(zip(self.attributes, parts, strict=True)):
            name, eq, value = part.partition("=")
            code = self._value_index[k].get(value, -1) if eq and name == attr else -1
            if code < 0:
                return -1
            flat = flat * self.shape[k] + code
        return int(self.lookup[flat])
