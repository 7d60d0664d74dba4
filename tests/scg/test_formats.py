from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd import AugmentedSCG, NotStochasticError, load_any
from save_odd.errors import ScgFormatError


def test_authors_coverage_grid_loads_its_probabilities(paper_dir: Path) -> None:
    path = paper_dir / "coverageGrid.csv"
    scg = AugmentedSCG.from_csv(path)
    assert scg.situations == ("s1", "s2", "s3", "s4", "s5") and scg.failures == ("f1", "f2")
    with path.open() as fh:
        for row in csv.DictReader(fh):
            i, j = scg.index(row["Situation"]), scg.index(row["Next"])
            assert scg.dense_matrix()[i, j] == float(row["Probability"])


@pytest.mark.parametrize("k", range(20))
def test_authors_count_matrices_load(paper_dir: Path, k: int) -> None:
    path = paper_dir / f"pre-deploy-counts-{k}.csv"
    scg = load_any(path)
    raw = pd.read_csv(path, index_col=0)
    assert scg.situations == ("s0", "s1", "s2", "s3", "s4")
    for s in scg.situations:
        row = raw.loc[s]
        for t in scg.states:
            assert scg.dense_matrix()[scg.index(s), scg.index(t)] == row[t] / row.sum()
    assert scg.dense_matrix()[5:].tolist() == np.eye(7)[5:].tolist()


def test_authors_deployment_model_loads(paper_dir: Path) -> None:
    scg = load_any(paper_dir / "rq1-variant20-deployment.csv")
    assert scg.dense_matrix()[0, scg.index("f2")] == 0.9999812965943085


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("Situation,Next,Probability\ns1,s1,0.5\ns1,f1,x\n", r"line 3: probability 'x'"),
        ("Situation,Next,Probability\ns1,s1,0.5\ns1,f1,0.4\n", r"row for state 's1' sums to 0.9"),
        ("Situation,Next,Probability\ns1,q1,1.0\n", r"state 'q1' starts with neither"),
        ("a,b,c\n", r"line 1: expected header"),
        (",f1,s0\nf1,0,0\ns0,1\n", r"line 3: expected 3 fields"),
    ],
)
def test_bad_authors_csv(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises((ScgFormatError, NotStochasticError), match=match) as info:
        load_any(p)
    assert str(p) in str(info.value)


def test_bad_json(tmp_path: Path) -> None:
    p = tmp_path / "x.json"
    p.write_text('{"format": "save-odd/augmented-scg", "version": 99}')
    with pytest.raises(ScgFormatError, match="version 99 is not supported"):
        load_any(p)
    p.write_text("{oops")
    with pytest.raises(ScgFormatError, match="line 1: not valid JSON"):
        load_any(p)


@given(st.integers(1, 8), st.integers(0, 3), st.integers(0, 2**32 - 1), st.booleans())
@settings(max_examples=40, deadline=None)
def test_json_round_trip_exact(n: int, f: int, seed: int, counts: bool) -> None:
    import tempfile

    rng = np.random.default_rng(seed)
    sits = [f"s{i + 1}" for i in range(n)]
    fails = [f"f{i + 1}" for i in range(f)]
    if counts:
        c = rng.integers(0, 20, (n + f, n + f)).astype(float)
        scg = AugmentedSCG.from_counts(
            c, situations=sits, failures=fails, estimator="bayes", alpha=0.3
        ).with_sinks(sits[:1])
    else:
        P = rng.random((n + f, n + f))
        P /= P.sum(axis=1, keepdims=True)
        scg = AugmentedSCG.from_matrix(
            P, states=sits + fails, failures=fails, labels={"out_of_odd": sits[-1:]}
        )
    with tempfile.TemporaryDirectory() as d:
        scg.save(Path(d) / "m.json")
        back = AugmentedSCG.load(Path(d) / "m.json")
    assert back.states == scg.states and back.sinks == scg.sinks
    assert np.array_equal(back.dense_matrix(), scg.dense_matrix())
    assert (back.counts is None) == (scg.counts is None)
    if scg.counts is not None:
        assert np.array_equal(back.counts, scg.counts)
    assert back.estimator == scg.estimator and back.extra_labels == scg.extra_labels
