from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd import AugmentedSCG, UnknownLabelError, UnknownStateError
from save_odd.errors import ObservationError, OptionError


def small() -> AugmentedSCG:
    P = [[0.5, 0.3, 0.2, 0.0], [0.1, 0.6, 0.0, 0.3], [0, 0, 1, 0], [0, 0, 0, 1]]
    return AugmentedSCG.from_matrix(
        P, states=["s1", "s2", "f1", "f2"], failures=["f1", "f2"], labels={"out_of_odd": ["s2"]}
    )


def test_from_matrix_and_labels() -> None:
    scg = small()
    assert scg.states == ("s1", "s2", "f1", "f2")
    assert scg.label("f1").tolist() == [False, False, True, False]
    assert scg.label("out_of_odd").tolist() == [False, True, False, False]
    with pytest.raises(UnknownLabelError, match=r"unknown label 'f9'; known labels: .*f1"):
        scg.label("f9")


def test_failures_reordered_last() -> None:
    P = np.array([[1.0, 0, 0], [0.5, 0.5, 0.0], [0.2, 0.3, 0.5]])
    scg = AugmentedSCG.from_matrix(P, states=["f1", "s1", "s2"], failures=["f1"])
    assert scg.states == ("s1", "s2", "f1")
    assert scg.dense_matrix().tolist() == [[0.5, 0, 0.5], [0.3, 0.5, 0.2], [0, 0, 1]]


def test_with_sinks_and_observe() -> None:
    scg = small()
    sunk = scg.with_sinks(["s2"])
    assert sunk.sinks == ("s2",)
    assert sunk.dense_matrix()[1].tolist() == [0, 1, 0, 0]
    assert scg.dense_matrix()[1].tolist() == [0.1, 0.6, 0.0, 0.3]  # original untouched
    assert sunk.label("sink").tolist() == [False, True, False, False]
    with pytest.raises(UnknownStateError):
        scg.with_sinks(["s7"])


def test_observe_mle_and_forgetting() -> None:
    c = np.array([[2.0, 2.0, 0, 0], [0, 4.0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]])
    scg = AugmentedSCG.from_counts(
        c, situations=["s1", "s2"], failures=["f1", "f2"], estimator="mle"
    )
    new = scg.observe("s1", "f2", 4, forgetting=0.5)
    assert new.counts is not None and new.counts[0].tolist() == [1.0, 1.0, 0.0, 4.0]
    assert new.dense_matrix()[0].tolist() == [1 / 6, 1 / 6, 0.0, 4 / 6]
    assert scg.counts is not None and scg.counts[0, 3] == 0  # immutable


def test_observe_bayes_matches_batch() -> None:
    c = np.array([[2.0, 2.0, 1, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]])
    scg = AugmentedSCG.from_counts(
        c, situations=["s1", "s2"], failures=["f1", "f2"], estimator="bayes", alpha=0.5
    )
    assert scg.unseen == ("s2",)
    new = scg.observe("s2", "s1", 3)
    c2 = c.copy()
    c2[1, 0] += 3
    batch = AugmentedSCG.from_counts(
        c2, situations=["s1", "s2"], failures=["f1", "f2"], estimator="bayes", alpha=0.5
    )
    assert np.allclose(new.dense_matrix(), batch.dense_matrix(), atol=0, rtol=1e-15)
    assert new.unseen == ()


def test_sparse_storage_chosen_for_large_sparse() -> None:
    n = 2000
    P = sp.random_array((n, n), density=0.002, random_state=0, format="csr") + sp.eye_array(n)
    P = sp.csr_array(P / P.sum(axis=1)[:, None])
    scg = AugmentedSCG.from_matrix(P, states=[f"s{i + 1}" for i in range(n)])
    assert scg.is_sparse
    sunk = scg.with_sinks(["s3"])
    assert sunk.is_sparse and sunk.matrix[[2]].toarray()[0, 2] == 1.0
    assert np.allclose(sunk.matrix.sum(axis=1), 1.0)


def _ring(n: int, width: int) -> np.ndarray:
    """An (n, n) stochastic matrix with ``width`` non-zeros per row (``width * n`` in all)."""
    P = np.zeros((n, n))
    for k in range(width):
        P[np.arange(n), (np.arange(n) + k) % n] = 1.0 / width
    return P


