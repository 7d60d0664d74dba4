"""State names computed from the ODD's grid: a million situations hold no million strings."""

from __future__ import annotations

import operator
import sys
from collections.abc import Container, Iterator, Mapping, Sequence
from typing import Any, Literal, overload

import numpy as np

from save_odd.errors import OptionError
from save_odd.odd.grid import SituationGrid

__all__ = [
    "GridStates",
    "StateIndex",
    "Which",
    "chained",
    "fast_members",
    "frozen",
    "on_grid",
    "positions",
    "repeated",
]

Which = Literal["id", "name"]
"""What a :class:`GridStates` lists of each situation: its id ``sK`` or its name ``a=x,...``."""

_CHUNK = 1 << 15
"""Situations named per step when iterating (bounds the memory of a pass over the grid)."""


class GridStates(Sequence[str]):
    """Each situation's id (or name) of a grid, in grid order, then explicit extra states.

    Behaves as the tuple of those strings (equality and hash with tuples, slices are tuples,
    ``+ tuple`` keeps the lazy form) but holds only the grid, whose two integer arrays it
    shares with the ODD: a string is made when read, and ``in`` / ``index`` are arithmetic.

    Args:
        grid: The Situation Coverage Grid (an :attr:`ODD.grid <save_odd.odd.ODD.grid>`).
        which: ``id`` (``s1..sN``) or ``name`` (``attr=value,...``).
        tail: States after the situations (the failures), listed.

    Example:
        >>> g = SituationGrid(("a", "b"), (("x", "y"), ("u", "v")), [{"a": "x", "b": "u"}])
        >>> s = GridStates(g, "name") + ("f1",)
        >>> len(s), s[0], s[-1], s.index("a=y,b=v"), s == ("a=x,b=v", "a=y,b=u", "a=y,b=v", "f1")
        (4, 'a=x,b=v', 'f1', 2, True)
    """

    __slots__ = ("_hash", "_tail_at", "_words", "grid", "tail", "which")

    def __init__(self, grid: SituationGrid, which: Which = "id", tail: Sequence[str] = ()) -> None:
        if which not in ("id", "name"):
            raise OptionError(f"which must be 'id' or 'name', got {which!r}")
        self.grid = grid
        self.which: Which = which
        self.tail = tuple(tail)
        self._hash: int | None = None
        self._tail_at: dict[str, int] | None = None
        self._words: list[list[str]] | None = None

    # -- the sequence -------------------------------------------------------------------------
    @property
    def n_grid(self) -> int:
        """How many items are the grid's (the rest are :attr:`tail`)."""
        return len(self.grid)

    def __len__(self) -> int:
        return len(self.grid) + len(self.tail)

    @overload
    def __getitem__(self, index: int) -> str: ...

    @overload
    def __getitem__(self, index: slice) -> tuple[str, ...]: ...

    def __getitem__(self, index: int | slice) -> str | tuple[str, ...]:
        if isinstance(index, slice):
            return tuple(self._item(i) for i in range(*index.indices(len(self))))
        i = operator.index(index)  # a TypeError for a non-integer, as a tuple's
        n = len(self)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError("tuple index out of range")
        return self._item(i)

    def __iter__(self) -> Iterator[str]:
        n = len(self.grid)
        if self.which == "id":
            yield from map("s{}".format, range(1, n + 1))
        else:
            for lo in range(0, n, _CHUNK):
                yield from self._names(lo, min(n, lo + _CHUNK))
        yield from self.tail

    def __reversed__(self) -> Iterator[str]:
        for i in range(len(self) - 1, -1, -1):
            yield self._item(i)

    def __contains__(self, item: object) -> bool:
        return isinstance(item, str) and (self.position(item) >= 0 or item in self.tail)

    def index(self, value: Any, start: int = 0, stop: int = sys.maxsize) -> int:
        """First position of ``value`` in ``[start, stop)``; ValueError when none (as a tuple)."""
        lo, hi, _ = slice(start, stop).indices(len(self))
        if isinstance(value, str):
            i = self.position(value)
            if i >= 0 and lo <= i < hi:
                return i
            n = len(self.grid)
            for j in range(max(lo, n), hi):
                if self.tail[j - n] == value:
                    return j
        raise ValueError("tuple.index(x): x not in tuple")

    def count(self, value: Any) -> int:
        """How many times ``value`` occurs (a grid item at most once, then the tail's)."""
        if not isinstance(value, str):
            return 0
        return int(self.position(value) >= 0) + self.tail.count(value)

    # -- lookup by arithmetic -----------------------------------------------------------------
    def position(self, key: str) -> int:
        """The index of a grid item ``key`` (id or name, as :attr:`which`); -1 when none."""
        i = self.grid.index_of(key)
        return i if i >= 0 and self._item(i) == key else -1

    def tail_position(self, key: str) -> int:
        """The index of ``key`` among the whole sequence's tail items (first one); -1 if none."""
        if self._tail_at is None:
            at: dict[str, int] = {}
            for j, s in enumerate(self.tail):
                at.setdefault(s, len(self.grid) + j)
            self._tail_at = at
        return self._tail_at.get(key, -1)

    def matches(self, items: Sequence[str]) -> bool:
        """Whether ``items`` (any sequence) lists the same strings in the same order."""
        if isinstance(items, GridStates) and self._same_as(items):
            return True
        if len(items) != len(self):
            return False
        return all(a == b for a, b in zip(self, items, strict=True))

    def _same_as(self, other: GridStates) -> bool:
        """Equal by construction: same kind, size and tail, and (for names) the same grid."""
        if (self.which, len(self.grid), self.tail) != (other.which, len(other.grid), other.tail):
            return False
        return self.which == "id" or self.grid is other.grid or self.grid == other.grid

    def is_grid_of(self, grid: SituationGrid, which: Which) -> bool:
        """Whether this is exactly ``grid``'s ids (or names), with no tail."""
        return not self.tail and self.which == which and self.matches(GridStates(grid, which))

    # -- a tuple's protocol -------------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if isinstance(other, GridStates | tuple):
            return self.matches(other)
        return NotImplemented

    def __hash__(self) -> int:
        if self._hash is None:  # the tuple's hash, so equal tuples and grids hash alike
            self._hash = hash(tuple(self))
        return self._hash

    def __add__(self, other: object) -> GridStates:
        if isinstance(other, tuple):
            return GridStates(self.grid, self.which, self.tail + other)
        return NotImplemented

    def __radd__(self, other: object) -> tuple[str, ...]:
        if isinstance(other, tuple):
            return other + tuple(self)
        return NotImplemented

    def __repr__(self) -> str:
        tail = f" + {self.tail!r}" if self.tail else ""
        return f"GridStates({len(self.grid):,} situation {self.which}s{tail})"

    def __reduce__(self) -> tuple[Any, ...]:
        return (GridStates, (self.grid, self.which, self.tail))

    # -- making the strings -------------------------------------------------------------------
    def _item(self, i: int) -> str:
        n = len(self.grid)
        if i >= n:
            return self.tail[i - n]
        if self.which == "id":
            return f"s{i + 1}"
        words = self._attribute_words()
        if not words:
            return ""
        cell = int(self.grid.cells[i])
        parts = []
        for k in range(len(words) - 1, -1, -1):
            cell, code = divmod(cell, self.grid.shape[k])
            parts.append(words[k][code])
        return ",".join(reversed(parts))

    def _names(self, lo: int, hi: int) -> list[str]:
        words = self._attribute_words()
        if not words:
            return [""] * (hi - lo)
        codes = np.unravel_index(self.grid.cells[lo:hi], self.grid.shape)
        columns = [[w[c] for c in col.tolist()] for w, col in zip(words, codes, strict=True)]
        return list(map(",".join, zip(*columns, strict=True)))

    def _attribute_words(self) -> list[list[str]]:
        if self._words is None:
            g = self.grid
            self._words = [
                [f"{a}={v}" for v in vs] for a, vs in zip(g.attributes, g.values, strict=True)
            ]
        return self._words


