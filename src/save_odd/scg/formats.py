"""Augmented SCG files: our versioned JSON and the authors' two CSV formats."""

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
import scipy.sparse as sp

from save_odd.errors import NotStochasticError, OddSpecError, SaveOddError, ScgFormatError
from save_odd.io.fields import check_keys, csr_from_parts, float_array, int_value, name_list
from save_odd.io.json_input import read_json_file
from save_odd.io.text import read_text
from save_odd.odd import ODD
from save_odd.scg.estimators import EstimatorConfig, Matrix, validate_stochastic
from save_odd.scg.model import AugmentedSCG

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "load_any",
    "read_authors_csv",
    "read_json",
    "scg_to_dict",
    "write_json",
]

FORMAT_NAME = "save-odd/augmented-scg"
FORMAT_VERSION = 1


def _matrix_to_json(m: Any) -> dict[str, Any]:
    if sp.issparse(m):
        csr = sp.csr_array(m)
        return {
            "csr": {
                "indptr": csr.indptr.tolist(),
                "indices": csr.indices.tolist(),
                "data": csr.data.tolist(),
            }
        }
    return {"dense": np.asarray(m).tolist()}


def _matrix_from_json(d: Any, n: int, what: str, source: str) -> Matrix:
    where = f"{source}, {what}"
    body = check_keys(d, where, ScgFormatError, optional=("dense", "csr"))
    if ("dense" in body) == ("csr" in body):
        raise ScgFormatError(f"{where}: must have exactly one of 'dense' or 'csr'")
    counts = what == "counts"
    if "dense" in body:
        return float_array(
            body["dense"], f"{where}.dense", ScgFormatError, shape=(n, n), nonnegative=counts
        )
    return csr_from_parts(body["csr"], n, f"{where}.csr", ScgFormatError, nonnegative=counts)


def scg_to_dict(scg: AugmentedSCG) -> dict[str, Any]:
    """Plain-data form of an SCG (what :func:`write_json` writes)."""
    est = scg.estimator
    return {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "situations": list(scg.situations),
        "names": list(scg.names),
        "failures": list(scg.failures),
        "matrix": _matrix_to_json(scg.matrix),
        "counts": None if scg.counts is None else _matrix_to_json(scg.counts),
        "labels": {k: sorted(v, key=scg.index) for k, v in scg.extra_labels.items()},
        "sinks": list(scg.sinks),
        "estimator": None
        if est is None
        else {
            "name": est.name,
            "alpha": est.alpha,
            "prior_weight": est.prior_weight,
            "unseen": est.unseen,
        },
        "unseen": list(scg.unseen),
        "prior": None if scg.prior is None else np.asarray(scg.prior).tolist(),
        "out_of_odd_rows": scg.out_of_odd_rows,
        "odd": None if scg.odd is None else scg.odd.to_dict(),
    }


def write_json(scg: AugmentedSCG, path: str | Path) -> None:
    """Write the versioned JSON; Python's float repr makes the numbers round-trip exactly."""
    Path(path).write_text(json.dumps(scg_to_dict(scg), allow_nan=False) + "\n", encoding="utf-8")


def read_json(path: str | Path) -> AugmentedSCG:
    """Read our JSON format, validating its version, every field and every row."""
    p = Path(path)
    data = read_json_file(p, what="SCG file", error=ScgFormatError)
    return scg_from_dict(data, source=str(p))


_FIELDS = (
    "names",
    "counts",
    "labels",
    "sinks",
    "estimator",
    "unseen",
    "prior",
    "out_of_odd_rows",
    "odd",
)


def _number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScgFormatError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _estimator(value: Any, source: str) -> EstimatorConfig | None:
    if value is None:
        return None
    where = f"{source}, estimator"
    est = check_keys(
        value,
        where,
        ScgFormatError,
        required=("name", "alpha", "unseen"),
        optional=("prior_weight",),
    )
    weight = est.get("prior_weight")
    for key in ("name", "unseen"):
        if not isinstance(est[key], str):
            raise ScgFormatError(f"{where}.{key}: expected a string, got {est[key]!r}")
    try:
        return EstimatorConfig(
            est["name"],
            _number(est["alpha"], f"{where}.alpha"),
            None if weight is None else _number(weight, f"{where}.prior_weight"),
            est["unseen"],
        )
    except ScgFormatError:
        raise
    except SaveOddError as exc:
        raise ScgFormatError(f"{where}: {exc}") from None