@pytest.mark.parametrize(
    ("n", "width", "layout"),
    [
        (256, 1, "dense"),  # small models are dense whatever their fill
        (257, 1, "sparse"),
        (257, 257, "dense"),
        (1000, 200, "dense"),  # exactly 20 % non-zeros
        (1000, 199, "sparse"),
        (1000, 50, "sparse"),  # 5 %: the old model rule kept this dense, the engine made it CSR
        (2000, 10, "sparse"),
    ],
)
def test_storage_layout_thresholds(n: int, width: int, layout: str) -> None:
    from save_odd.scg.model import storage_layout

    P = _ring(n, width)
    assert storage_layout(P) == layout
    assert storage_layout(sp.csr_array(P)) == layout
    assert storage_layout(sp.coo_matrix(P)) == layout


def test_storage_layout_ignores_stored_zeros() -> None:
    from save_odd.scg.model import storage_layout

    P = sp.csr_array(_ring(300, 100))
    assert storage_layout(P) == "dense"  # 33 %
    P.data[P.indices % 3 != 0] = 0.0  # stored, but zero: about 11 %
    assert P.nnz == 300 * 100 and storage_layout(P) == "sparse"


@settings(max_examples=30, deadline=None)
@given(n=st.integers(250, 420), width=st.integers(1, 120), sparse_in=st.booleans())
def test_models_are_stored_as_the_engine_multiplies_them(
    n: int, width: int, sparse_in: bool
) -> None:
    from save_odd.engine.native import prepare_matrix
    from save_odd.scg.model import storage_layout

    P = _ring(n, width)
    states = [f"s{i}" for i in range(n)]
    scg = AugmentedSCG.from_matrix(sp.csr_array(P) if sparse_in else P, states=states)
    assert scg.is_sparse == (storage_layout(P) == "sparse")
    prepared = prepare_matrix(scg.matrix)
    assert sp.issparse(prepared) == scg.is_sparse
    if not scg.is_sparse:
        assert prepared is scg.matrix  # no copy: the engine keeps the model's own array
    sunk = scg.with_sinks(states[: n // 2])  # fewer non-zeros: the copy's storage is decided again
    assert sunk.is_sparse == (storage_layout(sunk.dense_matrix()) == "sparse")
    np.testing.assert_array_equal(sunk.dense_matrix()[n // 2 :], P[n // 2 :])


@pytest.mark.parametrize("sparse", [False, True])
def test_main_transitions_read_rows_without_a_dense_copy(
    sparse: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    from save_odd.scg.synthetic import random_scg

    scg = random_scg(5, 2000, sparse=sparse, successors=6)
    assert sp.issparse(scg.matrix) == sparse
    dense = scg.matrix.toarray() if sparse else np.asarray(scg.matrix)
    dense = dense.copy()
    dense[3, :] = 0.0  # a tie: equal probabilities come out by target index
    dense[3, [7, 2, 9]] = [0.25, 0.25, 0.5]
    scg = AugmentedSCG.from_matrix(
        sp.csr_array(dense) if sparse else dense,
        states=list(scg.states),
        failures=list(scg.failures),
    )
    monkeypatch.setattr(AugmentedSCG, "dense_matrix", lambda self: pytest.fail("made dense"))
    main = scg.main_transitions(4)
    assert len(main) == scg.n_situations
    assert main[3] == [(9, 0.5), (2, 0.25), (7, 0.25)]
    for i in (0, 17, 1999):
        order = np.argsort(-dense[i], kind="stable")[:4]
        assert main[i] == [(int(j), float(dense[i, j])) for j in order if dense[i, j] > 0]
    assert scg.main_transitions(0)[0] == []


# -- big models: sparse counts, CSR and sparse plus rank-one storage ---------------------------


def _sparse_counts(n: int, failures: int, per_row: int, seed: int) -> sp.csr_array:
    """Counts of ``per_row`` successors per situation (a few rows never left)."""
    rng = np.random.default_rng(seed)
    states = n + failures
    rows = np.repeat(np.arange(n), per_row)
    cols = rng.integers(0, states, rows.size)
    vals = rng.integers(1, 40, rows.size).astype(np.float64)
    keep = ~np.isin(rows, [3, n - 1])  # never left
    return sp.csr_array((vals[keep], (rows[keep], cols[keep])), shape=(states, states))


def _big(
    n: int = 10_000, *, estimator: str = "bayes", alpha: float = 0.5, **kw: object
) -> AugmentedSCG:
    counts = _sparse_counts(n, 2, 9, seed=n)
    return AugmentedSCG.from_counts(
        counts,
        situations=[f"s{i + 1}" for i in range(n)],
        failures=["f1", "f2"],
        estimator=estimator,  # type: ignore[arg-type]
        alpha=alpha,
        **kw,  # type: ignore[arg-type]
    )


@pytest.mark.parametrize("unseen", ["self-loop", "uniform"])
def test_a_big_uniform_prior_is_rank_one_and_equals_a_direct_scipy_computation(
    unseen: str,
) -> None:
    n, alpha = 10_000, 0.5
    scg = _big(n, alpha=alpha, unseen=unseen)
    assert scg.storage == "csr+rank-one" and isinstance(scg.counts, sp.csr_array)
    assert scg.unseen == ("s4", f"s{n}")
    N = n + 2
    C = sp.csr_array(scg.counts)
    total = np.asarray(C.sum(axis=1)).ravel()
    X = np.random.default_rng(1).random((N, 3))
    expected = (C @ X + alpha * X.sum(axis=0)) / (total + alpha * N)[:, None]
    for i in (3, n - 1):
        expected[i] = X[i] if unseen == "self-loop" else X.mean(axis=0)
    expected[n:] = X[n:]
    np.testing.assert_allclose(scg.matrix @ X, expected, rtol=0, atol=1e-12)
    y = np.random.default_rng(2).random(N)
    seen = np.ones(N, dtype=bool)
    seen[[3, n - 1, n, n + 1]] = False
    w = np.where(seen, 1.0 / (total + alpha * N), 0.0)
    explicit = sp.diags_array(w) @ C + sp.diags_array((~seen).astype(float))
    if unseen == "uniform":  # unseen rows: only the rank-one part, 1 / N on every state
        explicit = explicit - sp.diags_array(np.isin(np.arange(N), [3, n - 1]).astype(float))
        w[[3, n - 1]] = 1.0 / (alpha * N)
    direct = y @ explicit + float(y @ (alpha * w))
    np.testing.assert_allclose(y @ scg.matrix, direct, rtol=0, atol=1e-12)
    np.testing.assert_allclose(scg.matrix.row_sums(), 1.0, atol=1e-12)
    row = scg.matrix.row(7)
    np.testing.assert_allclose(row, (C[[7]].toarray()[0] + alpha) / (total[7] + alpha * N))
    assert scg.n_transitions == scg.matrix.count_nonzero()


def test_big_mle_and_supports_are_csr() -> None:
    assert _big(estimator="mle").storage == "csr"
    observed = _big(prior_support="observed")
    assert observed.storage == "csr"
    C = sp.csr_array(observed.counts)
    i = 7
    cols = set(C[[i]].indices) | {10_000, 10_001}
    row = observed.matrix[[i]].toarray()[0]
    total = C[[i]].sum() + 0.5 * len(cols)
    expected = C[[i]].toarray()[0]
    expected[list(cols)] += 0.5
    np.testing.assert_allclose(row, expected / total, rtol=0, atol=1e-15)


def test_small_models_keep_todays_dense_values() -> None:
    counts = _sparse_counts(40, 2, 5, seed=3)
    scg = AugmentedSCG.from_counts(
        counts, situations=[f"s{i}" for i in range(40)], failures=["f1", "f2"], alpha=0.7
    )
    assert scg.storage == "dense" and isinstance(scg.counts, np.ndarray)
    c = counts.toarray()
    post = c[:40] + 0.7
    seen = c[:40].sum(axis=1) > 0
    np.testing.assert_array_equal(
        scg.dense_matrix()[:40][seen], (post / post.sum(axis=1, keepdims=True))[seen]
    )


def _odd_grid(values: int, attributes: int) -> object:
    from save_odd import ODD

    return ODD.from_dict(
        {
            "name": "grid",
            "attributes": [
                {"name": f"a{k}", "values": [f"v{v}" for v in range(values)], "ordered": True}
                for k in range(attributes)
            ],
            "failures": {"f1": "", "f2": ""},
            "max_changes": 1,
        }
    )


def test_support_possible_puts_alpha_on_the_odds_successors_and_the_failures() -> None:
    from save_odd import ODD

    odd = _odd_grid(8, 3)
    assert isinstance(odd, ODD)
    n = len(odd.situations)
    counts = _sparse_counts(n, 2, 4, seed=5)
    scg = AugmentedSCG.from_counts(
        counts,
        situations=[s.id for s in odd.situations],
        failures=odd.failures,
        odd=odd,
        prior_support="possible",
        alpha=2.0,
    )
    assert scg.storage == "csr" and scg.estimator is not None
    possible = odd.possible_transitions()
    C = counts.toarray()
    for i in (0, 100, 300):
        support = np.zeros(n + 2)
        support[possible[[i]].indices] = 2.0
        support[n:] = 2.0
        expected = (C[i] + support) / (C[i].sum() + support.sum())
        np.testing.assert_allclose(scg.matrix[[i]].toarray()[0], expected, atol=1e-15)
    mass = scg.prior_pseudo_counts().mass()
    totals = scg.row_totals()
    assert scg.prior_dominated == tuple(
        scg.situations[i] for i in range(n) if totals[i] > 0 and mass[i] > totals[i]
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"prior_support": "possible"}, "prior support 'possible' needs the ODD"),
        ({"prior_support": "observed", "estimator": "mle"}, "needs the bayes estimator"),
        ({"prior_support": "sideways"}, "prior support must be all, possible or observed"),
    ],
)
def test_bad_prior_support_options(kwargs: dict[str, object], match: str) -> None:
    from save_odd.errors import OptionError

    with pytest.raises(OptionError, match=match):
        AugmentedSCG.from_counts(np.eye(3), situations=["s1", "s2"], failures=["f1"], **kwargs)  # type: ignore[arg-type]


def test_an_informative_prior_with_a_support_is_refused() -> None:
    from save_odd.errors import OptionError

    prior = AugmentedSCG.from_counts(np.eye(3), situations=["s1", "s2"], failures=["f1"])
    with pytest.raises(OptionError, match="an informative prior SCG has its own"):
        AugmentedSCG.from_counts(
            np.eye(3),
            situations=["s1", "s2"],
            failures=["f1"],
            prior=prior,
            prior_support="observed",
        )


def _storage_cases() -> list[tuple[str, dict[str, object]]]:
    return [
        ("dense", {"n": 60}),
        ("csr", {"estimator": "mle"}),
        ("csr+rank-one", {}),
        ("csr+rank-one", {"unseen": "uniform"}),
        ("csr+rank-one", {"estimator": "mle", "unseen": "uniform"}),
        ("csr", {"prior_support": "observed"}),
        ("csr", {"prior_support": "possible"}),
        ("csr+rank-one", {"prior": "rank-one"}),
        ("csr", {"prior": "csr"}),
        ("dense", {"n": 60, "prior_support": "observed"}),
        ("dense", {"n": 60, "prior": "dense"}),
        ("csr+rank-one", {"n": 120, "layout": "sparse"}),  # the runtime's form below 256
    ]


def _model(
    n: int = 512, prior: str | None = None, counts: object = None, **kw: object
) -> AugmentedSCG:
    odd = _odd_grid(8, 3) if n == 512 else None
    base_counts = _sparse_counts(n, 2, 6, seed=11)
    counts = base_counts if counts is None else counts
    base: dict[str, object] = {
        "situations": [f"s{i + 1}" for i in range(n)],
        "failures": ["f1", "f2"],
        "odd": odd,
        "alpha": 0.5,
    }
    if prior is not None:
        est = "mle" if prior == "csr" else "bayes"
        p = AugmentedSCG.from_counts(base_counts + sp.eye_array(n + 2), estimator=est, **base)  # type: ignore[arg-type]
        assert p.storage == {"rank-one": "csr+rank-one", "csr": "csr", "dense": "dense"}[prior]
        base.update(prior=p, prior_weight=3.0)
    return AugmentedSCG.from_counts(counts, **base, **kw)  # type: ignore[arg-type]


def test_a_small_model_asked_sparse_is_the_dense_model_to_rounding() -> None:
    """``layout="sparse"`` keeps the rank-one form from RANK_ONE_STATES states (failures count)."""
    from save_odd.engine import check
    from save_odd.scg.storage import RANK_ONE_STATES

    for n, kept in ((RANK_ONE_STATES - 3, False), (RANK_ONE_STATES - 2, True), (200, True)):
        counts = _sparse_counts(n, 2, 6, seed=3)
        dense = _model(n=n, counts=counts)
        asked = _model(n=n, counts=counts, layout="sparse")
        assert dense.storage == "dense"
        assert asked.storage == ("csr+rank-one" if kept else "dense")
        X = np.random.default_rng(1).random((dense.n_states, 3))
        np.testing.assert_allclose(asked.matrix @ X, dense.matrix @ X, rtol=0, atol=1e-15)
        props = ['P<=0.5 [ F<=40 "f1" ]', 'P<=0.5 [ F<=40 "f2" ]']
        a, b = check(asked, props), check(dense, props)
        np.testing.assert_allclose(a.values, b.values, rtol=0, atol=1e-13)
        assert np.array_equal(a.violated, b.violated)


@pytest.mark.parametrize(("storage", "kwargs"), _storage_cases())
def test_observe_on_every_storage_equals_re_estimating(
    storage: str, kwargs: dict[str, object]
) -> None:
    scg = _model(**kwargs)  # type: ignore[arg-type]
    assert scg.storage == storage
    n = scg.n_situations
    steps = [
        ("s4", "s2", 2.0, 1.0),
        ("s1", "f1", 1.0, 0.5),
        ("s9", "s9", 3.0, 0.9),
        ("s4", "s5", 0.0, 0.25),
    ]
    current = scg
    counts = np.asarray(sp.csr_array(scg.counts).toarray())
    for src, dst, k, lam in steps:
        current = current.observe(src, dst, k, forgetting=lam)
        i, j = scg.index(src), scg.index(dst)
        counts[i] *= lam
        counts[i, j] += k
        assert current.storage == storage
        assert isinstance(current.counts, type(scg.counts))
    X = np.random.default_rng(0).random((scg.n_states, 2))
    expected = _model(counts=counts if storage == "dense" else sp.csr_array(counts), **kwargs)  # type: ignore[arg-type]
    np.testing.assert_allclose(current.matrix @ X, expected.matrix @ X, rtol=0, atol=1e-13)
    np.testing.assert_allclose(sp.csr_array(current.counts).toarray(), counts, atol=0)
    assert current.unseen == expected.unseen
    assert current.prior_dominated == expected.prior_dominated
    assert sp.csr_array(scg.counts).toarray()[3, 1] != counts[3, 1]  # the original is unchanged
    assert "s4" in scg.unseen and "s4" not in current.unseen and n in (60, 120, 512)


def _same_model(a: AugmentedSCG, b: AugmentedSCG) -> None:
    """Equal to the bit: matrix, counts, unseen and prior-dominated rows."""
    assert a.storage == b.storage
    ma, mb = a.matrix, b.matrix
    if isinstance(ma, np.ndarray):
        assert np.array_equal(ma, mb)
    elif hasattr(ma, "spread"):
        assert np.array_equal(ma.spread, mb.spread) and (ma.sparse != mb.sparse).nnz == 0
    else:
        assert (ma != mb).nnz == 0
    ca, cb = sp.csr_array(a.counts), sp.csr_array(b.counts)
    assert (ca != cb).nnz == 0
    assert a.unseen == b.unseen and a.prior_dominated == b.prior_dominated


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    case=st.sampled_from(_storage_cases()),
    steps=st.lists(
        st.tuples(
            st.integers(0, 11),
            st.integers(0, 13),
            st.sampled_from([1.0, 0.995, 0.5, 1e-300]),
        ),
        min_size=1,
        max_size=12,
    ),
    sink=st.booleans(),
)
def test_observe_many_is_observe_in_order_to_the_bit(
    case: tuple[str, dict[str, object]],
    steps: list[tuple[int, int, float]],
    sink: bool,
) -> None:
    scg = _cached_model(case)
    if sink:
        scg = scg.with_sinks(["s3"])
    n_sit = scg.n_situations
    named = [
        (f"s{i + 1}", f"s{j + 1}" if j < 12 else ("f1", "f2")[j - 12], lam) for i, j, lam in steps
    ]
    named = [
        (s, d if d.startswith("f") or int(d[1:]) <= n_sit else "s1", lam) for s, d, lam in named
    ]
    one_by_one = scg
    for src, dst, lam in named:
        one_by_one = one_by_one.observe(src, dst, forgetting=lam)
    together = scg.observe_many(named)
    _same_model(together, one_by_one)
    assert together.sinks == scg.sinks
    assert scg.observe_many([]) is scg


def test_observe_many_refuses_what_observe_refuses() -> None:
    scg = _cached_model(_storage_cases()[0])
    with pytest.raises(OptionError, match="forgetting factor must be in"):
        scg.observe_many([("s1", "s2", 1.0), ("s1", "s2", 0.0)])
    with pytest.raises(ObservationError, match="failure state"):
        scg.observe_many([("s1", "s2", 1.0), ("f1", "s2", 1.0)])
    with pytest.raises(UnknownStateError):
        scg.observe_many([("s1", "nope", 1.0)])


_CACHED: dict[str, AugmentedSCG] = {}


def _cached_model(case: tuple[str, dict[str, object]]) -> AugmentedSCG:
    key = repr(case)
    if key not in _CACHED:
        storage, kwargs = case
        _CACHED[key] = _model(**kwargs)  # type: ignore[arg-type]
        assert _CACHED[key].storage == storage
    return _CACHED[key]


def test_sinks_and_main_transitions_of_a_rank_one_model_match_its_dense_matrix() -> None:
    scg = _model(n=300)
    assert scg.storage == "csr+rank-one"
    dense = scg.matrix.toarray()
    sunk = scg.with_sinks(["s2", "s7"]).observe("s2", "s3", 5.0)
    assert sunk.storage == "csr+rank-one" and sunk.sinks == ("s2", "s7")
    expected = dense.copy()
    expected[[1, 6]] = 0.0
    expected[[1, 6], [1, 6]] = 1.0
    np.testing.assert_allclose(sunk.matrix.toarray(), expected, atol=1e-15)
    main = scg.main_transitions(4)
    for i in (0, 3, 150, 299):
        order = np.lexsort((np.arange(dense.shape[0]), -dense[i]))[:4]
        order = order[dense[i, order] > 0]
        assert [j for j, _ in main[i]] == order.tolist()
        np.testing.assert_allclose([p for _, p in main[i]], dense[i, order], rtol=1e-14)
    assert scg.main_transitions(0)[5] == []


def test_dense_matrix_of_a_big_model_is_refused_before_allocating(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import save_odd.io.memory as memory
    from save_odd.errors import LimitError

    scg = _big(2_000)
    monkeypatch.setattr(memory, "available_memory", lambda: 10 * 2**20)
    with pytest.raises(LimitError, match=r"a dense 2,002 x 2,002 transition matrix needs 30.6 MiB"):
        scg.dense_matrix()
    monkeypatch.setattr(memory, "available_memory", lambda: None)  # unknown: allowed
    assert scg.dense_matrix().shape == (2002, 2002)


def test_labels_of_a_big_model_make_single_state_masks_on_demand() -> None:
    scg = _big(5_000)
    labels = scg.labels
    assert len(labels) == 5_000 + 6 and "s17" in labels and "nope" not in labels
    assert list(labels)[:4] == ["f1", "f2", "failure", "situation"]
    assert list(labels)[-2:] == ["sink", "out_of_odd"]
    assert np.flatnonzero(labels["s17"]).tolist() == [16]
    with pytest.raises(UnknownLabelError, match=r"known labels: f1, f2, failure, out_of_odd,"):
        scg.label("nope")


def test_describe_reports_storage_support_and_prior_dominated_rows() -> None:
    counts = np.zeros((4, 4))
    counts[0, 1], counts[1, 0], counts[2, 2] = 1.0, 50.0, 3.0
    scg = AugmentedSCG.from_counts(counts, situations=["s1", "s2", "s3"], failures=["f1"])
    d = scg.describe()
    assert d["storage"] == "dense" and d["prior_support"] == "all"
    assert scg.prior_dominated == ("s1", "s3")  # alpha |S| = 4 > 1 and > 3; not > 50
    assert d["prior_dominated"] == 2 and d["prior_dominated_first"] == ["s1", "s3"]
    observed = AugmentedSCG.from_counts(
        counts, situations=["s1", "s2", "s3"], failures=["f1"], prior_support="observed"
    )
    assert observed.prior_dominated == ("s1",)  # 2 states (s2 and f1) > 1 count
    assert observed.describe()["prior_support"] == "observed"
    new = scg.observe("s1", "s2", 10.0)
    assert new.prior_dominated == ("s3",)
    mle = AugmentedSCG.from_counts(
        counts, situations=["s1", "s2", "s3"], failures=["f1"], estimator="mle"
    )
    assert mle.prior_dominated == () and mle.describe()["prior_dominated"] == 0


def test_a_rank_one_matrix_from_matrix_and_its_absorbing_checks() -> None:
    from save_odd.errors import ModelError
    from save_odd.scg.lowrank import SparsePlusRankOne

    n = 300
    sparse = sp.csr_array(sp.eye_array(n) * 0.5)
    spread = np.full(n, 0.5 / n)
    spread[0] = 0.0
    op = SparsePlusRankOne(
        sparse + sp.csr_array(([0.5], ([0], [0])), shape=(n, n)), spread, np.ones(n)
    )
    states = ["f1", *(f"s{i}" for i in range(1, n))]
    scg = AugmentedSCG.from_matrix(op, states=states, failures=["f1"])
    assert scg.storage == "csr+rank-one" and scg.states[-1] == "f1"
    np.testing.assert_allclose(scg.matrix.row(n - 1), np.eye(n)[n - 1])  # absorbing, moved last
    bad = SparsePlusRankOne(sp.csr_array(sp.eye_array(n) * 0.5), np.full(n, 0.5 / n), np.ones(n))
    with pytest.raises(ModelError, match=r"failure 's299' is not absorbing: its row moves to"):
        AugmentedSCG(situations=(*states[1:-1], "s0"), failures=("s299",), matrix=bad)


@pytest.mark.parametrize("kind", ["coo", "csr_matrix", "dense"])
def test_from_counts_takes_any_scipy_sparse_and_sums_duplicates(kind: str) -> None:
    rows, cols, vals = [0, 0, 1, 0], [1, 1, 0, 2], [2.0, 3.0, 4.0, 1.0]
    coo = sp.coo_array((vals, (rows, cols)), shape=(3, 3))
    counts = {"coo": coo, "csr_matrix": sp.csr_matrix(coo), "dense": coo.toarray()}[kind]
    scg = AugmentedSCG.from_counts(
        counts, situations=["s1", "s2"], failures=["f1"], estimator="mle"
    )
    assert isinstance(scg.counts, np.ndarray) and scg.counts[0].tolist() == [0.0, 5.0, 1.0]
    assert scg.dense_matrix()[0].tolist() == [0.0, 5 / 6, 1 / 6]


@pytest.mark.parametrize(
    ("counts", "match"),
    [
        (sp.csr_array(np.array([[1.0, -1.0], [0.0, 0.0]])), "finite non-negative"),
        (sp.csr_array(np.array([[1.0, np.inf], [0.0, 0.0]])), "finite non-negative"),
        (sp.csr_array(np.array([[1e308, 1e308], [0.0, 0.0]])), "counts out of 's1' overflow"),
        (sp.csr_array(np.eye(3)), r"counts have shape \(3, 3\), expected \(2, 2\)"),
    ],
)
def test_bad_sparse_counts_are_model_errors(counts: sp.csr_array, match: str) -> None:
    from save_odd.errors import ModelError

    with pytest.raises(ModelError, match=match):
        AugmentedSCG.from_counts(counts, situations=["s1"], failures=["f1"])
