"""The binary SCG container: named numpy arrays plus a JSON header in one ``.npz`` file.

This module knows arrays, not models: :mod:`save_odd.scg.formats` turns a model into a header
and arrays and back. Nothing is ever unpickled (``allow_pickle=False``), every array is read
and checked by name, and every failure is one line naming the file and the field.
"""

from __future__ import annotations

import json
import lzma
import tokenize
import zipfile
import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from save_odd.errors import SaveOddError, ScgFormatError
from save_odd.io.bounded import DATA_LIMIT, regular_file
from save_odd.io.closing import Closing
from save_odd.io.fields import check_csr_pointers, name_list
from save_odd.lazy import issparse
from save_odd.lazy import scipy_sparse as sp
from save_odd.odd import ODD
from save_odd.scg.header import FORMAT_FIELDS, assemble, check_format, header_fields, parse_odd
from save_odd.scg.lowrank import SparsePlusRankOne
from save_odd.scg.model import AugmentedSCG
from save_odd.scg.states import GridStates, chained, on_grid
from save_odd.scg.storage import storage_layout

__all__ = [
    "FROM_ODD",
    "HEADER",
    "NpzArrays",
    "checked_csr",
    "csr_arrays",
    "read_npz",
    "read_npz_scg",
    "write_npz",
    "write_npz_scg",
]

HEADER = "header"
"""Name of the array that holds the UTF-8 JSON header."""

_READ_ERRORS = (
    OSError,
    ValueError,
    EOFError,
    zipfile.BadZipFile,
    KeyError,
    TypeError,
    SyntaxError,
    tokenize.TokenError,
    RecursionError,
    NotImplementedError,
    RuntimeError,
    zlib.error,
    lzma.LZMAError,
)
"""What numpy and zipfile raise on a truncated, corrupt or hostile ``.npz`` (pickles are
refused): an array header numpy cannot parse ends in the tokenizer's or the parser's errors, a
damaged compression field in zipfile's (unsupported or encrypted) or the decompressor's."""


def write_npz(path: str | Path, header: Mapping[str, Any], arrays: Mapping[str, Any]) -> None:
    """Write ``arrays`` and the JSON ``header`` to ``path`` (uncompressed, for fast loading).

    Args:
        path: The file to write (its name should end in ``.npz``).
        header: Plain data (JSON-serialisable, no NaN).
        arrays: Name -> numeric numpy array.
    """
    text = json.dumps(dict(header), allow_nan=False).encode("utf-8")
    payload = {HEADER: np.frombuffer(text, dtype=np.uint8), **arrays}
    with Path(path).open("wb") as fh:
        np.savez(fh, **payload)