def on_grid(items: Sequence[str], grid: SituationGrid | None, which: Which) -> Sequence[str]:
    """``items`` as the grid's lazy ids (or names) when it lists exactly those, else a tuple.

    A :class:`GridStates` is kept as it is; a list or tuple equal to the grid's is replaced
    (checked item by item, stopping at the first difference).
    """
    if isinstance(items, GridStates):
        return items
    if grid is not None and len(items) == len(grid):
        lazy = GridStates(grid, which)
        if lazy.matches(items):
            return lazy
    return items if isinstance(items, tuple) else tuple(items)


def chained(head: Sequence[str], tail: tuple[str, ...]) -> Sequence[str]:
    """``head`` then ``tail``: lazy when ``head`` is, else a tuple."""
    return head + tail if isinstance(head, GridStates) else tuple(head) + tail


def frozen(items: Sequence[str]) -> Sequence[str]:
    """``items`` as an immutable sequence: a tuple or the lazy form as it is, else a tuple."""
    return items if isinstance(items, tuple | GridStates) else tuple(items)


def positions(items: Sequence[str]) -> Mapping[str, int]:
    """Item -> index: by arithmetic for the lazy form (no dict of N ids), else a dict."""
    if isinstance(items, GridStates):
        return StateIndex(items, ())
    return {s: i for i, s in enumerate(items)}


