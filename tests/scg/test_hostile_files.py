"""Hostile SCG files: each is refused with one line naming the file and what is wrong."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd import ODD, AugmentedSCG, load_any
from save_odd.errors import NotStochasticError, SaveOddError, ScgFormatError
from save_odd.scg.formats import scg_to_dict

ODD_DATA = {
    "name": "t",
    "attributes": [
        {"name": "d", "values": ["low", "high"]},
        {"name": "ttc", "values": ["short", "long"]},
    ],
    "failures": {"f1": "crash"},
}


def base() -> dict[str, Any]:
    """A 4-situation model with an ODD, counts and a sink, stored sparse."""
    odd = ODD.from_dict(ODD_DATA)
    counts = np.array(
        [
            [1, 2, 0, 0, 1],
            [0, 3, 1, 0, 0],
            [2, 0, 0, 1, 1],
            [0, 0, 0, 0, 0],
            [0, 0, 0, 0, 0],
        ],
        dtype=float,
    )
    model = AugmentedSCG.from_counts(
        counts,
        situations=[s.id for s in odd.situations],
        failures=odd.failures,
        estimator="mle",
        names=[s.name for s in odd.situations],
        odd=odd,
    ).with_sinks(["s4"])
    data = scg_to_dict(model)
    P = model.dense_matrix()
    rows, cols = np.nonzero(P)
    indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=P.shape[0]))])
    data["matrix"] = {
        "csr": {
            "indptr": indptr.tolist(),
            "indices": cols.tolist(),
            "data": P[rows, cols].tolist(),
        }
    }
    return data


def write(tmp_path: Path, data: dict[str, Any]) -> Path:
    path = tmp_path / "m.json"
    path.write_text(json.dumps(data))
    return path


def test_base_loads_and_round_trips(tmp_path: Path) -> None:
    scg = load_any(write(tmp_path, base()))
    assert scg.sinks == ("s4",)
    assert scg.dense_matrix()[0].tolist() == [0.25, 0.5, 0.0, 0.0, 0.25]


def set_path(data: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    out = copy.deepcopy(data)
    *head, last = path.split(".")
    node: Any = out
    for key in head:
        node = node[int(key)] if isinstance(node, list) else node[key]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return out


CSR = "matrix.csr"


@pytest.mark.parametrize(
    ("path", "value", "expected"),
    [
        (f"{CSR}.indices.0", -1, r"matrix\.csr\.indices\[0\]: -1 is not a state index in \[0, 5\)"),
        (f"{CSR}.indices.1", 5, r"matrix\.csr\.indices\[1\]: 5 is not a state index"),
        (f"{CSR}.indices.1", 2**64, r"matrix\.csr\.indices: integers must lie in"),
        (f"{CSR}.indices.1", 1.0, r"matrix\.csr\.indices: expected a flat list of integers"),
        (f"{CSR}.indptr.0", 1, r"matrix\.csr\.indptr\[0\]: must be 0, got 1"),
        (f"{CSR}.indptr.2", 1, r"matrix\.csr\.indptr\[2\]: 1 is less than the entry before"),
        (f"{CSR}.indptr.5", 99, r"matrix\.csr\.indptr\[5\]: must equal the number of entries"),
        (f"{CSR}.indptr", [0, 3], r"matrix\.csr\.indptr: has 2 entries, expected 6"),
        (f"{CSR}.indices", [0], r"matrix\.csr: indices has 1 entries but data has"),
        (f"{CSR}.indices.1", 0, r"matrix\.csr: row 0 lists column 0 twice"),
        (f"{CSR}.data.0", float("nan"), r"matrix\.csr\.data\[0\]: nan is not a finite number"),
        (f"{CSR}.data.0", float("inf"), r"matrix\.csr\.data\[0\]: inf is not a finite number"),
        (f"{CSR}.data.0", "0.25", r"matrix\.csr\.data: expected numbers only"),
        (CSR, {"indptr": [0]}, r"matrix\.csr: missing field 'indices'"),
        ("matrix", {"dense": [[1.0]]}, r"matrix\.dense: has shape \(1, 1\), expected \(5, 5\)"),
        ("matrix", {"dense": [[1.0], [1, 2]]}, r"matrix\.dense: expected a list of numbers"),
        ("matrix", {}, r"matrix: must have exactly one of 'dense' or 'csr'"),
        ("situations", "s1", r"situations: expected a list of names, got str"),
        ("situations", ["s1", "s2", "s3", 4], r"situations\[3\]: expected a non-empty name"),
        ("situations", ["s1", "s2", "s3", "s3"], r"situations\[3\]: name 's3' is given twice"),
        ("failures", ["s1"], r"'s1' is given twice|state names must be unique"),
        ("counts.dense.0.0", -1.0, r"counts\.dense\[0\]\[0\]: -1\.0 is not a finite number >= 0"),
        ("counts.dense.0.0", float("inf"), r"counts\.dense\[0\]\[0\]: inf is not a finite"),
        ("counts.dense.0", [1e308, 1e308, 0, 0, 0], r"counts out of 's1' overflow when summed"),
        ("out_of_odd_rows", -3, r"out_of_odd_rows: must be >= 0, got -3"),
        ("out_of_odd_rows", True, r"out_of_odd_rows: expected an integer"),
        ("estimator.alpha", "1", r"estimator\.alpha: expected a finite number, got '1'"),
        ("estimator.name", "magic", r"estimator: estimator must be 'mle' or 'bayes'"),
        ("estimator", {"name": "mle"}, r"estimator: missing field 'alpha'"),
        ("prior", [[0.5]], r"prior: has shape \(1, 1\), expected \(4, 6\)|prior: has shape"),
        ("sink", ["s4"], r"unknown field 'sink'"),
        ("labels", ["a"], r"labels: expected an object of name lists"),
        ("labels", {"x": ["s9"]}, r"label 'x' names unknown states \['s9'\]"),
        ("odd.attributes.0.name", "", r"odd, attributes\[0\]\.name: String should have"),
    ],
)
def test_bad_field_is_named(tmp_path: Path, path: str, value: Any, expected: str) -> None:
    p = write(tmp_path, set_path(base(), path, value))
    with pytest.raises(SaveOddError, match=expected) as info:
        load_any(p)
    message = str(info.value)
    assert message.startswith(str(p)) and "\n" not in message


def test_unsorted_csr_rows_are_canonicalised(tmp_path: Path) -> None:
    data = base()
    csr = data["matrix"]["csr"]
    lo, hi = csr["indptr"][0], csr["indptr"][1]
    csr["indices"][lo:hi] = csr["indices"][lo:hi][::-1]
    csr["data"][lo:hi] = csr["data"][lo:hi][::-1]
    assert np.array_equal(
        load_any(write(tmp_path, data)).dense_matrix(),
        load_any(write(tmp_path / "..", base())).dense_matrix(),
    )


def dense(data: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(data)
    out["matrix"] = {"dense": csr_to_dense(out).tolist()}
    return out


def csr_to_dense(data: dict[str, Any]) -> np.ndarray:
    c = data["matrix"]["csr"]
    P = np.zeros((5, 5))
    for i in range(5):
        for k in range(c["indptr"][i], c["indptr"][i + 1]):
            P[i, c["indices"][k]] = c["data"][k]
    return P


@pytest.mark.parametrize(
    ("row", "new", "expected"),
    [
        (4, [0.5, 0, 0, 0, 0.5], r"failure 'f1' is not absorbing: its row moves to 's1'"),
        (3, [0.5, 0, 0, 0.5, 0], r"sink 's4' is not absorbing: its row moves to 's1'"),
    ],
)
def test_live_failure_or_sink_rows_are_refused(
    tmp_path: Path, row: int, new: list[float], expected: str
) -> None:
    data = dense(base())
    data["matrix"]["dense"][row] = new
    p = write(tmp_path, data)
    with pytest.raises(SaveOddError, match=expected) as info:
        load_any(p)
    assert str(info.value).startswith(str(p))


@pytest.mark.parametrize(
    ("path", "value", "expected"),
    [
        ("failures", ["ttc=short"], r"odd, <document>: failure name 'ttc=short' must be"),
        ("failures.0", "ttc=short", r"failure 'ttc=short' has the name of an ODD attribute label"),
        ("failures", ["sink"], r"odd, <document>: failure name 'sink' clashes"),
        ("labels", {"ttc=short": ["s1"]}, r"label 'ttc=short' has the name of a state"),
        ("labels", {"s2": ["s1"]}, r"label 's2' has the name of a state"),
        ("labels", {"failure": ["s1"]}, r"'failure' is a built-in label"),
        ("names", ["a", "b", "c", "a"], r"names\[3\]: name 'a' is given twice"),
        ("names", ["s2", "b", "c", "d"], r"situation 's1' is named 's2', which is also a state"),
        ("sinks", ["f1"], r"sink 'f1' is not a situation of the model"),
        ("sinks", ["s4", "s4"], r"sinks\[1\]: name 's4' is given twice"),
        ("unseen", ["zz"], r"unseen situation 'zz' is not a situation"),
    ],
)
def test_clashing_names_are_refused(tmp_path: Path, path: str, value: Any, expected: str) -> None:
    data = base()
    if path == "failures":
        data["odd"]["failures"] = dict.fromkeys(value, "")
    p = write(tmp_path, set_path(data, path, value))
    with pytest.raises(SaveOddError, match=expected) as info:
        load_any(p)
    assert str(info.value).startswith(str(p)) and "\n" not in str(info.value)


def test_state_names_must_be_unique_names_the_file(tmp_path: Path) -> None:
    data = dense(base())
    data["failures"] = ["s1"]
    data["odd"] = None
    p = write(tmp_path, data)
    with pytest.raises(SaveOddError, match=r"m\.json.*'s1'") as info:
        load_any(p)
    assert str(info.value).startswith(str(p))


def test_not_utf8_and_deep_json(tmp_path: Path) -> None:
    p = tmp_path / "m.json"
    p.write_bytes(b'{"format": "save-odd/augmented-scg", "x": "\xe9"}')
    with pytest.raises(ScgFormatError, match=r"line 1: SCG file is not UTF-8 text \(byte 0xe9"):
        load_any(p)
    p.write_text("{" + '"a":[' * 10_000)
    with pytest.raises(ScgFormatError, match=r"m\.json: JSON nested 10001 levels deep"):
        load_any(p)


def test_stochastic_rows_still_checked(tmp_path: Path) -> None:
    data = dense(base())
    data["matrix"]["dense"][0] = [0.5, 0.5, 0.5, 0, 0]
    with pytest.raises(NotStochasticError, match=r"row for state 's1' sums to 1\.5"):
        load_any(write(tmp_path, data))


@pytest.mark.parametrize(
    ("kwargs", "expected"),
    [
        ({"names": ["a", "a"]}, r"situations 's1' and 's2' have the same name 'a'"),
        ({"names": ["f1", "b"]}, r"situation 's1' is named 'f1', which is also a state id"),
        ({"sinks": ("s1",)}, r"sink 's1' is not absorbing: its row moves to 's2'"),
        ({"sinks": ("s2", "s2")}, r"name a situation twice"),
        ({"extra_labels": {"sink": frozenset({"s1"})}}, r"'sink' is a built-in label"),
    ],
)
def test_model_validation_at_library_level(kwargs: dict[str, Any], expected: str) -> None:
    P = np.array([[0.5, 0.5, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    with pytest.raises(SaveOddError, match=expected):
        AugmentedSCG(situations=("s1", "s2"), failures=("f1",), matrix=P, **kwargs)


def test_failure_rows_must_absorb_at_library_level() -> None:
    P = np.array([[0.5, 0.5], [0.25, 0.75]])
    with pytest.raises(SaveOddError, match=r"failure 'f1' is not absorbing"):
        AugmentedSCG(situations=("s1",), failures=("f1",), matrix=P)


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        (float("inf"), r"counts must be finite non-negative numbers"),
        (float("nan"), r"counts must be finite non-negative numbers"),
        (-1.0, r"counts must be finite non-negative numbers"),
        (1e308, r"the counts out of 's1' overflow when summed"),
    ],
)
def test_from_counts_refuses_bad_counts(value: float, expected: str) -> None:
    c = np.array([[value, 1e308, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    if value != 1e308:
        c[0, 1] = 1.0
    with pytest.raises(SaveOddError, match=expected):
        AugmentedSCG.from_counts(c, situations=["s1", "s2"], failures=["f1"])


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for k, v in node.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node[:3]):
            out += _paths(v, (*prefix, i))
    return out


JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from(["s1", "f1", "", "ttc=short", "csr", "dense"]),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner, max_size=3)
    ),
    max_leaves=8,
)


@settings(deadline=None, max_examples=150)
@given(st.data())
def test_any_mutation_loads_or_is_one_library_error(data: st.DataObject) -> None:
    import tempfile

    doc = base()
    path = data.draw(st.sampled_from(_paths(doc)))
    value = data.draw(JSON_VALUES)
    node: Any = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.json"
        p.write_text(json.dumps(doc))
        try:
            load_any(p)
        except SaveOddError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(str(p))
