"""Situation occupancy of traces and its total variation distance between two sources."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pandas as pd

from save_odd.errors import AisError, OptionError
from save_odd.odd import ODD

__all__ = [
    "Occupancy",
    "OccupancyDistance",
    "occupancy",
    "occupancy_distance",
    "total_variation",
]


@dataclass(frozen=True)
class Occupancy:
    """How many own-ship rows fall in each situation of an ODD, and how many out of it.

    Attributes:
        situations: The ODD's situation ids, in its order.
        rows: Rows per situation.
        out_of_odd: Rows outside the ODD (an observation beyond its ``out_of_odd`` ranges).
    """

    situations: tuple[str, ...]
    rows: tuple[int, ...]
    out_of_odd: int

    @property
    def total(self) -> int:
        """All rows, in the ODD or not."""
        return sum(self.rows) + self.out_of_odd

    def shares(self, *, in_odd_only: bool) -> npt.NDArray[np.float64]:
        """Fractions per situation: of the in-ODD rows, or of all rows with out-of-ODD last."""
        counts = np.asarray(self.rows if in_odd_only else (*self.rows, self.out_of_odd), float)
        total = counts.sum()
        return counts / total if total > 0 else counts

    def as_dict(self) -> dict[str, object]:
        """Plain data for JSON: rows and shares per situation, out-of-ODD rows and share."""
        in_odd = self.shares(in_odd_only=True)
        everything = self.shares(in_odd_only=False)
        return {
            "rows": self.total,
            "out_of_odd_rows": self.out_of_odd,
            "out_of_odd_share": float(everything[-1]) if self.total else 0.0,
            "situations": {
                s: {"rows": n, "share_in_odd": float(a), "share_of_all": float(b)}
                for s, n, a, b in zip(self.situations, self.rows, in_odd, everything, strict=False)
            },
        }


def occupancy(traces: pd.DataFrame, odd: ODD) -> Occupancy:
    """The occupancy of ``traces`` (columns the ODD observes: ``count_a``, ``count_b``, ...).

    Each row is classified as ``save-odd ais`` and ``learn`` classify it (the ODD's bins; a
    row beyond an ``out_of_odd`` range counts as out of the ODD).

    Raises:
        AisError: A column the ODD observes is missing.
    """
    observed = [a.bins.observe for a in odd.attributes if a.bins is not None]
    missing = [c for c in observed if c not in traces.columns]
    if missing:
        raise AisError(f"traces lack the columns the ODD {odd.name!r} observes: {missing}")
    idx = odd.classify_columns({c: traces[c].to_numpy() for c in observed}).index
    n = len(odd.situations)
    pos = np.where(idx < 0, n, idx)
    counts = np.bincount(pos, minlength=n + 1)
    return Occupancy(
        situations=tuple(s.id for s in odd.situations),
        rows=tuple(int(c) for c in counts[:n]),
        out_of_odd=int(counts[n]),
    )


def total_variation(p: npt.ArrayLike, q: npt.ArrayLike) -> float:
    """Total variation distance ``0.5 * sum |p - q|`` of two distributions over the same cells.

    >>> total_variation([0.5, 0.5, 0.0], [0.25, 0.25, 0.5])
    0.5

    Raises:
        OptionError: The two differ in length, or one is not a distribution (negative or not
            summing to 1 within 1e-9).
    """
    a, b = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise OptionError(f"distributions over different cells: shapes {a.shape} and {b.shape}")
    for name, x in (("p", a), ("q", b)):
        if not np.isfinite(x).all() or (x < 0).any() or abs(x.sum() - 1.0) > 1e-9:
            raise OptionError(f"{name} is not a distribution (sums to {x.sum():.12g})")
    return float(0.5 * np.abs(a - b).sum())


@dataclass(frozen=True)
class OccupancyDistance:
    """Two ways to compare occupancies (None where a side has no row to compare).

    Attributes:
        in_odd: TV between the situation shares of the in-ODD rows only (out-of-ODD rows are
            left out on both sides and the rest renormalised).
        with_out_of_odd: TV over the situations plus one cell "out of ODD", of all rows.
    """

    in_odd: float | None
    with_out_of_odd: float | None

    def as_dict(self) -> dict[str, float | None]:
        """Plain data for JSON."""
        return {"in_odd": self.in_odd, "with_out_of_odd": self.with_out_of_odd}


def occupancy_distance(a: Occupancy, b: Occupancy) -> OccupancyDistance:
    """The total variation distances between two occupancies of the same ODD.

    Raises:
        OptionError: The two name different situations.
    """
    if a.situations != b.situations:
        raise OptionError("occupancies of different situations cannot be compared")
    in_odd = None
    if sum(a.rows) and sum(b.rows):
        in_odd = total_variation(a.shares(in_odd_only=True), b.shares(in_odd_only=True))
    both = None
    if a.total and b.total:
        both = total_variation(a.shares(in_odd_only=False), b.shares(in_odd_only=False))
    return OccupancyDistance(in_odd=in_odd, with_out_of_odd=both)
