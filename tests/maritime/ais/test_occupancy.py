from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.errors import AisError, OptionError
from save_odd.maritime.ais.occupancy import (
    Occupancy,
    occupancy,
    occupancy_distance,
    total_variation,
)
from save_odd.odd import ODD

from .conftest import ODD_FILE


@pytest.fixture(scope="module")
def odd() -> ODD:
    return ODD.from_yaml(ODD_FILE)


def test_total_variation_by_hand() -> None:
    assert total_variation([1.0, 0.0], [0.0, 1.0]) == 1.0
    assert total_variation([0.2, 0.3, 0.5], [0.2, 0.3, 0.5]) == 0.0
    assert total_variation([0.6, 0.4, 0.0], [0.3, 0.3, 0.4]) == pytest.approx(0.4)


@pytest.mark.parametrize(
    ("p", "q"),
    [([0.5, 0.5], [1.0]), ([0.5, 0.6], [0.5, 0.5]), ([-0.5, 1.5], [0.5, 0.5]), ([[1.0]], [[1.0]])],
)
def test_total_variation_rejects(p: list[float], q: list[float]) -> None:
    with pytest.raises(OptionError):
        total_variation(p, q)


@settings(deadline=None)
@given(
    st.lists(st.floats(0.0, 1.0), min_size=2, max_size=8).filter(lambda v: sum(v) > 1e-3),
    st.integers(0, 2**32 - 1),
)
def test_total_variation_is_a_distance(raw: list[float], seed: int) -> None:
    p = np.asarray(raw) / sum(raw)
    q = np.random.default_rng(seed).dirichlet(np.ones(len(p)))
    d = total_variation(p, q)
    assert 0.0 <= d <= 1.0 + 1e-12
    assert d == pytest.approx(total_variation(q, p))
    assert total_variation(p, p) == 0.0
    assert d == pytest.approx(0.5 * np.abs(p - q).sum())


def test_occupancy_counts_and_out_of_odd(odd: ODD) -> None:
    traces = pd.DataFrame(
        {
            "count_a": [0, 0, 2, 0, 0],
            "count_b": [0, 0, 0, 30, 1],
            "ttc_s": [np.inf, np.inf, 50.0, np.inf, np.inf],
        }
    )
    occ = occupancy(traces, odd)
    ids = dict(zip((s.name for s in odd.situations), occ.situations, strict=True))
    rows = dict(zip(occ.situations, occ.rows, strict=True))
    assert occ.out_of_odd == 1 and occ.total == 5
    assert rows[ids["density_a=none,density_b=none,ttc=long"]] == 2
    assert rows[ids["density_a=low,density_b=none,ttc=short"]] == 1
    assert rows[ids["density_a=none,density_b=low,ttc=long"]] == 1
    assert occ.shares(in_odd_only=True).sum() == pytest.approx(1.0)
    assert occ.shares(in_odd_only=False)[-1] == pytest.approx(0.2)
    assert occ.as_dict()["out_of_odd_share"] == pytest.approx(0.2)


def test_occupancy_names_missing_columns(odd: ODD) -> None:
    with pytest.raises(AisError, match="count_b"):
        occupancy(pd.DataFrame({"count_a": [0], "ttc_s": [1.0]}), odd)


def test_occupancy_distance_by_hand() -> None:
    a = Occupancy(("s1", "s2"), (6, 2), 2)  # in ODD 0.75 / 0.25; all 0.6 / 0.2 / 0.2
    b = Occupancy(("s1", "s2"), (1, 1), 0)  # in ODD 0.5 / 0.5; all 0.5 / 0.5 / 0
    d = occupancy_distance(a, b)
    assert d.in_odd == pytest.approx(0.25)
    assert d.with_out_of_odd == pytest.approx(0.5 * (0.1 + 0.3 + 0.2))
    empty = occupancy_distance(a, Occupancy(("s1", "s2"), (0, 0), 3))
    assert empty.in_odd is None and empty.with_out_of_odd == pytest.approx(0.8)
    with pytest.raises(OptionError):
        occupancy_distance(a, Occupancy(("s1",), (1,), 0))
