"""Structural checks of parsed user data: names, integer and number arrays, CSR matrices."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from save_odd.errors import SaveOddError
from save_odd.lazy import scipy_sparse as sp

__all__ = [
    "check_csr_pointers",
    "check_keys",
    "csr_from_parts",
    "float_array",
    "int_array",
    "int_value",
    "name_list",
]


def _type_name(value: Any) -> str:
    return "null" if value is None else type(value).__name__


def check_keys(
    value: Any,
    where: str,
    error: type[SaveOddError],
    *,
    required: Sequence[str] = (),
    optional: Sequence[str] = (),
) -> Mapping[str, Any]:
    """A mapping with the required keys and no keys beyond ``required`` and ``optional``."""
    if not isinstance(value, dict):
        raise error(f"{where}: expected an object, got {_type_name(value)}")
    missing = [k for k in required if k not in value]
    if missing:
        raise error(f"{where}: missing field {missing[0]!r}")
    unknown = sorted(str(k) for k in value if k not in required and k not in optional)
    if unknown:
        known = ", ".join([*required, *optional])
        raise error(f"{where}: unknown field {unknown[0]!r} (known: {known})")
    return value


def name_list(
    value: Any, where: str, error: type[SaveOddError], *, unique: bool = True
) -> tuple[str, ...]:
    """A list of non-empty strings, each given once (when ``unique``)."""
    if not isinstance(value, list):
        raise error(f"{where}: expected a list of names, got {_type_name(value)}")
    seen: set[str] = set()
    for i, item in enumerate(value):
        if not isinstance(item, str) or not item:
            raise error(f"{where}[{i}]: expected a non-empty name, got {item!r}")
        if unique and item in seen:
            raise error(f"{where}[{i}]: name {item!r} is given twice")
        seen.add(item)
    return tuple(value)


def int_value(value: Any, where: str, error: type[SaveOddError], *, minimum: int = 0) -> int:
    """An integer (not a bool) of at least ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise error(f"{where}: expected an integer, got {value!r}")
    if value < minimum:
        raise error(f"{where}: must be >= {minimum}, got {value}")
    return value


def _array(value: Any, where: str, error: type[SaveOddError], what: str) -> npt.NDArray[Any]:
    if not isinstance(value, list):
        raise error(f"{where}: expected a list of {what}, got {_type_name(value)}")
    try:
        return np.asarray(value)
    except (ValueError, TypeError):
        raise error(f"{where}: expected a list of {what} with rows of equal length") from None


def int_array(value: Any, where: str, error: type[SaveOddError]) -> npt.NDArray[np.int64]:
    """A flat list of integers that fit in 64 bits."""
    arr = _array(value, where, error, "integers")
    if arr.size == 0:
        return np.zeros(0, dtype=np.int64)
    if arr.ndim != 1 or arr.dtype.kind not in "iu":
        bad = next((v for v in value if isinstance(v, bool) or not isinstance(v, int)), None)
        if arr.ndim == 1 and bad is None:
            raise error(f"{where}: integers must lie in [-2^63, 2^63)")
        raise error(f"{where}: expected a flat list of integers, got {bad!r}")
    return arr.astype(np.int64)


def float_array(
    value: Any,
    where: str,
    error: type[SaveOddError],
    *,
    shape: tuple[int, ...] | None = None,
    nonnegative: bool = False,
) -> npt.NDArray[np.float64]:
    """Finite numbers (no strings, no booleans) of the given shape, optionally all >= 0."""
    arr = _array(value, where, error, "numbers")
    if arr.size == 0 and shape is not None and 0 in shape:
        return np.zeros(shape, dtype=np.float64)
    if arr.dtype.kind not in "iuf":
        raise error(f"{where}: expected numbers only (no strings, booleans, nulls or lists)")
    if shape is not None and arr.shape != shape:
        raise error(f"{where}: has shape {arr.shape}, expected {shape}")
    out = arr.astype(np.float64)
    bad = ~np.isfinite(out) | (out < 0 if nonnegative else False)
    if bad.any():
        at = tuple(int(i) for i in np.argwhere(bad)[0])
        pos = "".join(f"[{i}]" for i in at)
        need = "a finite number >= 0" if nonnegative else "a finite number"
        raise error(f"{where}{pos}: {float(out[at])!r} is not {need}")
    return out


def check_csr_pointers(
    indptr: npt.NDArray[Any], entries: int, data_size: int, where: str, error: type[SaveOddError]
) -> None:
    """Refuse a CSR ``indptr`` that is not the row pointer of ``entries`` entries.

    It must start at 0, never decrease and end at ``entries`` (the size of ``indices``,
    which must equal ``data_size``); the error is one line naming the field.
    """
    if indptr[0] != 0:
        raise error(f"{where}.indptr[0]: must be 0, got {int(indptr[0])}")
    drops = np.flatnonzero(np.diff(indptr) < 0)
    if drops.size:
        i = int(drops[0]) + 1
        raise error(f"{where}.indptr[{i}]: {int(indptr[i])} is less than the entry before it")
    if entries != data_size:
        raise error(f"{where}: indices has {entries} entries but data has {data_size}")
    if int(indptr[-1]) != entries:
        last = indptr.size - 1
        raise error(
            f"{where}.indptr[{last}]: must equal the number of entries {entries}, "
            f"got {int(indptr[-1])}"
        )


def csr_from_parts(
    value: Any,
    n: int,
    where: str,
    error: type[SaveOddError],
    *,
    nonnegative: bool = False,
) -> sp.csr_array:
    """An (n x n) CSR matrix from ``{"indptr", "indices", "data"}``, every invariant checked.

    ``indptr`` starts at 0, never decreases and ends at the number of entries; ``indices`` lie
    in ``[0, n)`` and no row names a column twice (unsorted rows are sorted); ``data`` is
    finite. Nothing reaches scipy before these hold.
    """
    parts = check_keys(value, where, error, required=("indptr", "indices", "data"))
    indptr = int_array(parts["indptr"], f"{where}.indptr", error)
    indices = int_array(parts["indices"], f"{where}.indices", error)
    data = float_array(parts["data"], f"{where}.data", error, nonnegative=nonnegative)
    if data.ndim != 1:
        raise error(f"{where}.data: expected a flat list of numbers")
    if indptr.size != n + 1:
        raise error(f"{where}.indptr: has {indptr.size} entries, expected {n + 1} (states + 1)")
    check_csr_pointers(indptr, indices.size, data.size, where, error)
    out_of_range = np.flatnonzero((indices < 0) | (indices >= n))
    if out_of_range.size:
        k = int(out_of_range[0])
        raise error(f"{where}.indices[{k}]: {int(indices[k])} is not a state index in [0, {n})")
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    key = rows * n + indices
    if key.size > 1 and not bool(np.all(key[1:] > key[:-1])):
        order = np.argsort(key, kind="stable")
        key, indices, data = key[order], indices[order], data[order]
        dup = np.flatnonzero(key[1:] == key[:-1])
        if dup.size:
            k = int(dup[0]) + 1
            raise error(f"{where}: row {int(key[k] // n)} lists column {int(indices[k])} twice")
    return sp.csr_array((data, indices, indptr), shape=(n, n))
