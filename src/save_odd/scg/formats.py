"""Augmented SCG files: our versioned JSON and NPZ formats, and the authors' two CSV formats."""

from __future__ import annotations

import codecs
import csv
import io
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from save_odd.errors import NotStochasticError, SaveOddError, ScgFormatError
from save_odd.io.bounded import DATA_LIMIT, open_regular
from save_odd.io.fields import check_keys, csr_from_parts, float_array, int_array, name_list
from save_odd.io.json_input import read_json_file
from save_odd.io.text import read_text
from save_odd.lazy import issparse
from save_odd.lazy import scipy_sparse as sp
from save_odd.scg.estimators import Matrix
from save_odd.scg.header import (
    FORMAT_FIELDS,
    FORMAT_NAME,
    FORMAT_VERSION,
    assemble,
    check_format,
    header_fields,
    parse_odd,
)
from save_odd.scg.lowrank import SparsePlusRankOne
from save_odd.scg.model import AugmentedSCG, register_io
from save_odd.scg.npz import checked_csr, read_npz_scg, write_npz_scg
from save_odd.scg.storage import storage_layout

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "MAX_JSON_ENTRIES",
    "json_entries",
    "load_any",
    "read_authors_csv",
    "read_json",
    "read_scg",
    "scg_to_dict",
    "write_json",
    "write_scg",
]

MAX_JSON_ENTRIES = 1_000_000
"""Most numbers :func:`write_json` writes; a bigger model is saved as ``.npz``."""


def _csr_to_json(m: Any) -> dict[str, Any]:
    csr = sp.csr_array(m)
    csr.sort_indices()
    return {
        "indptr": csr.indptr.tolist(),
        "indices": csr.indices.tolist(),
        "data": csr.data.tolist(),
    }


def _matrix_to_json(m: Any) -> dict[str, Any]:
    """``{"dense"}``, ``{"csr"}`` or ``{"rank_one": {"csr", "spread", "weights"}}``."""
    if isinstance(m, SparsePlusRankOne):
        return {
            "rank_one": {
                "csr": _csr_to_json(m.sparse),
                "spread": m.spread.tolist(),
                "weights": m.weights.tolist(),
            }
        }
    if issparse(m) or storage_layout(m) == "sparse":
        return {"csr": _csr_to_json(m)}
    return {"dense": np.asarray(m).tolist()}


def _entries(m: Any) -> int:
    """Numbers :func:`_matrix_to_json` writes for ``m``."""
    if m is None:
        return 0
    if isinstance(m, SparsePlusRankOne):
        return 2 * int(m.sparse.nnz) + 3 * m.shape[0] + 1
    if issparse(m):
        return 2 * int(m.nnz) + int(m.shape[0]) + 1
    return int(np.size(m))


def json_entries(scg: AugmentedSCG) -> int:
    """How many numbers the JSON form of ``scg`` holds (matrix, counts and prior)."""
    counts = scg.counts
    if counts is not None and not issparse(counts) and storage_layout(counts) == "sparse":
        counts = sp.csr_array(counts)  # written as CSR
    return _entries(scg.matrix) + _entries(counts) + _entries(scg.prior)


def _matrix_form(d: Any, what: str, source: str) -> Any:
    """The matrix object with its one storage field: dense, csr (or rank_one for the matrix)."""
    where = f"{source}, {what}"
    forms = ("dense", "csr", "rank_one") if what == "matrix" else ("dense", "csr")
    body = check_keys(d, where, ScgFormatError, optional=forms)
    if len(body) != 1:
        also = " or 'rank_one'" if what == "matrix" else ""
        raise ScgFormatError(f"{where}: must have exactly one of 'dense' or 'csr'{also}")
    return body


def _explicit_from_json(
    body: Any, n: int, where: str, *, nonnegative: bool
) -> npt.NDArray[np.float64] | sp.csr_array:
    if "dense" in body:
        return float_array(
            body["dense"], f"{where}.dense", ScgFormatError, shape=(n, n), nonnegative=nonnegative
        )
    return csr_from_parts(body["csr"], n, f"{where}.csr", ScgFormatError, nonnegative=nonnegative)


