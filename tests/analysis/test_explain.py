from __future__ import annotations

import importlib
import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.analysis.explain import MAX_EXPANSIONS, explain, sensitivity_factors
from save_odd.analysis.gradient import ranking_key
from save_odd.analysis.paths import search_paths
from save_odd.engine import check
from save_odd.engine.graph import prob01, transition_graph
from save_odd.engine.native import bounded_until
from save_odd.errors import OptionError, UnknownStateError
from save_odd.scg import AugmentedSCG
from save_odd.scg.synthetic import random_scg

SETTINGS = settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def bounded_reference(P: np.ndarray, left: np.ndarray, right: np.ndarray, k: int, s: int) -> float:
    # No state treated as absorbing: correct for freely perturbed (non-stochastic) rows too.
    none = np.zeros(P.shape[0], dtype=bool)
    return float(bounded_until(P, left, right, k, none)[s, 0])


def unbounded_reference(P: np.ndarray, maybe: np.ndarray, one: np.ndarray, s: int) -> float:
    index = np.flatnonzero(maybe)
    A = P[np.ix_(index, index)]
    b = P[np.ix_(index, np.flatnonzero(one))].sum(axis=1)
    x = np.linalg.solve(np.eye(index.size) - A, b)
    return float(x[int(np.searchsorted(index, s))]) if maybe[s] else float(one[s])


def finite_differences(value_of, P: np.ndarray, h: float = 1e-6) -> np.ndarray:  # type: ignore[no-untyped-def]
    n = P.shape[0]
    out = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            up, down = P.copy(), P.copy()
            up[i, j] += h
            down[i, j] -= h
            out[i, j] = (value_of(up) - value_of(down)) / (2 * h)
    return out


def dense_sensitivity(
    P: np.ndarray, left: np.ndarray, right: np.ndarray, steps: int | None, s: int
) -> tuple[float, np.ndarray]:
    value, gradient = sensitivity_factors(P, left, right, steps, s)
    return value, gradient.toarray()


@SETTINGS
@given(st.integers(0, 2**31), st.integers(1, 5), st.integers(0, 6), st.booleans())
def test_bounded_gradient_matches_finite_differences(
    seed: int, n: int, k: int, until: bool
) -> None:
    scg = random_scg(seed, n, self_loops=seed % 2)
    P = np.array(scg.dense_matrix())
    left = scg.label("ttc=short") | scg.label("s1") if until else np.ones(scg.n_states, bool)
    right = scg.label("f1")
    s = int(seed % n)
    value, grad = dense_sensitivity(P, left, right, k, s)
    assert value == pytest.approx(bounded_reference(P, left, right, k, s), abs=1e-12)
    fd = finite_differences(lambda M: bounded_reference(M, left, right, k, s), P)
    np.testing.assert_allclose(grad, fd, atol=1e-6)


@SETTINGS
@given(st.integers(0, 2**31), st.integers(1, 5))
def test_unbounded_gradient_matches_finite_differences(seed: int, n: int) -> None:
    scg = random_scg(seed, n, self_loops=seed % 2, no_failure_rows=seed % 3)
    P = np.array(scg.dense_matrix())
    left = np.ones(scg.n_states, bool)
    right = scg.label("f2")
    zero, one = prob01(transition_graph(P), left, right)
    maybe = ~zero & ~one
    s = int(seed % n)
    value, grad = dense_sensitivity(P, left, right, None, s)
    assert value == pytest.approx(unbounded_reference(P, maybe, one, s), abs=1e-10)
    fd = finite_differences(lambda M: unbounded_reference(M, maybe, one, s), P)
    # central differences err relative to the gradient: near-absorbing rows give gradients of
    # ~1e3 whose differences are off by ~1e-3 absolute, 2e-6 relative (seed 1184, n = 5)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-5)


def all_paths(P: np.ndarray, right: np.ndarray, k: int, s: int) -> list[float]:
    out: list[float] = []

    def walk(state: int, prob: float, length: int) -> None:
        if right[state]:
            out.append(prob)
            return
        if length == k:
            return
        for nxt in np.flatnonzero(P[state] > 0):
            walk(int(nxt), prob * P[state, nxt], length + 1)

    walk(s, 1.0, 0)
    return sorted(out, reverse=True)


