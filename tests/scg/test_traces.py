from __future__ import annotations

import re
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd import ODD, AugmentedSCG, TraceError
from save_odd.scg import count_transitions

ODD_TEXT = {
    "name": "t",
    "attributes": [
        {"name": "d", "values": ["none", "low"], "bins": {"observe": "n", "edges": [1]}},
        {"name": "ttc", "values": ["short", "long"]},
    ],
    "exclude": [{"d": "none", "ttc": "short"}],
    "failures": {"f1": "", "f2": ""},
}


@pytest.fixture
def odd() -> ODD:
    return ODD.from_dict(ODD_TEXT)


def test_ticks_and_changes(odd: ODD) -> None:
    t = pd.DataFrame(
        {
            "episode": [0, 0, 0, 0, 1, 1],
            "step": [0, 1, 2, 3, 0, 1],
            "situation": ["s1", "s1", "s2", "s3", "s3", "d=low,ttc=short"],
            "failure": ["", "", "", "f2", "", ""],
        }
    )
    c = count_transitions(odd, t).counts
    s1, s2, s3, _f1, f2 = range(5)
    assert c[s1, s1] == 1 and c[s1, s2] == 1 and c[s2, s3] == 1 and c[s3, f2] == 1
    assert c[s3, s2] == 1 and c.sum() == 5
    c = count_transitions(odd, t, count="changes").counts
    assert c[s1, s1] == 0 and c.sum() == 4


def test_raw_observations_and_out_of_odd_break_chain(odd: ODD) -> None:
    t = pd.DataFrame(
        {
            "episode": [0, 0, 0, 0],
            "step": [0, 1, 2, 3],
            "n": [0, 2, 0, 2],
            "ttc": ["long", "long", "short", "short"],
            "failure": ["", "", "", ""],
        }
    )
    counted = count_transitions(odd, t)
    # row 2 is (none, short): excluded, so 1->2 and 2->3 are not counted
    assert counted.out_of_odd_rows == 1
    assert counted.counts.sum() == 1 and counted.counts[0, 2] == 1


def test_unsorted_rows_are_ordered_by_step(odd: ODD) -> None:
    t = pd.DataFrame({"episode": [0, 0, 0], "step": [2, 0, 1], "situation": ["s3", "s1", "s2"]})
    c = count_transitions(odd, t).counts
    assert c[0, 1] == 1 and c[1, 2] == 1 and c.sum() == 2


@pytest.mark.parametrize(
    ("frame", "match"),
    [
        (
            {"episode": [0, 0], "step": [0, 1], "situation": ["s1", "s9"]},
            r"line 3: unknown situation 's9'",
        ),
        (
            {"episode": [0, 0], "step": [0, 1], "situation": ["s1", "s2"], "failure": ["", "f7"]},
            r"line 3: unknown failure 'f7'",
        ),
        (
            {"episode": [0, 0], "step": [0, 1.5], "situation": ["s1", "s2"]},
            r"line 3: step 1.5 is not an integer",
        ),
        (
            {"episode": [0, 0], "step": [0, 0], "situation": ["s1", "s2"]},
            r"line 3: duplicate step 0",
        ),
        (  # values as a person writes them: episode 7, not np.int64(7)
            {"episode": [7, 7], "step": [0, 0], "situation": ["s1", "s2"]},
            r"duplicate step 0 in episode 7$",
        ),
        (
            {"episode": [0, 0], "step": [0, 1], "situation": ["s1", "s2"], "failure": ["f1", ""]},
            r"line 3: row after a failure",
        ),
        ({"episode": [0, 0], "situation": ["s1", "s2"]}, r"missing column 'step'"),
        ({"episode": [0], "step": [0], "d": ["low"]}, r"missing column 'ttc'"),
        (
            {"episode": [0], "step": [0], "n": ["x"], "ttc": ["long"]},
            r"line 2: column 'n' value 'x'",
        ),
    ],
)
def test_bad_rows_name_file_row_and_value(
    odd: ODD, tmp_path: Path, frame: dict[str, list[object]], match: str
) -> None:
    path = tmp_path / "t.csv"
    pd.DataFrame(frame).to_csv(path, index=False)
    with pytest.raises(TraceError, match=match) as info:
        AugmentedSCG.from_traces(odd, path)
    assert str(path) in str(info.value)


