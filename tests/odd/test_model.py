from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
from hypothesis import given, reject, settings
from hypothesis import strategies as st

from save_odd import ODD, OddSpecError, OutOfOdd, Situation


def test_maritime_grid(maritime_odd_path: Path) -> None:
    odd = ODD.from_yaml(maritime_odd_path)
    assert len(odd.situations) == 3 * 3 * 2 - 1
    assert odd.situations[0].id == "s1"
    assert odd.situations[0].name == "density_a=none,density_b=none,ttc=long"
    assert odd.situation("density_a=low,density_b=none,ttc=short").id == "s6"
    assert odd.situation("s6").values == ("low", "none", "short")


def test_classify_bins_and_values(maritime_odd_path: Path) -> None:
    odd = ODD.from_yaml(maritime_odd_path)
    s = odd.classify({"count_a": 1, "count_b": 4, "ttc_s": 99.9})
    assert isinstance(s, Situation)
    assert s.values == ("low", "high", "short")
    s = odd.classify({"density_a": "none", "density_b": "low", "ttc_s": math.inf})
    assert isinstance(s, Situation) and s.values == ("none", "low", "long")


def test_classify_out_of_odd_names_the_culprit(maritime_odd_path: Path) -> None:
    odd = ODD.from_yaml(maritime_odd_path)
    r = odd.classify({"count_a": 11, "count_b": 0, "ttc_s": 5})
    assert isinstance(r, OutOfOdd) and r.attribute == "count_a" and r.value == 11
    r = odd.classify({"density_a": "many", "count_b": 0, "ttc_s": 5})
    assert isinstance(r, OutOfOdd) and r.attribute == "density_a"
    r = odd.classify({"count_a": 0, "count_b": 0, "ttc_s": 5})
    assert isinstance(r, OutOfOdd) and r.attribute == "*" and "excluded" in r.reason
    r = odd.classify({"count_a": float("nan"), "count_b": 0, "ttc_s": 5})
    assert isinstance(r, OutOfOdd)
    assert not r


def test_vectorised_matches_scalar(maritime_odd_path: Path) -> None:
    odd = ODD.from_yaml(maritime_odd_path)
    rng = np.random.default_rng(0)
    cols = {
        "count_a": rng.integers(0, 13, 500).astype(float),
        "count_b": rng.integers(0, 8, 500).astype(float),
        "ttc_s": rng.choice([5.0, 99.0, 100.0, 500.0, math.inf], 500),
    }
    idx = odd.classify_columns(cols).index
    for i in range(500):
        r = odd.classify({k: v[i] for k, v in cols.items()})
        assert idx[i] == (r.index if isinstance(r, Situation) else -1)


@st.composite
def odds(draw: st.DrawFn) -> ODD:
    n_attr = draw(st.integers(1, 4))
    attrs = [
        {"name": f"a{i}", "values": [f"v{j}" for j in range(draw(st.integers(1, 4)))]}
        for i in range(n_attr)
    ]
    excl = []
    for _ in range(draw(st.integers(0, 3))):
        a = draw(st.sampled_from(attrs))
        excl.append({a["name"]: draw(st.sampled_from(a["values"]))})
    spec = {"name": "r", "attributes": attrs, "exclude": excl, "failures": {"f1": ""}}
    try:
        return ODD.from_dict(spec)
    except OddSpecError:  # everything excluded: draw again
        reject()


@given(odds())
@settings(max_examples=60, deadline=None)
def test_grid_size_is_product_minus_exclusions(odd: ODD) -> None:
    combos = list(itertools.product(*(a.values for a in odd.attributes)))
    kept = [
        c
        for c in combos
        if not any(
            all(c[odd.attribute_names.index(k)] == v for k, v in e.items())
            for e in odd.spec.exclude
        )
    ]
    assert len(odd.situations) == len(kept)
    assert [s.values for s in odd.situations] == kept  # row-major, last attribute fastest
    assert [s.id for s in odd.situations] == [f"s{i + 1}" for i in range(len(kept))]


def test_vectorised_reasons(maritime_odd_path: Path) -> None:
    odd = ODD.from_yaml(maritime_odd_path)
    c = odd.classify_columns({"count_a": [0, 12, 0], "count_b": [1, 0, 0], "ttc_s": [5, 5, 5]})
    assert c.index.tolist() == [1, -1, -1]
    assert c.reason(0) is None
    assert c.reason(1) == "count_a outside [0, 10]"
    assert c.reason(2) == "combination excluded from the ODD"