class NpzArrays(Closing):
    """The arrays of an open ``.npz``: each read on first use, by name, with a one-line error.

    Use as a context manager; :attr:`header` is the parsed JSON header.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        if not path.exists():
            raise ScgFormatError(f"{path}: no such file")
        regular_file(path, what=".npz file", limit=DATA_LIMIT, error=ScgFormatError)
        try:
            self._file = np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise ScgFormatError(f"{path}: no such file") from None
        except _READ_ERRORS as exc:
            raise ScgFormatError(f"{path}: not a readable .npz file ({_brief(exc)})") from None
        if not isinstance(self._file, np.lib.npyio.NpzFile):
            raise ScgFormatError(f"{path}: not an .npz archive (a single .npy array)")
        self.names = frozenset(self._file.files)
        archive = self._file.zip
        unpacked = 0 if archive is None else sum(int(i.file_size) for i in archive.infolist())
        if unpacked > DATA_LIMIT:  # a small archive may decompress to anything
            self.close()
            raise ScgFormatError(
                f"{path}: its arrays decompress to {unpacked} bytes, more than the "
                f"{DATA_LIMIT} allowed"
            )
        try:
            raw = self.array(HEADER, kind="u", ndim=1)
            value = json.loads(bytes(raw.astype(np.uint8)).decode("utf-8"))
        except SaveOddError:
            self.close()
            raise
        except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
            self.close()
            raise ScgFormatError(f"{path}, {HEADER}: not a JSON header ({_brief(exc)})") from None
        if not isinstance(value, dict):
            self.close()
            raise ScgFormatError(f"{path}, {HEADER}: expected a JSON object")
        self.header: dict[str, Any] = value

    def close(self) -> None:
        """Close the archive."""
        self._file.close()

    def array(self, name: str, *, kind: str, ndim: int) -> npt.NDArray[Any]:
        """The array ``name``, of a dtype kind in ``kind`` (``"iu"``, ``"f"``...) and ``ndim``."""
        if name not in self.names:
            raise ScgFormatError(f"{self.path}, {name}: missing array")
        try:
            arr: npt.NDArray[Any] = self._file[name]
        except _READ_ERRORS as exc:
            raise ScgFormatError(f"{self.path}, {name}: cannot read ({_brief(exc)})") from None
        if arr.dtype.kind not in kind or arr.ndim != ndim:
            raise ScgFormatError(
                f"{self.path}, {name}: expected a {ndim}-d array of kind {kind!r}, "
                f"got {arr.ndim}-d {arr.dtype}"
            )
        return arr


def read_npz(path: str | Path) -> NpzArrays:
    """Open an ``.npz`` written by :func:`write_npz` (close it, or use ``with``)."""
    return NpzArrays(Path(path))


def _brief(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 120 else text[:117] + "..."


def csr_arrays(matrix: Any, prefix: str) -> dict[str, npt.NDArray[Any]]:
    """A CSR matrix as ``{prefix.indptr, prefix.indices, prefix.data}`` (int32 when it fits)."""
    csr = sp.csr_array(matrix)
    csr.sort_indices()
    index = np.int32 if max(csr.shape[1], csr.nnz) < 2**31 else np.int64
    return {
        f"{prefix}.indptr": np.asarray(csr.indptr, dtype=index),
        f"{prefix}.indices": np.asarray(csr.indices, dtype=index),
        f"{prefix}.data": np.asarray(csr.data, dtype=np.float64),
    }


def checked_csr(
    indptr: npt.NDArray[Any],
    indices: npt.NDArray[Any],
    data: npt.NDArray[Any],
    shape: tuple[int, int],
    where: str,
    *,
    nonnegative: bool = False,
    error: type[SaveOddError] = ScgFormatError,
) -> sp.csr_array:
    """A CSR matrix from its three arrays, every invariant checked before scipy sees them.

    ``indptr`` has ``rows + 1`` entries, starts at 0, never decreases and ends at the number of
    entries; ``indices`` lie in ``[0, cols)`` and no row names a column twice (unsorted rows
    are sorted); ``data`` is finite (and ``>= 0`` when ``nonnegative``).
    """
    rows, cols = shape
    if indptr.ndim != 1 or indices.ndim != 1 or data.ndim != 1:
        raise error(f"{where}: indptr, indices and data must be flat arrays")
    if indptr.size != rows + 1:
        raise error(f"{where}.indptr: has {indptr.size} entries, expected {rows + 1}")
    small = indptr.dtype == np.int32 and indices.dtype == np.int32  # as written: no copies
    index = np.dtype(np.int32) if small else np.dtype(np.int64)
    ptr: npt.NDArray[np.signedinteger[Any]] = np.asarray(indptr, dtype=index)
    check_csr_pointers(ptr, indices.size, data.size, where, error)
    cols_i: npt.NDArray[np.signedinteger[Any]] = np.asarray(indices, dtype=index)
    out_of_range = np.flatnonzero((cols_i < 0) | (cols_i >= cols))
    if out_of_range.size:
        k = int(out_of_range[0])
        raise error(f"{where}.indices[{k}]: {int(cols_i[k])} is not a column in [0, {cols})")
    values = np.asarray(data, dtype=np.float64)
    bad = ~np.isfinite(values) | ((values < 0) if nonnegative else False)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        need = "a finite number >= 0" if nonnegative else "a finite number"
        raise error(f"{where}.data[{k}]: {float(values[k])!r} is not {need}")
    rising = cols_i[1:] > cols_i[:-1]  # within each row, columns strictly increase
    starts = ptr[1:-1]
    rising[starts[(starts > 0) & (starts < cols_i.size)] - 1] = True
    if not bool(rising.all()):
        row_of = np.repeat(np.arange(rows, dtype=np.int64), np.diff(ptr))
        key = row_of * max(cols, 1) + cols_i.astype(np.int64)
        order = np.argsort(key, kind="stable")
        key, cols_i, values = key[order], cols_i[order], values[order]
        dup = np.flatnonzero(key[1:] == key[:-1])
        if dup.size:
            k = int(dup[0]) + 1
            row = int(key[k] // max(cols, 1))
            raise error(f"{where}: row {row} lists column {int(cols_i[k])} twice")
    return sp.csr_array((values, cols_i, ptr), shape=shape)


# -- models -----------------------------------------------------------------------------------

_KINDS = {
    "matrix": ("dense", "csr", "rank_one"),
    "counts": ("dense", "csr"),
    "prior": ("dense", "csr"),
}
"""Which storages each matrix of the file may have."""

FROM_ODD = "odd"
"""``situations`` / ``names`` value meaning: the embedded ODD's grid, in order (not listed)."""


