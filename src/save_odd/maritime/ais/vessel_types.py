"""AIS ship-type codes to the ODD's vessel classes: A (large: cargo, tanker), B (small)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = [
    "CLASS_A",
    "CLASS_B",
    "CLASS_NAMES",
    "CLASS_UNKNOWN",
    "DMA_SHIP_TYPES",
    "TYPE_MAPPING",
    "TypeCounts",
    "count_types",
    "dma_type_codes",
    "vessel_class",
]

CLASS_UNKNOWN, CLASS_A, CLASS_B = -1, 0, 1
CLASS_NAMES = {CLASS_A: "a", CLASS_B: "b", CLASS_UNKNOWN: "unknown"}
"""Class code -> name."""

TYPE_MAPPING: tuple[tuple[int, int, int, str], ...] = (
    (30, 39, CLASS_B, "fishing, towing, dredging, diving, military, sailing, pleasure craft"),
    (40, 49, CLASS_B, "high-speed craft"),
    (
        50,
        59,
        CLASS_B,
        "pilot, search and rescue, tug, port tender, anti-pollution, "
        "law enforcement, medical, non-combatant",
    ),
    (60, 69, CLASS_B, "passenger"),
    (70, 79, CLASS_A, "cargo"),
    (80, 89, CLASS_A, "tanker"),
)
"""``(first code, last code, class, what they are)``; every other code — 0 (not available),
1-19 (reserved), 20-29 (wing in ground), 90-99 (other type), 100 and above (invalid), and a
missing type — is ``unknown``, counted apart."""

DMA_SHIP_TYPES: dict[str, int] = {
    "fishing": 30,
    "towing": 31,
    "towing long/wide": 32,
    "dredging": 33,
    "diving": 34,
    "military": 35,
    "sailing": 36,
    "pleasure": 37,
    "hsc": 40,
    "pilot": 50,
    "sar": 51,
    "tug": 52,
    "port tender": 53,
    "anti-pollution": 54,
    "law enforcement": 55,
    "medical": 58,
    "not party to conflict": 59,
    "passenger": 60,
    "cargo": 70,
    "tanker": 80,
    "wig": 20,
    "other": 90,
}
"""Danish Maritime Authority ``Ship type`` text -> a representative AIS code (lower case);
``Undefined``, ``Reserved``, ``Spare`` and anything else map to NaN (unknown)."""

_LOOKUP = np.full(256, CLASS_UNKNOWN, dtype=np.int8)
for _lo, _hi, _cls, _ in TYPE_MAPPING:
    _LOOKUP[_lo : _hi + 1] = _cls


def vessel_class(codes: npt.ArrayLike) -> npt.NDArray[np.int8]:
    """Vessel class of each AIS ship-type code (:data:`CLASS_A`, :data:`CLASS_B` or -1).

    >>> vessel_class([70, 89, 30, 69, 0, 90, float("nan"), 255, -3]).tolist()
    [0, 0, 1, 1, -1, -1, -1, -1, -1]
    """
    x = np.asarray(codes, dtype=np.float64)
    ok = np.isfinite(x) & (x >= 0) & (x < 256) & (x == np.round(x))
    idx = np.where(ok, x, 0).astype(np.int64)
    return np.where(ok, _LOOKUP[idx], CLASS_UNKNOWN).astype(np.int8)


def dma_type_codes(names: npt.NDArray[Any]) -> npt.NDArray[np.float64]:
    """AIS codes for Danish Maritime Authority ship-type names (NaN when unknown).

    >>> dma_type_codes(np.array(["Cargo", "Pleasure", "Undefined"])).tolist()
    [70.0, 37.0, nan]
    """
    uniq, inv = np.unique(np.char.lower(np.char.strip(names.astype(str))), return_inverse=True)
    table = np.array([DMA_SHIP_TYPES.get(str(u), np.nan) for u in uniq], dtype=np.float64)
    out: npt.NDArray[np.float64] = table[inv].reshape(names.shape)
    return out


@dataclass(frozen=True)
class TypeCounts:
    """How many vessels fell in each class.

    Attributes:
        a: Vessels of type A.
        b: Vessels of type B.
        unknown: Vessels whose code is missing or outside the mapping (not counted as A or B).
        unknown_codes: ``(code, vessels)`` for each unknown code seen (-1: missing or not an
            integer).
    """

    a: int
    b: int
    unknown: int
    unknown_codes: tuple[tuple[int, int], ...]

    def as_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        return {
            "a": self.a,
            "b": self.b,
            "unknown": self.unknown,
            "unknown_codes": {str(c): n for c, n in self.unknown_codes},
        }


def count_types(codes: npt.ArrayLike) -> TypeCounts:
    """Count vessels per class from one ship-type code per vessel.

    >>> count_types([70, 80, 37, 0, float("nan")]).unknown_codes
    ((-1, 1), (0, 1))
    """
    x = np.asarray(codes, dtype=np.float64)
    cls = vessel_class(x)
    u = x[cls == CLASS_UNKNOWN]
    unk = np.where(np.isfinite(u) & (u == np.round(u)), u, -1)
    values, counts = np.unique(unk.astype(np.int64), return_counts=True)
    return TypeCounts(
        a=int((cls == CLASS_A).sum()),
        b=int((cls == CLASS_B).sum()),
        unknown=int((cls == CLASS_UNKNOWN).sum()),
        unknown_codes=tuple((int(v), int(c)) for v, c in zip(values, counts, strict=True)),
    )