@SETTINGS
@given(st.integers(0, 2**31), st.integers(1, 4), st.integers(0, 4), st.integers(1, 8))
def test_searched_paths_are_the_most_probable(seed: int, n: int, k: int, count: int) -> None:
    scg = random_scg(seed, n, self_loops=seed % 2)
    P = np.array(scg.dense_matrix())
    right = scg.label("failure")
    s = int(seed % n)
    found = search_paths(P, np.ones(scg.n_states, bool), right, k, s, count).paths
    expected = all_paths(P, right, k, s)
    np.testing.assert_allclose([p for _, p in found], expected[:count], atol=1e-14)
    for path, prob in found:
        assert path[0] == s and right[path[-1]] and len(path) - 1 <= k
        assert not right[list(path[:-1])].any()
        assert prob == pytest.approx(np.prod([P[a, b] for a, b in itertools.pairwise(path)]))
    # The paths to the target within k steps add up to the value.
    value = check(scg, [f'P=? [ F<={k} "failure" ]']).values[s, 0]
    assert sum(expected) == pytest.approx(value, abs=1e-12)


def chain() -> AugmentedSCG:
    P = [
        [0.6, 0.3, 0.0, 0.1, 0.0],
        [0.2, 0.5, 0.1, 0.1, 0.1],
        [0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0],
    ]
    return AugmentedSCG.from_matrix(P, states=["s1", "s2", "s3", "f1", "f2"], failures=["f1", "f2"])


def test_explain_bounded_reachability() -> None:
    scg = chain()
    e = explain(scg, 'P<0.2 [ F<=3 "f1" ]', "s1", paths=3)
    assert e.value == pytest.approx(check(scg, ['P=? [ F<=3 "f1" ]']).values[0, 0])
    assert [p.states for p in e.paths] == [
        ("s1", "f1"),
        ("s1", "s1", "f1"),
        ("s1", "s1", "s1", "f1"),
    ]
    assert e.paths[0].share == pytest.approx(0.1 / e.value)
    assert sum(p.share for p in e.paths) <= 1.0 + 1e-12
    top = e.helpful(2)
    assert top[0].source == "s1" and top[0].change == "decrease" and top[0].derivative > 0
    assert abs(top[0].shift) >= abs(top[1].shift)
    data = e.to_dict(3)
    assert data["situation"] == "s1" and len(data["helpful"]) == 3 and len(data["paths"]) == 3


def test_explain_globally_is_one_minus_reaching_the_violation() -> None:
    scg = chain()
    g = explain(scg, 'P>=0.9 [ G<=3 !"f2" ]', "s2")
    f = explain(scg, 'P=? [ F<=3 "f2" ]', "s2")
    assert g.value == pytest.approx(1 - f.value) and g.event == pytest.approx(f.value)
    np.testing.assert_allclose(g.sensitivity, -f.sensitivity)
    assert [p.states for p in g.paths] == [p.states for p in f.paths]
    # Lower bound: the helpful change raises G, i.e. lowers the mass towards f2.
    assert g.helpful(1)[0].change == "decrease" and g.helpful(1)[0].target == "f2"


def test_explain_next_and_unbounded() -> None:
    scg = chain()
    e = explain(scg, 'P=? [ X "f1" | "f2" ]', "s2", paths=5)
    assert e.value == pytest.approx(0.2)
    assert sorted(p.states for p in e.paths) == [("s2", "f1"), ("s2", "f2")]
    assert e.sensitivity[1].tolist() == [0, 0, 0, 1, 1] and not e.sensitivity[0].any()
    u = explain(scg, 'P=? [ F "f1" ]', "s1", paths=2)
    assert u.value == pytest.approx(check(scg, ['P=? [ F "f1" ]']).values[0, 0])
    assert u.paths[0].states == ("s1", "f1")
    # s3 is a trap: no path goes through it, its row does not matter.
    assert not u.sensitivity[2].any()