def _labels(value: Any, source: str) -> dict[str, frozenset[str]]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ScgFormatError(f"{source}, labels: expected an object of name lists")
    return {
        str(k): frozenset(name_list(v, f"{source}, labels.{k}", ScgFormatError))
        for k, v in value.items()
    }


def _odd(value: Any, source: str) -> ODD | None:
    if not value:
        return None
    try:
        from save_odd.io.yaml_lines import LocatedYaml
        from save_odd.odd.spec import parse_odd_spec

        return ODD(parse_odd_spec(LocatedYaml(data=value, source=f"{source}, odd")))
    except OddSpecError as exc:
        message = str(exc)
        raise OddSpecError(
            message if message.startswith(source) else f"{source}, odd: {message}"
        ) from None


def _counts(value: Any, n: int, states: tuple[str, ...], source: str) -> Any:
    if value is None:
        return None
    m = _matrix_from_json(value, n, "counts", source)
    c = np.asarray(m if isinstance(m, np.ndarray) else m.toarray(), dtype=np.float64)
    with np.errstate(over="ignore"):
        sums = c.sum(axis=1)
    bad = np.flatnonzero(~np.isfinite(sums))
    if bad.size:
        raise ScgFormatError(
            f"{source}, counts: the counts out of {states[int(bad[0])]!r} overflow when summed"
        )
    return c


def scg_from_dict(data: Any, *, source: str = "<dict>") -> AugmentedSCG:
    """Inverse of :func:`scg_to_dict`; every field is checked before use, naming it on error."""
    if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
        raise ScgFormatError(f"{source}: not a {FORMAT_NAME} file (missing 'format' field)")
    if data.get("version") != FORMAT_VERSION:
        raise ScgFormatError(
            f"{source}: version {data.get('version')!r} is not supported "
            f"(this is version {FORMAT_VERSION})"
        )
    check_keys(
        data,
        source,
        ScgFormatError,
        required=("format", "version", "situations", "failures", "matrix"),
        optional=_FIELDS,
    )
    situations = name_list(data["situations"], f"{source}, situations", ScgFormatError)
    failures = name_list(data["failures"], f"{source}, failures", ScgFormatError)
    if not situations:
        raise ScgFormatError(f"{source}, situations: the model needs at least one situation")
    states = situations + failures
    n = len(states)
    matrix = _matrix_from_json(data["matrix"], n, "matrix", source)
    prior = data.get("prior")
    try:
        scg = AugmentedSCG(
            situations=situations,
            failures=failures,
            matrix=matrix,
            counts=_counts(data.get("counts"), n, states, source),
            names=name_list(data.get("names") or [], f"{source}, names", ScgFormatError),
            extra_labels=_labels(data.get("labels"), source),
            sinks=name_list(data.get("sinks") or [], f"{source}, sinks", ScgFormatError),
            estimator=_estimator(data.get("estimator"), source),
            unseen=name_list(data.get("unseen") or [], f"{source}, unseen", ScgFormatError),
            odd=_odd(data.get("odd"), source),
            prior=None
            if prior is None
            else float_array(
                prior,
                f"{source}, prior",
                ScgFormatError,
                shape=(len(situations), n),
                nonnegative=True,
            ),
            out_of_odd_rows=int_value(
                data.get("out_of_odd_rows", 0), f"{source}, out_of_odd_rows", ScgFormatError
            ),
        )
    except (ScgFormatError, OddSpecError):
        raise
    except SaveOddError as exc:
        raise type(exc)(f"{source}: {exc}") from None
    try:
        validate_stochastic(scg.matrix, scg.states)
    except NotStochasticError as exc:
        raise NotStochasticError(f"{source}: {exc}") from None
    return scg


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
    text = read_text(p, what="SCG file", error=ScgFormatError)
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
    """Load an SCG from our JSON or the authors' CSV, detected by content."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            head = fh.read(256).removeprefix(codecs.BOM_UTF8).lstrip()
    except OSError as exc:
        raise ScgFormatError(f"{p}: cannot read ({exc.strerror})") from None
    if head.startswith((b"{", b"[")) or p.suffix == ".json":
        return read_json(p)
    return read_authors_csv(p)  # its errors say which header was expected