def _kind(matrix: Any) -> str:
    if isinstance(matrix, SparsePlusRankOne):
        return "rank_one"
    if issparse(matrix) or (
        matrix.shape[0] == matrix.shape[1] and storage_layout(matrix) == "sparse"
    ):
        return "csr"
    return "dense"


def _matrix_arrays(matrix: Any, prefix: str) -> tuple[str, dict[str, npt.NDArray[Any]]]:
    kind = _kind(matrix)
    if kind == "rank_one":
        arrays = csr_arrays(matrix.sparse, prefix)
        arrays[f"{prefix}.spread"] = np.asarray(matrix.spread, dtype=np.float64)
        arrays[f"{prefix}.weights"] = np.asarray(matrix.weights, dtype=np.float64)
        return kind, arrays
    if kind == "csr":
        return kind, csr_arrays(matrix, prefix)
    return kind, {f"{prefix}.dense": np.ascontiguousarray(matrix, dtype=np.float64)}


def write_npz_scg(scg: AugmentedSCG, path: str | Path) -> None:
    """Write ``scg`` as ``.npz``: arrays for the matrices, a JSON header for everything else.

    The matrix, counts and prior are CSR triplets (or dense arrays, or the rank-one vectors).
    Situation ids and names that are the embedded ODD's grid are not listed: they are computed
    from the ODD when the file is read.
    """
    fields = header_fields(scg)
    odd = scg.odd
    situations: Any = scg.situations
    names: Any = fields["names"]
    if odd is not None and on_grid(situations, odd.grid, "id") == GridStates(odd.grid, "id"):
        situations = FROM_ODD
        if on_grid(names, odd.grid, "name") == GridStates(odd.grid, "name"):
            names = FROM_ODD
    if names is scg.situations or names == scg.situations:
        names = []  # the default: names are the ids
    fields["names"] = names if names == FROM_ODD else list(names)
    if situations != FROM_ODD:
        situations = list(situations)
    arrays: dict[str, npt.NDArray[Any]] = {}
    kinds: dict[str, str | None] = {}
    for what, matrix in (("matrix", scg.matrix), ("counts", scg.counts), ("prior", scg.prior)):
        if matrix is None:
            kinds[what] = None
            continue
        kinds[what], parts = _matrix_arrays(matrix, what)
        arrays.update(parts)
    header = {
        **FORMAT_FIELDS,
        "situations": situations,
        "failures": list(scg.failures),
        **fields,
        **kinds,
    }
    write_npz(path, header, arrays)