def test_explain_from_a_target_and_errors() -> None:
    scg = chain().with_sinks(["s2"])
    e = explain(scg, 'P=? [ F<=3 "sink" ]', "s2")
    assert e.value == 1.0 and e.paths[0].states == ("s2",) and not e.sensitivity.any()
    with pytest.raises(OptionError, match="failure"):
        explain(scg, 'P=? [ F<=3 "f1" ]', "f1")
    with pytest.raises(UnknownStateError):
        explain(scg, 'P=? [ F<=3 "f1" ]', "s9")
    with pytest.raises(OptionError, match="one property"):
        explain(scg, ['P=? [ F<=3 "f1" ]', 'P=? [ F<=3 "f2" ]'], "s1")  # type: ignore[arg-type]
    with pytest.raises(OptionError, match="paths"):
        explain(scg, 'P=? [ F<=3 "f1" ]', "s1", paths=-1)
    assert explain(scg, 'P=? [ F<=3 "f1" ]', "s1", paths=0).paths == ()


def test_explain_command(tmp_path: object, capsys: pytest.CaptureFixture[str]) -> None:
    import json
    from pathlib import Path

    from save_odd.cli.app import run_app

    path = Path(str(tmp_path)) / "m.json"
    chain().save(path)
    code = run_app(["explain", str(path), "-p", 'P<0.2 [ F<=3 "f1" ]', "--situation", "s1"])
    out = capsys.readouterr().out
    assert code == 0 and "s1 -> f1" in out and "decrease" in out
    args = ["explain", str(path), "-p", 'P<0.2 [ F<=3 "f1" ]', "--situation", "s2"]
    assert run_app([*args, "--json", "--paths", "2"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["situation"] == "s2" and len(data["paths"]) == 2
    assert run_app([*args, "-p", 'P=? [ X "f1" ]']) == 2
    assert "one property" in capsys.readouterr().err


def test_shift_matches_finite_difference_of_a_mass_move() -> None:
    scg = chain()
    prop = 'P<0.2 [ F<=3 "f1" ]'
    e = explain(scg, prop, "s1")
    P = scg.dense_matrix()
    eps = 1e-6
    for t in e.helpful(4):
        i, j = scg.index(t.source), scg.index(t.target)
        Q = P.copy()
        Q[i] = (1 - eps) * P[i]
        Q[i, j] += eps
        moved = type(scg).from_matrix(Q, states=scg.states, failures=scg.failures)
        fd = (check(moved, [prop]).values[0, 0] - e.value) / eps
        assert t.shift == pytest.approx(fd, rel=1e-4, abs=1e-7)


# -- huge step bounds: fixed points, bounded memory --------------------------------------------
def stored_gradient(
    P: np.ndarray, left: np.ndarray, right: np.ndarray, k: int, s: int
) -> np.ndarray:
    """The gradient with every forward and backward vector kept (k x n each)."""
    transient = left & ~right
    held = right.astype(float)
    xs = [held]
    for _ in range(k):
        xs.append(np.where(transient, P @ xs[-1], held))
    f = np.zeros(P.shape[0])
    f[s] = 1.0
    forward = np.empty((k, P.shape[0]))
    for t in range(k):
        forward[t] = f
        f = np.where(transient, f @ P, 0.0)
    grad = forward.T @ np.stack([xs[k - 1 - t] for t in range(k)]) if k else np.zeros_like(P)
    grad[~transient] = 0.0
    return grad


@pytest.mark.parametrize("k", [1, 2, 7, 300, 700, 2500])
@pytest.mark.parametrize(("seed", "loops"), [(1, 0), (2, 2), (3, 1)])
def test_bounded_gradient_equals_the_stored_one(k: int, seed: int, loops: int) -> None:
    # Fast failures: the values and the forward mass reach their fixed points within k for the
    # larger k (absorbing situations keep a non-zero forward mass: a non-zero fixed point).
    scg = random_scg(seed, 6, failure_rates=(0.2, 0.1), self_loops=loops)
    P = np.array(scg.dense_matrix())
    left = ~scg.label("ttc=short") if seed == 3 else np.ones(scg.n_states, bool)
    right = scg.label("f1")
    s = int(np.flatnonzero(left & ~right)[0])
    value, grad = dense_sensitivity(P, left, right, k, s)
    assert value == bounded_reference(P, left, right, k, s)
    np.testing.assert_allclose(grad, stored_gradient(P, left, right, k, s), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("loops", [0, 2])
def test_explain_huge_bound_is_the_fixed_point(loops: int) -> None:
    scg = random_scg(4, 8, failure_rates=(0.2, 0.1), self_loops=loops)
    huge = explain(scg, 'P<0.2 [ F<=1000000000000 "f1" ]', "s1")
    past = explain(scg, 'P<0.2 [ F<=40000 "f1" ]', "s1")
    twice = explain(scg, 'P<0.2 [ F<=80000 "f1" ]', "s1")
    assert huge.value == past.value == twice.value
    assert [p.states for p in huge.paths] == [p.states for p in past.paths]
    # Past both fixed points the gradient is affine in k: rows of states that keep forward
    # mass forever (f2, absorbing situations) grow by the same amount every step.
    slope = (twice.sensitivity - past.sensitivity) / 40000
    expected = past.sensitivity + slope * (10**12 - 40000)
    np.testing.assert_allclose(huge.sensitivity, expected, rtol=1e-9, atol=1e-9)
    steady = ~slope.any(axis=1)
    assert steady.any()
    np.testing.assert_array_equal(huge.sensitivity[steady], past.sensitivity[steady])
    globally = explain(scg, 'P>=0.2 [ G<=1000000000000 !"f2" ]', "s2")
    assert globally.value == explain(scg, 'P>=0.2 [ G<=40000 !"f2" ]', "s2").value


def test_explain_refuses_past_its_limits(monkeypatch: pytest.MonkeyPatch) -> None:
    module = importlib.import_module("save_odd.analysis.explain")
    from save_odd.engine import budget
    from save_odd.errors import LimitError
    from save_odd.io import memory

    slow = AugmentedSCG.from_matrix(
        [[0.0, 1.0, 0.0, 0.0], [1.0 - 1e-9, 0.0, 1e-9, 0.0], [0, 0, 1, 0], [0, 0, 0, 1]],
        states=["s1", "s2", "f1", "f2"],
        failures=["f1", "f2"],
    )
    with monkeypatch.context() as patch:
        patch.setattr(budget, "MAX_ITERATION_WORK", 10**8)
        with pytest.raises(LimitError, match=r"explain: step bound 1000000000000 reaches no fixed"):
            explain(slow, 'P<0.2 [ F<=1000000000000 "f1" ]', "s1")
    with monkeypatch.context() as patch:
        patch.setattr(module, "MAX_ITERATE_BYTES", 8 * 4 * 100)
        with pytest.raises(LimitError, match=r"more than 100 iterates of 4 states .*MAX_ITERATE"):
            explain(slow, 'P<0.2 [ F<=1000 "f1" ]', "s1")
        assert explain(slow, 'P<0.2 [ F<=99 "f1" ]', "s1").value == pytest.approx(49 * 1e-9)
    with monkeypatch.context() as patch:
        patch.setattr(memory, "available_memory", lambda: 100)
        with pytest.raises(LimitError, match=r"explain on 4 states .* needs 1.2 KiB, more than"):
            explain(slow, 'P<0.2 [ F "f1" ]', "s1")


def test_explain_path_search_is_bounded_on_a_slow_mixing_model() -> None:
    # s1 <-> s2 leaks 1e-9 to f1 per visit of s2: the first path to f1 costs -log 1e-9 = 20.7,
    # and some 2e10 prefixes cycling between s1 and s2 are more probable than it. The search
    # used to keep every such prefix as a tuple of its states (quadratic in the expansions:
    # tens of GB at the default budget); it keeps a state and a parent link per prefix now.
    import tracemalloc

    slow = AugmentedSCG.from_matrix(
        [[0.0, 1.0, 0.0, 0.0], [1.0 - 1e-9, 0.0, 1e-9, 0.0], [0, 0, 1, 0], [0, 0, 0, 1]],
        states=["s1", "s2", "f1", "f2"],
        failures=["f1", "f2"],
    )
    tracemalloc.start()
    try:
        e = explain(slow, 'P<0.2 [ F "f1" ]', "s1", max_expansions=50_000)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 48 * 2**20  # the old search, at this budget: some 5 GB of path tuples
    assert e.value == pytest.approx(1.0) and e.paths == ()
    assert not e.paths_complete and e.expansions == 50_000
    data = explain(slow, 'P<0.2 [ F "f1" ]', "s1").to_dict()
    assert data["paths_complete"] is False and data["path_expansions"] == MAX_EXPANSIONS
    # Within two steps the one path there is is found, and the search is complete.
    cheap = search_paths(slow.dense_matrix(), np.ones(4, bool), slow.label("f1"), 2, 0, 3).paths
    assert [path for path, _ in cheap] == [(0, 1, 2)]
    done = explain(chain(), 'P<0.2 [ F "f1" ]', "s1", paths=2)
    assert done.paths_complete and done.expansions > 0


@pytest.mark.parametrize(
    "prop",
    ['P<0.3 [ F<=4 "f1" ]', 'P<0.3 [ F "f1" ]', 'P>=0.7 [ G<=3 !"failure" ]', 'P<0.1 [ X "f2" ]'],
)
def test_explain_on_a_rank_one_model_equals_its_dense_twin(prop: str) -> None:
    from save_odd.scg import AugmentedSCG
    from save_odd.scg.synthetic import rank_one_scg

    model = rank_one_scg(7, 15, support=8, unseen=1, sinks=1)
    twin = AugmentedSCG.from_matrix(
        model.matrix.toarray(), states=model.states, failures=model.failures
    ).with_sinks(model.sinks)
    situation = next(s for s in model.situations if s not in model.sinks)
    got = explain(model, prop, situation, paths=4)  # type: ignore[arg-type]
    want = explain(twin, prop, situation, paths=4)
    assert got.value == pytest.approx(want.value, abs=1e-12)
    assert [p.states for p in got.paths] == [p.states for p in want.paths]
    np.testing.assert_allclose(got.sensitivity, want.sensitivity, atol=1e-12, rtol=0)
    assert [(t.source, t.target) for t in got.helpful(5)] == [
        (t.source, t.target) for t in want.helpful(5)
    ]


def dense_helpful(
    P: np.ndarray, grad: np.ndarray, count: int
) -> list[tuple[int, int, float, float]]:
    """The ranking formed densely, as explain did: ``(source, target, derivative, shift)``."""
    centred = grad - (P * grad).sum(axis=1, keepdims=True)
    rows, cols = np.nonzero((P > 0) & (np.abs(centred) > 1e-15))
    shift = centred[rows, cols]
    order = np.lexsort((cols, rows, -ranking_key(shift)))[:count]
    return [
        (int(rows[k]), int(cols[k]), float(grad[rows[k], cols[k]]), float(shift[k])) for k in order
    ]


@pytest.mark.parametrize("block", [7, 200, 2**21])
@pytest.mark.parametrize(
    ("seed", "prop"),
    [
        (1, 'P<0.3 [ F<=6 "f1" ]'),
        (2, 'P<0.3 [ F "failure" ]'),
        (3, 'P>=0.7 [ G<=4 !"f2" ]'),
        (4, 'P<0.1 [ X "f1" ]'),
        (5, 'P<0.3 [ F<=1000000 "f1" ]'),
    ],
)
def test_rank_one_ranking_equals_the_dense_one(
    monkeypatch: pytest.MonkeyPatch, block: int, seed: int, prop: str
) -> None:
    # The ranking visits rows in the order of a bound of their entries and stops early;
    # small blocks make it stop between blocks. It equals the dense ranking exactly.
    from save_odd.analysis import gradient
    from save_odd.scg.synthetic import rank_one_scg

    monkeypatch.setattr(gradient, "BLOCK_ENTRIES", block)
    model = rank_one_scg(seed, 60, support=40, unseen=3, sinks=2, prior_rows=0.8)
    twin = AugmentedSCG.from_matrix(
        model.matrix.toarray(), states=model.states, failures=model.failures
    ).with_sinks(model.sinks)
    situation = next(s for s in model.situations if s not in model.sinks)
    got = explain(model, prop, situation, paths=3)  # type: ignore[arg-type]
    want = explain(twin, prop, situation, paths=3)
    assert got.value == pytest.approx(want.value, abs=1e-12)
    assert [p.states for p in got.paths] == [p.states for p in want.paths]
    np.testing.assert_allclose(
        [p.probability for p in got.paths], [p.probability for p in want.paths], rtol=1e-12
    )
    P, grad = twin.dense_matrix(), want.sensitivity
    # (a huge bound's gradient grows with k on rows that keep their forward mass: relative)
    np.testing.assert_allclose(got.sensitivity, grad, atol=1e-12, rtol=1e-12)
    for explanation in (got, want):
        ranked = explanation.helpful(12)
        expected = dense_helpful(P, grad, 12)
        assert [(twin.index(t.source), twin.index(t.target)) for t in ranked] == [
            (i, j) for i, j, _, _ in expected
        ]
        np.testing.assert_allclose(
            [(t.derivative, t.shift) for t in ranked],
            [(d, c) for _, _, d, c in expected],
            atol=1e-12,
            rtol=1e-12,
        )


def test_explain_a_rank_one_model_of_1e5_situations_in_bounded_memory(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import tracemalloc

    from save_odd.errors import LimitError
    from save_odd.io import memory
    from save_odd.scg.synthetic import rank_one_scg

    model = rank_one_scg(3, 100_000, band=3)  # 100,002 states: dense, 75 GiB a matrix
    limit = 512 * 2**20
    monkeypatch.setattr(memory, "available_memory", lambda: limit)
    prop = 'P<0.3 [ F<=4 "f1" ]'
    situation = model.situations[5]
    tracemalloc.start()
    try:
        e = explain(model, prop, situation, paths=1)  # type: ignore[arg-type]
        ranked = e.helpful(3)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < limit
    i = model.index(situation)
    assert e.value == pytest.approx(check(model, [prop]).values[i, 0], abs=1e-12)  # type: ignore[arg-type]
    (path,) = e.paths
    steps = [model.index(s) for s in path.states]
    expected = np.prod([model.matrix.row(a)[b] for a, b in itertools.pairwise(steps)])
    assert path.probability == pytest.approx(expected, rel=1e-12)
    # Each ranked entry is the gradient's (a row of it formed alone); a row's entries that
    # beat the last ranked one are all ranked.
    ranked_at = {(model.index(t.source), model.index(t.target)): t for t in ranked}
    floor = abs(ranked[-1].shift)
    rows = [model.index(t.source) for t in ranked] + [0, 7, 5000, 99_999]
    for a in rows:
        row = e.gradient.row(a)
        centred = row - model.matrix.row(a) @ row
        for b in np.flatnonzero(np.abs(centred) > floor * (1 + 1e-9)):
            assert (a, int(b)) in ranked_at
        for (src, b), t in ranked_at.items():
            if src == a:
                assert t.derivative == pytest.approx(row[b], rel=1e-12, abs=1e-15)
                assert t.shift == pytest.approx(centred[b], rel=1e-9, abs=1e-15)
    with pytest.raises(LimitError, match=r"dense 100002 x 100002 gradient needs 74.5 GiB"):
        _ = e.sensitivity


@pytest.mark.parametrize("prop", ['P<0.3 [ F<=5 "f1" ]', 'P<0.3 [ F "f2" ]', 'P<0.1 [ X "f1" ]'])
def test_explain_on_a_csr_model_uses_its_entries(prop: str) -> None:
    import scipy.sparse as sp

    from save_odd.pctl.evaluate import until_masks
    from save_odd.scg.synthetic import rank_one_scg

    model = rank_one_scg(11, 600, support=6, band=4)
    csr = model.matrix.tocsr()
    scg = AugmentedSCG.from_matrix(csr, states=model.states, failures=model.failures)
    assert sp.issparse(scg.matrix)
    s = 3
    e = explain(scg, prop, scg.situations[s], paths=3)
    assert e.value == pytest.approx(check(scg, [prop]).values[s, 0], abs=1e-12)
    P = csr.toarray()  # the references below run on the dense ndarray
    if "X" not in prop:
        left, right, steps, _ = until_masks(e.property, scg)
        value, grad = dense_sensitivity(P, left, right, steps, s)
        assert value == pytest.approx(e.value, abs=1e-12)
        np.testing.assert_allclose(e.sensitivity, grad, rtol=1e-10, atol=1e-12)
        found = search_paths(P, left, right, steps, s, 3).paths
        assert [p.states for p in e.paths] == [tuple(scg.states[i] for i in q) for q, _ in found]
    expected = dense_helpful(P, e.sensitivity, 8)
    assert [(scg.index(t.source), scg.index(t.target)) for t in e.helpful(8)] == [
        (i, j) for i, j, _, _ in expected
    ]
