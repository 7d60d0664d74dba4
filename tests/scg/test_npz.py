"""The binary SCG format: exact round trips for every storage, one-line errors for bad files."""

from __future__ import annotations

import json
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd import ODD, AugmentedSCG, load_any
from save_odd.errors import SaveOddError, ScgFormatError
from save_odd.scg.header import FORMAT_NAME
from save_odd.scg.lowrank import SparsePlusRankOne
from save_odd.scg.npz import FROM_ODD, csr_arrays, read_npz, write_npz

ODD_DATA = {
    "name": "t",
    "attributes": [
        {"name": "a", "values": [f"a{i}" for i in range(7)]},
        {"name": "b", "values": [f"b{i}" for i in range(7)]},
        {"name": "c", "values": [f"c{i}" for i in range(7)]},
    ],
    "exclude": [{"a": "a6", "b": "b6"}],
    "failures": {"f1": "", "f2": ""},
}


def equal(a: Any, b: Any) -> bool:
    """Same storage, same entries, bit for bit."""
    if a is None or b is None:
        return a is None and b is None
    if isinstance(a, SparsePlusRankOne):
        return (
            isinstance(b, SparsePlusRankOne)
            and (a.sparse != b.sparse).nnz == 0
            and np.array_equal(a.spread, b.spread)
            and np.array_equal(a.weights, b.weights)
        )
    if sp.issparse(a):
        return sp.issparse(b) and a.shape == b.shape and (a != b).nnz == 0
    return isinstance(b, np.ndarray) and np.array_equal(a, b)


def same_model(a: AugmentedSCG, b: AugmentedSCG) -> None:
    assert a.states == b.states and a.names == b.names and a.sinks == b.sinks
    assert equal(a.matrix, b.matrix) and equal(a.counts, b.counts) and equal(a.prior, b.prior)
    assert a.estimator == b.estimator and a.extra_labels == b.extra_labels
    assert a.unseen == b.unseen and a.out_of_odd_rows == b.out_of_odd_rows
    assert (a.odd is None) == (b.odd is None)
    if a.odd is not None and b.odd is not None:
        assert a.odd.to_dict() == b.odd.to_dict()
    assert getattr(a, "prior_dominated", ()) == getattr(b, "prior_dominated", ())


def round_trip(scg: AugmentedSCG, suffix: str = ".npz") -> AugmentedSCG:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"m{suffix}"
        scg.save(path)
        return AugmentedSCG.load(path)


def sparse_model(seed: int = 0) -> AugmentedSCG:
    """A 340-situation model of the ODD with a sparse matrix, sinks, labels and counts."""
    odd = ODD.from_dict(ODD_DATA)
    rng = np.random.default_rng(seed)
    n_sit = len(odd.situations)
    n = n_sit + 2
    rows = np.repeat(np.arange(n_sit), 5)
    cols = rng.integers(0, n, rows.size)
    counts = sp.csr_array((rng.integers(1, 9, rows.size).astype(float), (rows, cols)), (n, n))
    dense_counts = counts.toarray()
    scg = AugmentedSCG.from_counts(
        dense_counts,
        situations=odd.situation_ids(),
        failures=odd.failures,
        estimator="mle",
        names=odd.situation_names(),
        odd=odd,
        out_of_odd_rows=7,
    )
    assert scg.is_sparse
    return AugmentedSCG(
        situations=scg.situations,
        failures=scg.failures,
        matrix=scg.matrix,
        counts=sp.csr_array(counts),
        names=scg.names,
        extra_labels={"out_of_odd": frozenset(scg.situations[:3])},
        estimator=scg.estimator,
        unseen=scg.unseen,
        odd=odd,
        out_of_odd_rows=7,
    ).with_sinks(["s5", "s2"])


def test_sparse_model_round_trips_exactly_and_lists_no_ids(tmp_path: Path) -> None:
    scg = sparse_model()
    path = tmp_path / "m.npz"
    scg.save(path)
    back = AugmentedSCG.load(path)
    same_model(scg, back)
    with read_npz(path) as f:  # the ids and names are the ODD's grid: not stored
        assert f.header["situations"] == FROM_ODD and f.header["names"] == FROM_ODD
        assert f.header["matrix"] == "csr" and f.header["counts"] == "csr"
        assert f.array("matrix.indices", kind="iu", ndim=1).dtype == np.int32
    assert load_any(path).states == scg.states
    copy = tmp_path / "m.model"  # load_any knows the format by its content too
    copy.write_bytes(path.read_bytes())
    same_model(load_any(copy), scg)