def fast_members(items: Sequence[str]) -> Container[str]:
    """Something to test membership in ``items`` in O(1): the lazy form itself, or a set."""
    return items if isinstance(items, GridStates) else frozenset(items)


def repeated(items: Sequence[str]) -> list[str]:
    """The strings listed more than once, sorted (a grid's own items never repeat)."""
    listed = items.tail if isinstance(items, GridStates) else items
    counted: dict[str, int] = {}
    for s in listed:
        counted[s] = counted.get(s, 0) + 1
    if isinstance(items, GridStates):  # a tail item that is also a grid item is repeated too
        return sorted(s for s, c in counted.items() if c > 1 or items.position(s) >= 0)
    return sorted(s for s, c in counted.items() if c > 1)


class StateIndex(Mapping[str, int]):
    """A model's index of states by id, failure name or situation name, without a dict of all.

    The lazy parts are looked up by arithmetic on their grid, the listed ones in a dict made
    the first time. As the model's explicit dict: state ids first, then situation names.

    Args:
        states: Situations then failures.
        names: Situation names, one per situation.
    """

    def __init__(self, states: Sequence[str], names: Sequence[str]) -> None:
        self._states, self._names = states, names
        self._listed: dict[str, int] | None = None

    def _find(self, items: Sequence[str], key: str) -> int:
        if isinstance(items, GridStates):
            i = items.position(key)
            return i if i >= 0 else items.tail_position(key)
        return -1

    def _dict(self) -> dict[str, int]:
        if self._listed is None:
            out: dict[str, int] = {}
            if not isinstance(self._states, GridStates):
                out = {s: i for i, s in enumerate(self._states)}
            if not isinstance(self._names, GridStates):
                for i, name in enumerate(self._names):
                    out.setdefault(name, i)
            self._listed = out
        return self._listed

    def __getitem__(self, key: str) -> int:
        i = self._find(self._states, key)
        if i < 0 and not isinstance(self._states, GridStates):
            i = self._dict().get(key, -1)
        if i < 0:
            i = self._find(self._names, key)
        if i < 0 and not isinstance(self._names, GridStates):
            i = self._dict().get(key, -1)
        if i < 0:
            raise KeyError(key)
        return i

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str) and self.get(key) is not None

    def __iter__(self) -> Iterator[str]:
        yield from self._states
        for i, name in enumerate(self._names):
            if self[name] == i and (self._states[i] != name):
                yield name

    def __len__(self) -> int:
        return sum(1 for _ in self)