def _matrix_from_json(d: Any, n: int, what: str, source: str) -> Matrix:
    body = _matrix_form(d, what, source)
    if "rank_one" in body:
        return _rank_one_from_json(body["rank_one"], n, f"{source}, {what}.rank_one")
    return _explicit_from_json(body, n, f"{source}, {what}", nonnegative=what == "counts")


def _rank_one_from_json(value: Any, n: int, where: str) -> SparsePlusRankOne:
    parts = check_keys(value, where, ScgFormatError, required=("csr", "spread", "weights"))
    sparse = csr_from_parts(parts["csr"], n, f"{where}.csr", ScgFormatError, nonnegative=True)
    vectors = [
        float_array(parts[k], f"{where}.{k}", ScgFormatError, shape=(n,), nonnegative=True)
        for k in ("spread", "weights")
    ]
    return SparsePlusRankOne(sparse, vectors[0], vectors[1])


def _prior_to_json(prior: Any) -> Any:
    if prior is None:
        return None
    if issparse(prior):
        return {"csr": _csr_to_json(prior)}
    return np.asarray(prior).tolist()


def _prior_from_json(value: Any, shape: tuple[int, int], source: str) -> Any:
    where = f"{source}, prior"
    if value is None:
        return None
    if isinstance(value, list):
        return float_array(value, where, ScgFormatError, shape=shape, nonnegative=True)
    parts = check_keys(value, where, ScgFormatError, required=("csr",))
    csr = check_keys(
        parts["csr"], f"{where}.csr", ScgFormatError, required=("indptr", "indices", "data")
    )
    return checked_csr(
        int_array(csr["indptr"], f"{where}.csr.indptr", ScgFormatError),
        int_array(csr["indices"], f"{where}.csr.indices", ScgFormatError),
        float_array(csr["data"], f"{where}.csr.data", ScgFormatError),
        shape,
        f"{where}.csr",
        nonnegative=True,
    )


def scg_to_dict(scg: AugmentedSCG) -> dict[str, Any]:
    """Plain-data form of an SCG (what :func:`write_json` writes); sparse counts stay sparse."""
    fields = header_fields(scg)
    return {
        **FORMAT_FIELDS,
        "situations": list(scg.situations),
        "names": list(fields.pop("names")),
        "failures": list(scg.failures),
        "matrix": _matrix_to_json(scg.matrix),
        "counts": None if scg.counts is None else _matrix_to_json(scg.counts),
        **fields,
        "prior": _prior_to_json(scg.prior),
    }


def write_json(scg: AugmentedSCG, path: str | Path) -> None:
    """Write the versioned JSON; Python's float repr makes the numbers round-trip exactly.

    Raises:
        ScgFormatError: The model holds more than :data:`MAX_JSON_ENTRIES` numbers (say
            ``.npz``: the binary form loads in a fraction of the time, at a fraction of the size).
    """
    entries = json_entries(scg)
    if entries > MAX_JSON_ENTRIES:
        raise ScgFormatError(
            f"{path}: this model has {entries:,} numbers ({scg.n_states:,} states), too many "
            f"for JSON (at most {MAX_JSON_ENTRIES:,}); save it as .npz instead"
        )
    Path(path).write_text(json.dumps(scg_to_dict(scg), allow_nan=False) + "\n", encoding="utf-8")


def read_json(path: str | Path) -> AugmentedSCG:
    """Read our JSON format, validating its version, every field and every row."""
    p = Path(path)
    data = read_json_file(p, what="SCG file", error=ScgFormatError, limit=DATA_LIMIT)
    return scg_from_dict(data, source=str(p))


def write_scg(scg: AugmentedSCG, path: str | Path) -> None:
    """Write our format chosen by the name: ``.npz`` binary, JSON otherwise."""
    if Path(path).suffix.lower() == ".npz":
        write_npz_scg(scg, path)
    else:
        write_json(scg, path)


def read_scg(path: str | Path) -> AugmentedSCG:
    """Read our format chosen by the name: ``.npz`` binary, JSON otherwise."""
    if Path(path).suffix.lower() == ".npz":
        return read_npz_scg(path)
    return read_json(path)