def test_json_stores_sparse_counts_as_csr(tmp_path: Path) -> None:
    scg = sparse_model(1)
    path = tmp_path / "m.json"
    scg.save(path)
    data = json.loads(path.read_text())
    assert "csr" in data["counts"] and "csr" in data["matrix"]
    same_model(scg, AugmentedSCG.load(path))


@given(st.integers(1, 8), st.integers(0, 3), st.integers(0, 2**32 - 1), st.booleans())
@settings(max_examples=30, deadline=None)
def test_small_dense_models_round_trip_exactly(n: int, f: int, seed: int, bayes: bool) -> None:
    rng = np.random.default_rng(seed)
    sits = [f"s{i + 1}" for i in range(n)]
    fails = [f"f{i + 1}" for i in range(f)]
    c = rng.integers(0, 20, (n + f, n + f)).astype(float)
    c[0] = 0.0  # an unseen situation
    prior = AugmentedSCG.from_counts(c + 1.0, situations=sits, failures=fails, estimator="mle")
    scg = AugmentedSCG.from_counts(
        c,
        situations=sits,
        failures=fails,
        estimator="bayes" if bayes else "mle",
        alpha=0.3,
        unseen="uniform",
        prior=prior if bayes else None,
        prior_weight=2.5 if bayes else None,
        names=[f"n{i}" for i in range(n)],
        labels={"out_of_odd": sits[-1:]},
    ).with_sinks(sits[-1:])
    back = round_trip(scg)
    same_model(scg, back)
    assert isinstance(back.matrix, np.ndarray)


def test_a_rank_one_matrix_file_loads_as_its_entries(tmp_path: Path) -> None:
    """A matrix stored as its rank-one parts reads back with exactly those parts' entries."""
    n = 5
    rng = np.random.default_rng(4)
    counts = np.zeros((n, n))
    counts[:3, :3] = rng.integers(0, 5, (3, 3))
    w = 1.0 / (counts.sum(axis=1) + 0.5 * n)
    w[3:] = 0.0
    sparse = sp.csr_array(counts * w[:, None] + np.diag([0, 0, 0, 1.0, 1.0]))
    op = SparsePlusRankOne.uniform(sparse, 0.5 * w)
    header = {
        "format": FORMAT_NAME,
        "version": 1,
        "situations": ["s1", "s2", "s3"],
        "failures": ["f1", "f2"],
        "matrix": "rank_one",
        **{"counts": None, "prior": None},
    }
    arrays = {
        **csr_arrays(op.sparse, "matrix"),
        "matrix.spread": op.spread,
        "matrix.weights": op.weights,
    }
    write_npz(tmp_path / "r.npz", header, arrays)
    back = AugmentedSCG.load(tmp_path / "r.npz")
    if isinstance(back.matrix, SparsePlusRankOne):  # a model that keeps the rank-one form
        assert equal(back.matrix, op)
    else:
        assert np.array_equal(back.dense_matrix(), op.toarray())


def rank_one_model() -> AugmentedSCG:
    """A bayes model over all states of the 340-situation ODD (rank-one where supported)."""
    odd = ODD.from_dict(ODD_DATA)
    counts = sparse_model().counts
    scg = AugmentedSCG.from_counts(
        counts,
        situations=odd.situation_ids(),
        failures=odd.failures,
        estimator="bayes",
        alpha=0.5,
        names=odd.situation_names(),
        odd=odd,
    )
    return scg.with_sinks(["s3"])


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_rank_one_models_round_trip_exactly(suffix: str) -> None:
    scg = rank_one_model()  # sparse counts, the uniform prior kept as one rank-one term
    assert isinstance(scg.matrix, SparsePlusRankOne)
    back = round_trip(scg, suffix)
    assert isinstance(back.matrix, SparsePlusRankOne)
    same_model(scg, back)


