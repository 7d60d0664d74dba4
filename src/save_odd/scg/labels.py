"""Label masks of a model, and label names as identifiers PRISM's and Storm's properties take.

A situation's single-state mask is made on demand, never held for every situation.
"""

from __future__ import annotations

import re
from collections.abc import Container, Iterable, Iterator, Mapping, Sequence

import numpy as np
import numpy.typing as npt

__all__ = ["LabelMasks", "identifiers_of", "label_identifiers"]

_IDENTIFIERS = re.compile(r"(?:[A-Za-z_][A-Za-z0-9_]*\n)*")


def label_identifiers(names: Iterable[str], taken: Container[str] = ()) -> dict[str, str]:
    """Map label names to PRISM-safe identifiers (``ttc=short`` → ``ttc_short``), kept unique.

    Args:
        names: Our label names.
        taken: Identifiers already in use (e.g. the situation ids), never given out.

    Returns:
        Name → identifier, in the given order.

    Example:
        >>> label_identifiers(["f1", "ttc=short", "ttc_short"])
        {'f1': 'f1', 'ttc=short': 'ttc_short', 'ttc_short': 'ttc_short_2'}
    """
    out: dict[str, str] = {}
    used: set[str] = set()
    for name in names:
        ident = re.sub(r"[^A-Za-z0-9_]", "_", name) or "label"
        if ident[0].isdigit():
            ident = "l_" + ident
        if ident in ("init", "deadlock"):
            ident += "_label"
        base, count = ident, 1
        while ident in used or (ident != name and ident in taken):
            count += 1
            ident = f"{base}_{count}"
        used.add(ident)
        out[name] = ident
    return out


def identifiers_of(names: Sequence[str]) -> list[str]:
    """Names as identifiers, as :func:`label_identifiers` makes them, fast when they already are.

    A million situation ids ``s1..sN`` are checked by one regular-expression pass over their
    joined text, not one substitution each.

    Example:
        >>> identifiers_of(["s1", "s2"]), identifiers_of(["a=b", "init"])
        (['s1', 's2'], ['a_b', 'init_label'])
    """
    listed = list(names)
    joined = "\n".join(listed) + "\n" if listed else ""
    if _IDENTIFIERS.fullmatch(joined) and "init" not in listed and "deadlock" not in listed:
        return listed
    mapping = label_identifiers(listed)
    return [mapping[n] for n in listed]


class LabelMasks(Mapping[str, npt.NDArray[np.bool_]]):
    """Label masks: named ones held, a situation id's single-state mask made when read.

    Iterates as the named labels before the situations (``head``), the situation ids, then
    the rest (``tail``), so a big model never holds states-squared booleans.
    """

    def __init__(
        self,
        head: dict[str, npt.NDArray[np.bool_]],
        situations: Sequence[str],
        index: Mapping[str, int],
        tail: dict[str, npt.NDArray[np.bool_]],
        n_states: int,
    ) -> None:
        self._head, self._tail = head, tail
        self._situations, self._position, self._n = situations, index, n_states

    @property
    def named(self) -> tuple[str, ...]:
        """Every label but the situation ids."""
        return (*self._head, *self._tail)

    def _situation(self, key: str) -> int | None:
        i = self._position.get(key)
        if i is None or i >= len(self._situations) or self._situations[i] != key:
            return None
        return i

    def __getitem__(self, key: str) -> npt.NDArray[np.bool_]:
        if key in self._head:
            return self._head[key]
        if key in self._tail:
            return self._tail[key]
        i = self._situation(key)
        if i is None:
            raise KeyError(key)
        out = np.zeros(self._n, dtype=bool)
        out[i] = True
        return out

    def __contains__(self, key: object) -> bool:
        if not isinstance(key, str):
            return False
        return key in self._head or key in self._tail or self._situation(key) is not None

    def __iter__(self) -> Iterator[str]:
        yield from self._head
        yield from self._situations
        yield from self._tail

    def __len__(self) -> int:
        return len(self._head) + len(self._situations) + len(self._tail)