def _counts(value: Any, n: int, source: str) -> Any:
    """Counts in the file's storage (never densified): the model stores them by its rule."""
    if value is None:
        return None
    return _explicit_from_json(
        _matrix_form(value, "counts", source), n, f"{source}, counts", nonnegative=True
    )


def scg_from_dict(data: Any, *, source: str = "<dict>") -> AugmentedSCG:
    """Inverse of :func:`scg_to_dict`; every field is checked before use, naming it on error."""
    check_format(data, source)
    situations = name_list(data["situations"], f"{source}, situations", ScgFormatError)
    failures = name_list(data["failures"], f"{source}, failures", ScgFormatError)
    if not situations:
        raise ScgFormatError(f"{source}, situations: the model needs at least one situation")
    n = len(situations) + len(failures)
    matrix = _matrix_from_json(data["matrix"], n, "matrix", source)
    return assemble(
        data,
        situations=situations,
        failures=failures,
        matrix=matrix,
        counts=_counts(data.get("counts"), n, source),
        prior=_prior_from_json(data.get("prior"), (len(situations), n), source),
        odd=parse_odd(data.get("odd"), source),
        source=source,
    )


def _state_order(names: set[str], source: str) -> tuple[list[str], list[str]]:
    sits, fails = [], []
    for name in names:
        if name.startswith("s"):
            sits.append(name)
        elif name.startswith("f"):
            fails.append(name)
        else:
            raise ScgFormatError(
                f"{source}: state {name!r} starts with neither 's' (situation) nor 'f' (failure)"
            )

    def num(s: str) -> tuple[int, str]:
        m = re.search(r"\d+", s)
        return (int(m.group()) if m else math.inf, s)  # type: ignore[return-value]

    return sorted(sits, key=num), sorted(fails, key=num)


def read_authors_csv(path: str | Path) -> AugmentedSCG:
    """The authors' ``Situation,Next,Probability`` rows or their count matrix ``,f1,f2,s0,...``.

    Names starting with ``s`` are situations (numeric order), with ``f`` failures.
    """
    p = Path(path)
    text = read_text(p, what="SCG file", error=ScgFormatError, limit=DATA_LIMIT)
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise ScgFormatError(f"{p}: not a valid CSV file ({exc})") from None
    if not rows:
        raise ScgFormatError(f"{p}: empty file")
    header = [h.strip() for h in rows[0]]
    if header[:3] == ["Situation", "Next", "Probability"]:
        return _read_triples(rows, str(p))
    if header and header[0] == "":
        return _read_count_matrix(rows, str(p))
    got = ",".join(header)
    got = got if len(got) <= 60 else got[:57] + "..."
    raise ScgFormatError(
        f"{p}, line 1: expected header 'Situation,Next,Probability' or a count "
        f"matrix header ',f1,f2,s0,...', got {got!r}"
    )


def _finite(cell: str, where: str, what: str, *, upper: float = math.inf) -> float:
    try:
        value = float(cell)
    except ValueError:
        raise ScgFormatError(f"{where}: {what} {cell!r} is not a number") from None
    if not (math.isfinite(value) and 0 <= value <= upper):
        bound = f"in [0, {upper:g}]" if math.isfinite(upper) else "finite and >= 0"
        raise ScgFormatError(f"{where}: {what} {cell!r} must be {bound}")
    return value


def _read_triples(rows: list[list[str]], source: str) -> AugmentedSCG:
    triples: list[tuple[str, str, float]] = []
    first: dict[tuple[str, str], int] = {}
    for line, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != 3:
            raise ScgFormatError(f"{source}, line {line}: expected 3 fields, got {len(row)}")
        prob = _finite(row[2], f"{source}, line {line}", "probability", upper=1.0)
        a, b = row[0].strip(), row[1].strip()
        if (a, b) in first:
            raise ScgFormatError(
                f"{source}, line {line}: transition {a} -> {b} is already given on line "
                f"{first[a, b]}"
            )
        first[a, b] = line
        triples.append((a, b, prob))
    names = {t[0] for t in triples} | {t[1] for t in triples}
    sits, fails = _state_order(names, source)
    for a, b, prob in triples:
        if a in fails and (b != a or prob != 1.0):
            raise ScgFormatError(
                f"{source}, line {first[a, b]}: failure {a!r} is absorbing, "
                f"it cannot move to {b!r} with probability {prob!r}"
            )
    states = sits + fails
    idx = {s: i for i, s in enumerate(states)}
    P = np.zeros((len(states), len(states)))
    for a, b, prob in triples:
        P[idx[a], idx[b]] += prob
    for f in fails:  # failure rows are absent: absorbing
        P[idx[f], idx[f]] = 1.0
    try:
        return AugmentedSCG.from_matrix(P, states=states, failures=fails)
    except NotStochasticError as exc:
        raise NotStochasticError(f"{source}: {exc}") from None
    except SaveOddError as exc:
        raise type(exc)(f"{source}: {exc}") from None