def test_json_refuses_big_models_and_names_npz(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import save_odd.scg.formats as formats

    scg = sparse_model()
    entries = formats.json_entries(scg)
    monkeypatch.setattr(formats, "MAX_JSON_ENTRIES", entries - 1)
    with pytest.raises(ScgFormatError, match=rf"{entries:,} numbers .* save it as \.npz") as info:
        scg.save(tmp_path / "m.json")
    assert str(tmp_path / "m.json") in str(info.value) and not (tmp_path / "m.json").exists()
    scg.save(tmp_path / "m.npz")  # no limit on the binary form
    monkeypatch.setattr(formats, "MAX_JSON_ENTRIES", entries)
    scg.save(tmp_path / "m.json")


# -- bad files --------------------------------------------------------------------------------


def good_file(tmp_path: Path) -> tuple[Path, dict[str, Any], dict[str, np.ndarray]]:
    path = tmp_path / "m.npz"
    sparse_model().save(path)
    with read_npz(path) as f:
        header = dict(f.header)
        arrays = {k: f.array(k, kind="iuf", ndim=f._file[k].ndim) for k in f.names if k != "header"}
    return path, header, arrays


def _set(header: dict[str, Any], arrays: dict[str, np.ndarray], key: str, value: Any) -> None:
    if key.startswith("header."):
        header[key.removeprefix("header.")] = value
    elif value is None:
        del arrays[key]
    else:
        arrays[key] = value(arrays[key]) if callable(value) else value


@pytest.mark.parametrize(
    ("key", "value", "expected"),
    [
        ("header.version", 7, "version 7 is not supported"),
        ("header.format", "x", "not a save-odd/augmented-scg file"),
        ("header.matrix", "coo", "matrix: storage 'coo' is not one of"),
        ("header.surprise", 1, "unknown field 'surprise'"),
        ("header.situations", 3, "situations: expected a list of names"),
        ("header.odd", None, "situations: 'odd' needs the file's odd field"),
        ("header.estimator", {"name": "mle"}, "estimator: missing field 'alpha'"),
        ("matrix.indices", None, "matrix.indices: missing array"),
        ("matrix.indices", np.array(["a"]), "matrix.indices: expected a 1-d array of kind"),
        ("matrix.indptr", np.array([0, 1]), "matrix.indptr: has 2 entries, expected 339"),
        ("matrix.data", np.full(1, np.nan), "matrix: indices has"),
        ("counts.indices", lambda a: a + 10**6, r"counts.indices\[0\]: 100\d+ is not a column"),
        ("counts.data", lambda a: -a, r"counts.data\[0\]: -\d\.0 is not a finite number >= 0"),
        ("matrix.data", lambda a: a * np.nan, r"matrix.data\[0\]: nan is not a finite number"),
        ("counts.indptr", lambda a: a[::-1], r"counts.indptr\[0\]: must be 0"),
        ("counts.indptr", lambda a: np.r_[a[:-1], a[-1] + 1], r"indptr\[338\]: must equal"),
    ],
)
def test_bad_fields_are_named(tmp_path: Path, key: str, value: Any, expected: str) -> None:
    path, header, arrays = good_file(tmp_path)
    _set(header, arrays, key, value)
    write_npz(path, header, arrays)
    with pytest.raises(SaveOddError, match=expected) as info:
        AugmentedSCG.load(path)
    message = str(info.value)
    assert message.startswith(str(path)) and "\n" not in message


def test_pickles_are_never_loaded(tmp_path: Path) -> None:
    path = tmp_path / "m.npz"
    with path.open("wb") as fh:
        np.savez(fh, header=np.frombuffer(b"{}", dtype=np.uint8), matrix=np.array([{}, 1]))
    with (
        pytest.raises(ScgFormatError, match=r"m\.npz, matrix: cannot read .*pickle"),
        read_npz(path) as f,
    ):
        f.array("matrix", kind="f", ndim=1)


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (b"", "not a readable .npz file"),
        (b"PK\x03\x04 not really a zip", "not a readable .npz file"),
        (b"\x93NUMPY\x01\x00", "not a readable .npz file"),
        (None, "no such file"),
    ],
)
def test_unreadable_files(tmp_path: Path, content: bytes | None, expected: str) -> None:
    path = tmp_path / "m.npz"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(ScgFormatError, match=expected) as info:
        AugmentedSCG.load(path)
    assert "\n" not in str(info.value)


