"""The lazy Situation Coverage Grid equals the list of situations it replaces."""

from __future__ import annotations

import itertools
import tracemalloc

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, reject, settings
from hypothesis import strategies as st

from save_odd import ODD, OddSpecError, Situation, UnknownStateError
from save_odd.odd.grid import SituationGrid


@st.composite
def odds(draw: st.DrawFn) -> ODD:
    n_attr = draw(st.integers(1, 4))
    attrs = [
        {"name": f"a{i}", "values": [f"v{j}" for j in range(draw(st.integers(1, 4)))]}
        for i in range(n_attr)
    ]
    excl = []
    for _ in range(draw(st.integers(0, 3))):
        picked = draw(st.lists(st.sampled_from(attrs), min_size=1, max_size=2, unique_by=id))
        excl.append({a["name"]: draw(st.sampled_from(a["values"])) for a in picked})
    spec = {"name": "r", "attributes": attrs, "exclude": excl, "failures": {"f1": ""}}
    try:
        return ODD.from_dict(spec)
    except OddSpecError:  # everything excluded: draw again
        reject()


def eager(odd: ODD) -> list[Situation]:
    """The situations as the eager grid built them (the old implementation)."""
    names = odd.attribute_names
    out: list[Situation] = []
    for combo in itertools.product(*(a.values for a in odd.attributes)):
        assignment = dict(zip(names, combo, strict=True))
        if any(all(assignment[k] == v for k, v in ex.items()) for ex in odd.spec.exclude):
            continue
        out.append(Situation(f"s{len(out) + 1}", len(out), names, combo))
    return out


@given(odds())
@settings(max_examples=80, deadline=None)
def test_lazy_situations_equal_the_old_list(odd: ODD) -> None:
    old = eager(odd)
    grid = odd.situations
    assert len(grid) == len(old) and list(grid) == old and grid == old
    assert [grid[i] for i in range(len(old))] == old
    assert grid[-1] == old[-1] and grid[1:3] == tuple(old[1:3])
    assert odd.situation_ids() == [s.id for s in old]
    assert odd.situation_names() == [s.name for s in old]
    for s in old:
        assert odd.situation(s.id) == s and odd.situation(s.name) == s
        assert odd.situation_index(s.name) == s.index and s in grid
    labels = odd.labels()
    for j, a in enumerate(odd.attributes):
        for v in a.values:
            assert labels[f"{a.name}={v}"].tolist() == [s.values[j] == v for s in old]


@pytest.mark.parametrize(
    "key",
    ["s0", "s01", "s4", "s", "s-1", "s\u0663", "a=x", "a=x,b=w", "a=x,b=u", "b=u,a=x", "a=x,b=u,"],
)
def test_keys_that_are_no_situation(key: str) -> None:
    grid = SituationGrid(("a", "b"), (("x", "y"), ("u", "v")), [{"a": "x", "b": "u"}])
    assert len(grid) == 3
    assert grid.index_of(key) == -1


def test_unknown_key_is_one_line() -> None:
    odd = ODD.from_dict({"name": "t", "attributes": [{"name": "a", "values": ["x", "y"]}]})
    with pytest.raises(UnknownStateError, match=r"'s3' is not a situation of ODD 't'"):
        odd.situation("s3")
    with pytest.raises(IndexError):
        odd.situations[2]


def test_a_million_situations_hold_no_million_objects() -> None:
    attrs = [{"name": f"a{i}", "values": [f"v{j}" for j in range(10)]} for i in range(6)]
    tracemalloc.start()
    try:
        odd = ODD.from_dict({"name": "m", "attributes": attrs, "exclude": [{"a0": "v9"}]})
        grid = odd.situations
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(grid) == 900_000
    assert peak < 64 * 2**20  # two int64 arrays (cells, lookup) and a boolean mask, no objects
    last = grid[-1]
    assert last.id == "s900000" and last.name == "a0=v8,a1=v9,a2=v9,a3=v9,a4=v9,a5=v9"
    assert odd.situation(last.name).index == 899_999
    assert odd.situation("s123457").values == tuple(f"v{d}" for d in "123456")


def test_labels_are_vectorised_masks() -> None:
    odd = ODD.from_dict(
        {
            "name": "t",
            "attributes": [
                {"name": "a", "values": ["x", "y"]},
                {"name": "b", "values": ["u", "v"]},
            ],
            "exclude": [{"a": "x", "b": "u"}],
        }
    )
    labels = odd.labels()
    assert labels["a=x"].tolist() == [True, False, False]
    assert labels["b=u"].tolist() == [False, True, False]
    assert all(m.dtype == np.bool_ for m in labels.values())


def test_categorical_columns_classify_as_their_text() -> None:
    odd = ODD.from_dict(
        {
            "name": "t",
            "attributes": [
                {"name": "a", "values": ["x", "y"]},
                {"name": "b", "values": ["1", "2"]},
            ],
        }
    )
    a = pd.Series(["x", "y", None, "z", "y"], dtype="category")
    b = pd.Series([1, 2, 2, 1, 3]).astype("category")
    plain = odd.classify_columns({"a": np.array(["x", "y", "nan", "z", "y"]), "b": [1, 2, 2, 1, 3]})
    fast = odd.classify_columns({"a": a, "b": b})
    assert fast.index.tolist() == plain.index.tolist() == [0, 3, -1, -1, -1]