def _read_matrix(f: NpzArrays, what: str, kind: Any, shape: tuple[int, int], source: str) -> Any:
    where = f"{source}, {what}"
    if kind is None and what != "matrix":
        return None
    if kind not in _KINDS[what]:
        allowed = ", ".join(repr(k) for k in _KINDS[what])
        raise ScgFormatError(f"{where}: storage {kind!r} is not one of {allowed}")
    nonnegative = what != "matrix"
    if kind == "dense":
        arr = f.array(f"{what}.dense", kind="iuf", ndim=2)
        if arr.shape != shape:
            raise ScgFormatError(f"{where}.dense: has shape {arr.shape}, expected {shape}")
        return _finite(arr, f"{where}.dense", nonnegative=nonnegative)
    csr = checked_csr(
        f.array(f"{what}.indptr", kind="iu", ndim=1),
        f.array(f"{what}.indices", kind="iu", ndim=1),
        f.array(f"{what}.data", kind="iuf", ndim=1),
        shape,
        where,
        nonnegative=nonnegative or kind == "rank_one",
    )
    if kind == "csr":
        return csr
    vectors = []
    for name in ("spread", "weights"):
        vec = f.array(f"{what}.{name}", kind="f", ndim=1)
        if vec.shape != (shape[0],):
            raise ScgFormatError(f"{where}.{name}: has {vec.size} entries, expected {shape[0]}")
        vectors.append(_finite(vec, f"{where}.{name}", nonnegative=True))
    return SparsePlusRankOne(csr, vectors[0], vectors[1])


def _finite(arr: npt.NDArray[Any], where: str, *, nonnegative: bool) -> npt.NDArray[np.float64]:
    out = np.asarray(arr, dtype=np.float64)
    bad = ~np.isfinite(out) | ((out < 0) if nonnegative else False)
    if bad.any():
        at = tuple(int(i) for i in np.argwhere(bad)[0])
        need = "a finite number >= 0" if nonnegative else "a finite number"
        raise ScgFormatError(
            f"{where}{''.join(f'[{i}]' for i in at)}: {float(out[at])!r} is not {need}"
        )
    return out


def _states(
    data: Mapping[str, Any], odd: ODD | None, source: str
) -> tuple[Sequence[str], Sequence[str] | None]:
    """Situation ids and (when the ODD's) names: listed, or the ODD's grid (made when read)."""
    names: Sequence[str] | None = None
    situations: Sequence[str]
    if data["situations"] == FROM_ODD:
        if odd is None:
            raise ScgFormatError(f"{source}, situations: 'odd' needs the file's odd field")
        situations = GridStates(odd.grid, "id")
        if data.get("names") == FROM_ODD:
            names = GridStates(odd.grid, "name")
    else:
        situations = name_list(data["situations"], f"{source}, situations", ScgFormatError)
        if data.get("names") == FROM_ODD:
            raise ScgFormatError(f"{source}, names: 'odd' needs situations 'odd' too")
    if not situations:
        raise ScgFormatError(f"{source}, situations: the model needs at least one situation")
    return situations, names


def read_npz_scg(path: str | Path) -> AugmentedSCG:
    """Read a model written by :func:`write_npz_scg`, every field checked and named on error."""
    p = Path(path)
    source = str(p)
    with read_npz(p) as f:
        data = f.header
        check_format(data, source)
        odd = parse_odd(data.get("odd"), source)
        situations, names = _states(data, odd, source)
        failures = name_list(data["failures"], f"{source}, failures", ScgFormatError)
        states = chained(situations, failures)
        n = len(states)
        matrix = _read_matrix(f, "matrix", data["matrix"], (n, n), source)
        counts = _read_matrix(f, "counts", data.get("counts"), (n, n), source)
        prior = _read_matrix(f, "prior", data.get("prior"), (len(situations), n), source)
    return assemble(
        data,
        situations=situations,
        failures=failures,
        matrix=matrix,
        counts=counts,
        prior=prior,
        odd=odd,
        source=source,
        names=names,
    )