def test_parquet_and_csv_agree(odd: ODD, tmp_path: Path) -> None:
    t = pd.DataFrame(
        {
            "episode": [0, 0, 0, 1, 1],
            "step": [0, 1, 2, 0, 1],
            "situation": ["s1", "s2", "s3", "s2", "s2"],
            "failure": ["", "", "f1", "", ""],
        }
    )
    t.to_csv(tmp_path / "t.csv", index=False)
    t.to_parquet(tmp_path / "t.parquet")
    a = AugmentedSCG.from_traces(odd, tmp_path / "t.csv", estimator="mle")
    b = AugmentedSCG.from_traces(odd, tmp_path / "t.parquet", estimator="mle")
    assert np.array_equal(a.counts, b.counts) and np.array_equal(a.matrix, b.matrix)


@st.composite
def traces(draw: st.DrawFn) -> pd.DataFrame:
    rows = []
    for ep in range(draw(st.integers(1, 6))):
        length = draw(st.integers(1, 12))
        sits = draw(st.lists(st.sampled_from(["s1", "s2", "s3"]), min_size=length, max_size=length))
        fail = draw(st.sampled_from(["", "", "f1", "f2"]))
        for k, s in enumerate(sits):
            rows.append(
                {
                    "episode": ep,
                    "step": k,
                    "situation": s,
                    "failure": fail if k == length - 1 else "",
                }
            )
    return pd.DataFrame(rows)


@given(traces(), st.sampled_from(["mle", "bayes"]))
@settings(max_examples=60, deadline=None)
def test_counts_conserved_and_rows_stochastic(t: pd.DataFrame, estimator: str) -> None:
    odd = ODD.from_dict(ODD_TEXT)
    scg = AugmentedSCG.from_traces(odd, t, estimator=estimator)  # type: ignore[arg-type]
    n_eps = t["episode"].nunique()
    n_fail = int((t["failure"] != "").sum())
    # every row but the first of each episode is a transition, plus one per failure
    assert scg.counts is not None
    assert scg.counts.sum() == len(t) - n_eps + n_fail
    assert np.allclose(scg.matrix.sum(axis=1), 1.0)
    assert (scg.matrix >= 0).all()
    assert np.array_equal(scg.matrix[3:], np.eye(5)[3:])  # failures absorb


# -- streaming files in batches ------------------------------------------------------------

BIG_ODD = {  # 4 x 5 x 4 x 5 = 400 situations: counts are stored as CSR
    "name": "big",
    "attributes": [
        {"name": "a", "values": ["a0", "a1", "a2", "a3"]},
        {"name": "b", "values": ["b0", "b1", "b2", "b3", "b4"]},
        {"name": "c", "values": ["c0", "c1", "c2", "c3"]},
        {"name": "d", "values": ["d0", "d1", "d2", "d3", "d4"]},
    ],
    "exclude": [{"a": "a3", "d": "d4"}],
    "failures": {"f1": "", "f2": ""},
}


def _random_walks(seed: int, episodes: int, length: int, *, shuffle: bool) -> pd.DataFrame:
    """Attribute-valued walks on BIG_ODD (with out-of-ODD values), rows optionally shuffled."""
    rng = np.random.default_rng(seed)
    n = episodes * length
    cols: dict[str, object] = {
        "episode": np.repeat([f"e{k}" for k in range(episodes)], length),
        "step": np.tile(np.arange(length) * 3 - 5, episodes),
    }
    for a in BIG_ODD["attributes"]:  # type: ignore[attr-defined]
        values = [*a["values"], "outside"] if a["name"] == "b" else a["values"]
        cols[a["name"]] = rng.choice(values, n, p=None)
    failure = np.full(n, "", dtype=object)
    last = np.arange(length - 1, n, length)
    failure[last] = rng.choice(["", "f1", "f2"], last.size)
    cols["failure"] = failure
    table = pd.DataFrame(cols)
    return table.sample(frac=1.0, random_state=seed) if shuffle else table


def _reference_counts(odd: ODD, table: pd.DataFrame) -> np.ndarray:
    """The counts by a plain loop over episodes: the definition, not the vectorised code."""
    n_states = len(odd.situations) + len(odd.failures)
    out = np.zeros((n_states, n_states))
    for _, ep in table.groupby("episode", sort=False):
        ep = ep.sort_values("step")
        prev = -1
        for _, row in ep.iterrows():
            s = odd.classify({a.name: row[a.name] for a in odd.attributes})
            cur = s.index if s else -1
            if prev >= 0 and cur >= 0:
                out[prev, cur] += 1
            if row["failure"] and cur >= 0:
                out[cur, len(odd.situations) + odd.failures.index(row["failure"])] += 1
            prev = cur
    return out