def test_an_archive_that_decompresses_past_the_limit_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A small compressed file may unpack to anything: its members' sizes are checked first."""
    import save_odd.scg.npz as npz

    path = tmp_path / "m.npz"
    with path.open("wb") as fh:
        np.savez_compressed(fh, header=np.frombuffer(b"{}", dtype=np.uint8), m=np.zeros(10_000))
    assert path.stat().st_size < 2_000
    monkeypatch.setattr(npz, "DATA_LIMIT", 2_000)
    with pytest.raises(ScgFormatError, match=r"m\.npz: its arrays decompress to \d+ bytes") as info:
        AugmentedSCG.load(path)
    assert "\n" not in str(info.value)


def test_header_must_be_a_json_object(tmp_path: Path) -> None:
    path = tmp_path / "m.npz"
    with path.open("wb") as fh:
        np.savez(fh, header=np.frombuffer(b"[1, 2]", dtype=np.uint8))
    with pytest.raises(ScgFormatError, match=r"m\.npz, header: expected a JSON object"):
        AugmentedSCG.load(path)
    with path.open("wb") as fh:
        np.savez(fh, header=np.frombuffer(b"{oops", dtype=np.uint8))
    with pytest.raises(ScgFormatError, match=r"m\.npz, header: not a JSON header"):
        AugmentedSCG.load(path)


@given(cut=st.floats(0.0, 1.0, exclude_max=True), flip=st.integers(0, 2**31))
@settings(max_examples=40, deadline=None)
def test_truncated_or_corrupt_files_are_one_line(cut: float, flip: int) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "m.npz"
        sparse_model().save(path)
        data = bytearray(path.read_bytes())
        if flip % 2:
            data = data[: int(cut * len(data))]
        else:
            data[int(cut * len(data))] ^= 1 + flip % 255
        path.write_bytes(bytes(data))
        try:
            AugmentedSCG.load(path)
        except SaveOddError as exc:  # or a flip that changed nothing that is read
            assert "\n" not in str(exc) and str(exc).startswith(str(path))
        except zipfile.BadZipFile as exc:  # pragma: no cover - would be a bug
            raise AssertionError(f"raw zip error escaped: {exc}") from None


def test_an_array_header_numpy_cannot_tokenize_is_one_line(tmp_path: Path) -> None:
    """A flipped byte that leaves an array header unparsable (numpy's tokenizer raises
    ``TokenError``, no ``ValueError``; found by the fuzz case above in CI) is one line."""
    path = tmp_path / "m.npz"
    sparse_model().save(path)
    data = path.read_bytes()
    start = data.rindex(b"'shape': (")  # the last array: large, its header parsed before its CRC
    end = data.index(b"}", start)
    path.write_bytes(data[:end] + b"|" + data[end + 1 :])
    with pytest.raises(SaveOddError) as info:
        AugmentedSCG.load(path)
    assert "\n" not in str(info.value) and str(info.value).startswith(str(path))


def test_checked_csr_sorts_rows_and_names_a_repeated_column() -> None:
    from save_odd.scg.npz import checked_csr

    indptr, indices = np.array([0, 2, 3, 5]), np.array([2, 0, 1, 3, 0])
    data = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    m = checked_csr(indptr, indices, data, (3, 4), "m")
    assert m.toarray().tolist() == [[2, 0, 1, 0], [0, 3, 0, 0], [5, 0, 0, 4]]
    assert m.has_sorted_indices
    with pytest.raises(ScgFormatError, match=r"^m: row 2 lists column 0 twice$"):
        checked_csr(indptr, np.array([2, 0, 1, 0, 0]), data, (3, 4), "m")
    with pytest.raises(ScgFormatError, match=r"^m.indptr\[2\]: 1 is less than"):
        checked_csr(np.array([0, 2, 1, 5]), indices, data, (3, 4), "m")
    empty = checked_csr(np.zeros(4, dtype=np.int64), np.zeros(0), np.zeros(0), (3, 4), "m")
    assert empty.nnz == 0
