from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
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