def _unique_names(names: list[str], where: str) -> None:
    seen: set[str] = set()
    for name in names:
        if not name:
            raise ScgFormatError(f"{where}: a state name is empty")
        if name in seen:
            raise ScgFormatError(f"{where}: state {name!r} is given twice")
        seen.add(name)


def _read_count_matrix(rows: list[list[str]], source: str) -> AugmentedSCG:
    header = [h.strip() for h in rows[0]][1:]
    _unique_names(header, f"{source}, line 1")
    counts = np.zeros((len(header), len(header)))
    row_names: list[str] = []
    row_lines: list[int] = []
    for line, row in enumerate(rows[1:], start=2):
        if not row or not any(c.strip() for c in row):
            continue
        if len(row) != len(header) + 1:
            raise ScgFormatError(
                f"{source}, line {line}: expected {len(header) + 1} fields, got {len(row)}"
            )
        name = row[0].strip()
        if name in row_names:
            raise ScgFormatError(
                f"{source}, line {line}: row {name!r} is already given on line "
                f"{row_lines[row_names.index(name)]}"
            )
        if len(row_names) == len(header):
            raise ScgFormatError(f"{source}, line {line}: more rows than header columns")
        values = [
            _finite(c, f"{source}, line {line}, column {header[j]!r}", "count")
            for j, c in enumerate(row[1:])
        ]
        if not math.isfinite(sum(values)):
            raise ScgFormatError(f"{source}, line {line}: the counts of row {name!r} overflow")
        counts[len(row_names)] = values
        row_names.append(name)
        row_lines.append(line)
    if sorted(row_names) != sorted(header):
        missing = sorted(set(header) - set(row_names))
        extra = sorted(set(row_names) - set(header))
        raise ScgFormatError(
            f"{source}: row names do not match the header (rows missing: {missing}, "
            f"rows not in the header: {extra})"
        )
    sits, fails = _state_order(set(header), source)
    for f in fails:
        r = row_names.index(f)
        moved = [header[j] for j in np.flatnonzero(counts[r]) if header[j] != f]
        if moved:
            raise ScgFormatError(
                f"{source}, line {row_lines[r]}: failure {f!r} is absorbing, "
                f"it cannot have counts towards {moved[0]!r}"
            )
    order = sits + fails
    r_perm = [row_names.index(s) for s in order]
    c_perm = [header.index(s) for s in order]
    c = counts[np.ix_(r_perm, c_perm)]
    try:
        return AugmentedSCG.from_counts(
            c, situations=sits, failures=fails, estimator="mle", unseen="self-loop"
        )
    except SaveOddError as exc:
        raise type(exc)(f"{source}: {exc}") from None


def load_any(path: str | Path) -> AugmentedSCG:
    """Load an SCG from our JSON or NPZ or the authors' CSV, detected by content."""
    p = Path(path)
    with open_regular(p, what="SCG file", limit=None, error=ScgFormatError) as fh:
        try:
            head = fh.read(256).removeprefix(codecs.BOM_UTF8).lstrip()
        except OSError as exc:
            raise ScgFormatError(f"{p}: cannot read ({exc.strerror})") from None
    if head.startswith(b"PK\x03\x04") or p.suffix.lower() == ".npz":
        return read_npz_scg(p)
    if head.startswith((b"{", b"[")) or p.suffix == ".json":
        return read_json(p)
    return read_authors_csv(p)  # its errors say which header was expected


for _function in (read_scg, write_scg, read_authors_csv):
    register_io(_function)
