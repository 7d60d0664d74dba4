from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.analysis.paths import search_paths
from save_odd.scg.synthetic import rank_one_scg

SETTINGS = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def all_paths(
    P: np.ndarray, right: np.ndarray, k: int, s: int
) -> list[tuple[float, tuple[int, ...]]]:
    out: list[tuple[float, tuple[int, ...]]] = []

    def walk(path: tuple[int, ...], prob: float) -> None:
        if right[path[-1]]:
            out.append((prob, path))
            return
        if len(path) - 1 == k:
            return
        for nxt in np.flatnonzero(P[path[-1]] > 0):
            walk((*path, int(nxt)), prob * P[path[-1], nxt])

    walk((s,), 1.0)
    return sorted(out, key=lambda item: -item[0])


@SETTINGS
@given(st.integers(0, 2**31), st.integers(3, 7), st.integers(1, 3), st.integers(1, 6))
def test_every_storage_finds_the_most_probable_paths(seed: int, n: int, k: int, count: int) -> None:
    # A rank-one row has as many successors as states: the search merges them lazily.
    model = rank_one_scg(seed, n, support=max(2, n - 1), unseen=1)
    P = model.matrix.toarray()
    right = model.label("failure")
    s = int(seed % n)
    expected = all_paths(P, right, k, s)[:count]
    found = {}
    for name, matrix in (("dense", P), ("csr", sp.csr_array(P)), ("rank-one", model.matrix)):
        found[name] = search_paths(matrix, np.ones(P.shape[0], bool), right, k, s, count).paths
        np.testing.assert_allclose(
            [p for _, p in found[name]], [p for p, _ in expected], rtol=1e-12
        )
        for path, prob in found[name]:
            assert prob == pytest.approx(np.prod([P[a, b] for a, b in itertools.pairwise(path)]))
    assert found["dense"] == found["csr"]
    assert [p for p, _ in found["dense"]] == [p for p, _ in found["rank-one"]]


def test_ties_come_in_path_order_and_the_budget_is_reported() -> None:
    # From s0 every state is as likely; each reaches the target 3 in one more step.
    P = np.array(
        [
            [0.25, 0.25, 0.25, 0.25],
            [0.5, 0.0, 0.0, 0.5],
            [0.5, 0.0, 0.0, 0.5],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    right = np.array([False, False, False, True])
    search = search_paths(P, np.ones(4, bool), right, None, 0, 3)
    assert [path for path, _ in search.paths] == [(0, 3), (0, 1, 3), (0, 2, 3)]
    # Extended: s0, then s0 s0, s0 s1, s0 s2 (all 1/4), s0 s1 s0 and s0 s2 s0 (1/8, before the
    # paths of the same probability that end in s3: path order breaks the tie).
    assert search.complete and search.expansions == 6
    cut = search_paths(P, np.ones(4, bool), right, None, 0, 3, max_expansions=2)
    assert not cut.complete and cut.expansions == 2 and len(cut.paths) < 3
    none = search_paths(P, np.ones(4, bool), np.zeros(4, bool), None, 0, 3)
    assert none.paths == () and none.complete  # nothing to find: the heap ran empty
    assert search_paths(P, np.ones(4, bool), right, None, 0, 0) == search_paths(
        P, np.ones(4, bool), right, 2, 1, 0
    )


def test_next_paths_have_exactly_one_step() -> None:
    P = np.array([[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.0, 0.0, 1.0]])
    right = np.array([True, False, True])
    found = search_paths(P, np.ones(3, bool), right, 1, 0, 5, exact_steps=True)
    assert found.paths == (((0, 0), 0.5),)
    from_end = search_paths(P, np.ones(3, bool), right, 1, 2, 5, exact_steps=True)
    assert from_end.paths == (((2, 2), 1.0),)