def test_big_model_counts_are_sparse_and_exact() -> None:
    odd = ODD.from_dict(BIG_ODD)
    table = _random_walks(3, episodes=40, length=30, shuffle=True)
    counted = count_transitions(odd, table)
    assert isinstance(counted.counts, sp.csr_array)
    assert counted.counts.shape == (len(odd.situations) + 2,) * 2
    assert np.array_equal(counted.counts.toarray(), _reference_counts(odd, table))
    assert counted.episodes == 40 and counted.rows == 1200


@given(
    seed=st.integers(0, 2**16),
    row_group=st.integers(1, 300),
    batch=st.integers(1, 400),
    shuffle=st.booleans(),
    kind=st.sampled_from([".parquet", ".csv", ".csv.gz"]),
)
@settings(max_examples=25, deadline=None)
def test_streaming_equals_whole_table(
    seed: int, row_group: int, batch: int, shuffle: bool, kind: str
) -> None:
    odd = ODD.from_dict(BIG_ODD)
    table = _random_walks(seed, episodes=6, length=25, shuffle=shuffle)
    whole = count_transitions(odd, table)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"t{kind}"
        if kind == ".parquet":
            table.to_parquet(path, row_group_size=row_group)
        else:
            table.to_csv(path, index=False)
        streamed = count_transitions(odd, path, batch_rows=batch)
    assert (streamed.counts != whole.counts).nnz == 0
    assert (streamed.rows, streamed.episodes, streamed.out_of_odd_rows, streamed.failures) == (
        whole.rows,
        whole.episodes,
        whole.out_of_odd_rows,
        whole.failures,
    )


@pytest.mark.parametrize("kind", [".csv", ".parquet"])
@pytest.mark.parametrize(
    ("rows", "match"),
    [
        ([("e", 0, "s1", ""), ("e", 1, "s2", ""), ("e", 2, "s9", "")], "unknown situation 's9'"),
        ([("e", 0, "s1", ""), ("e", 1, "s2", ""), ("e", 1, "s3", "")], "duplicate step 1 in"),
        ([("e", 0, "s1", ""), ("e", 1, "s2", "f1"), ("e", 2, "s3", "")], "row after a failure"),
        ([("e", 0, "s1", ""), ("e", 1, "s2", ""), ("e", 2, "s3", "f7")], "unknown failure 'f7'"),
    ],
)
def test_errors_in_a_later_batch_name_the_row_of_the_file(
    odd: ODD, tmp_path: Path, kind: str, rows: list[tuple[object, ...]], match: str
) -> None:
    table = pd.DataFrame(rows, columns=["episode", "step", "situation", "failure"])
    path = tmp_path / f"t{kind}"
    if kind == ".csv":
        table.to_csv(path, index=False)
    else:
        table.to_parquet(path, row_group_size=1)
    where = "line 4" if kind == ".csv" else "row 3"
    with pytest.raises(TraceError, match=rf"^{re.escape(str(path))}, {where}: {match}"):
        count_transitions(odd, path, batch_rows=1)


@pytest.mark.parametrize(
    ("name", "content", "match"),
    [
        ("t.parquet", b"PAR1 this is not parquet", "cannot read traces"),
        ("t.parquet", None, "no such trace file"),
        ("t.csv", b"episode,situation\n0,s1\n", "missing column 'step'"),
    ],
)
def test_unreadable_trace_files_are_one_line(
    odd: ODD, tmp_path: Path, name: str, content: bytes | None, match: str
) -> None:
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(TraceError, match=match) as info:
        count_transitions(odd, path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


def test_only_the_needed_columns_are_read(odd: ODD, tmp_path: Path) -> None:
    table = pd.DataFrame(
        {"episode": [0, 0], "step": [0, 1], "situation": ["s1", "s2"], "junk": ["x", "y"]}
    )
    table.to_parquet(tmp_path / "t.parquet")
    counted = count_transitions(odd, tmp_path / "t.parquet")
    assert counted.counts[0, 1] == 1 and counted.counts.sum() == 1


def test_batch_rows_must_be_positive(odd: ODD, tmp_path: Path) -> None:
    pd.DataFrame({"episode": [0], "step": [0], "situation": ["s1"]}).to_csv(
        tmp_path / "t.csv", index=False
    )
    with pytest.raises(TraceError, match="batch_rows must be >= 1"):
        count_transitions(odd, tmp_path / "t.csv", batch_rows=0)
