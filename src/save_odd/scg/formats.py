"""Augmented SCG files: our versioned JSON and the authors' two CSV formats."""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from save_odd.errors import NotStochasticError, ScgFormatError
from save_odd.odd import ODD
from save_odd.scg.estimators import EstimatorConfig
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


def _matrix_from_json(d: dict[str, Any], n: int, what: str, source: str) -> Any:
    if "dense" in d:
        arr = np.array(d["dense"], dtype=np.float64)
        if arr.shape != (n, n):
            raise ScgFormatError(f"{source}: {what} has shape {arr.shape}, expected {(n, n)}")
        return arr
    if "csr" in d:
        c = d["csr"]
        return sp.csr_array(
            (np.array(c["data"], dtype=np.float64), np.array(c["indices"]), np.array(c["indptr"])),
            shape=(n, n),
        )
    raise ScgFormatError(f"{source}: {what} must have 'dense' or 'csr'")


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
    """Read our JSON format, validating its version and every row."""
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScgFormatError(f"{p}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise ScgFormatError(f"{p}, line {exc.lineno}: not valid JSON ({exc.msg})") from None
    return scg_from_dict(data, source=str(p))


def scg_from_dict(data: Any, *, source: str = "<dict>") -> AugmentedSCG:
    """Inverse of :func:`scg_to_dict`."""
    if not isinstance(data, dict) or data.get("format") != FORMAT_NAME:
        raise ScgFormatError(f"{source}: not a {FORMAT_NAME} file (missing 'format' field)")
    if data.get("version") != FORMAT_VERSION:
        raise ScgFormatError(
            f"{source}: version {data.get('version')!r} is not supported "
            f"(this is version {FORMAT_VERSION})"
        )
    try:
        situations = tuple(data["situations"])
        failures = tuple(data["failures"])
        n = len(situations) + len(failures)
        matrix = _matrix_from_json(data["matrix"], n, "matrix", source)
        counts = data.get("counts")
        est = data.get("estimator")
        odd = ODD.from_dict(data["odd"]) if data.get("odd") else None
        prior = data.get("prior")
        scg = AugmentedSCG(
            situations=situations,
            failures=failures,
            matrix=matrix,
            counts=None
            if counts is None
            else np.asarray(
                sp.csr_array(_matrix_from_json(counts, n, "counts", source)).toarray()
                if "csr" in counts
                else _matrix_from_json(counts, n, "counts", source)
            ),
            names=tuple(data.get("names") or ()),
            extra_labels={k: frozenset(v) for k, v in (data.get("labels") or {}).items()},
            sinks=tuple(data.get("sinks") or ()),
            estimator=None
            if est is None
            else EstimatorConfig(
                est["name"], float(est["alpha"]), est.get("prior_weight"), est["unseen"]
            ),
            unseen=tuple(data.get("unseen") or ()),
            odd=odd,
            prior=None if prior is None else np.array(prior, dtype=np.float64),
            out_of_odd_rows=int(data.get("out_of_odd_rows", 0)),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise ScgFormatError(f"{source}: malformed field ({exc})") from None
    from save_odd.scg.estimators import validate_stochastic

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
    try:
        with p.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ScgFormatError(f"{p}: cannot read ({exc.strerror})") from None
    if not rows:
        raise ScgFormatError(f"{p}: empty file")
    header = [h.strip() for h in rows[0]]
    if header[:3] == ["Situation", "Next", "Probability"]:
        return _read_triples(rows, str(p))
    if header and header[0] == "":
        return _read_count_matrix(rows, str(p))
    raise ScgFormatError(
        f"{p}, line 1: expected header 'Situation,Next,Probability' or a count "
        f"matrix header ',f1,f2,s0,...', got {','.join(header)!r}"
    )


def _read_triples(rows: list[list[str]], source: str) -> AugmentedSCG:
    triples: list[tuple[str, str, float]] = []
    for line, row in enumerate(rows[1:], start=2):
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != 3:
            raise ScgFormatError(f"{source}, line {line}: expected 3 fields, got {len(row)}")
        try:
            prob = float(row[2])
        except ValueError:
            raise ScgFormatError(
                f"{source}, line {line}: probability {row[2]!r} is not a number"
            ) from None
        triples.append((row[0].strip(), row[1].strip(), prob))
    names = {t[0] for t in triples} | {t[1] for t in triples}
    sits, fails = _state_order(names, source)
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


def _read_count_matrix(rows: list[list[str]], source: str) -> AugmentedSCG:
    header = [h.strip() for h in rows[0]][1:]
    body = [r for r in rows[1:] if r and any(c.strip() for c in r)]
    counts = np.zeros((len(header), len(header)))
    row_names = []
    for line, row in enumerate(body, start=2):
        if len(row) != len(header) + 1:
            raise ScgFormatError(
                f"{source}, line {line}: expected {len(header) + 1} fields, got {len(row)}"
            )
        row_names.append(row[0].strip())
        try:
            counts[len(row_names) - 1] = [float(c) for c in row[1:]]
        except ValueError:
            raise ScgFormatError(f"{source}, line {line}: counts must be numbers") from None
    if sorted(row_names) != sorted(header):
        raise ScgFormatError(f"{source}: row names {row_names} do not match the header {header}")
    sits, fails = _state_order(set(header), source)
    order = sits + fails
    r_perm = [row_names.index(s) for s in order]
    c_perm = [header.index(s) for s in order]
    c = counts[np.ix_(r_perm, c_perm)]
    if (c < 0).any():
        raise ScgFormatError(f"{source}: counts must be non-negative")
    return AugmentedSCG.from_counts(
        c, situations=sits, failures=fails, estimator="mle", unseen="self-loop"
    )


def load_any(path: str | Path) -> AugmentedSCG:
    """Load an SCG from our JSON or the authors' CSV, detected by content."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            head = fh.read(256).lstrip()
    except OSError as exc:
        raise ScgFormatError(f"{p}: cannot read ({exc.strerror})") from None
    if head.startswith(b"{"):
        return read_json(p)
    return read_authors_csv(p)  # its errors say which header was expected
