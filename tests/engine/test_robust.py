from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from save_odd.engine import CheckMethod, CheckResult, check
from save_odd.engine.check import normalise_properties
from save_odd.engine.interval_sparse import SparseIntervals, sparse_robust_step, sparse_robust_until
from save_odd.engine.robust import (
    Resolution,
    RobustResult,
    checked,
    interval_bounds,
    interval_matrices,
    resolve,
    robust_check,
    robust_state_values,
    robust_step,
    robust_until,
)
from save_odd.errors import LimitError, OptionError, SaveOddError
from save_odd.scg import AugmentedSCG
from save_odd.scg.estimators import EstimatorConfig
from save_odd.scg.intervals import SparseBound
from save_odd.scg.lowrank import SparsePlusRankOne
from save_odd.scg.synthetic import counted_scg as counted
from save_odd.scg.synthetic import random_scg

PROPS = [
    'P<0.3 [ F<=10 "f1" ]',
    'P>=0.6 [ G<=8 !"f2" ]',
    'P=? [ "ttc=short" U<=5 "f1" | "f2" ]',
    'P<0.5 [ X "f1" ]',
    'P=? [ F<=0 "f1" ]',
]
UNBOUNDED = ['P<0.9 [ F "f1" ]', 'P>=0.1 [ G !"f2" ]', 'P=? [ !"ttc=short" U "f2" ]']
SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


seeds = st.integers(0, 2**31)


# -- robust values -----------------------------------------------------------------------------
@SETTINGS
@given(seeds, st.integers(1, 8), st.booleans())
def test_degenerate_intervals_give_the_point_check(seed: int, n: int, sparse: bool) -> None:
    scg = random_scg(seed, n, sparse=sparse, sinks=seed % 3, self_loops=seed % 2)
    props = PROPS + UNBOUNDED
    P = scg.dense_matrix()
    robust = robust_check(scg, props, lower=P, upper=P)
    point = check(scg, props)
    np.testing.assert_allclose(robust.lower, point.values, atol=1e-9)
    np.testing.assert_allclose(robust.upper, point.values, atol=1e-9)
    np.testing.assert_array_equal(robust.violated, point.violated)


def test_model_without_counts_gives_the_point_values(small_scg: AugmentedSCG) -> None:
    r = robust_check(small_scg, PROPS + UNBOUNDED)
    np.testing.assert_allclose(r.values, check(small_scg, PROPS + UNBOUNDED).values, atol=1e-12)


@SETTINGS
@given(seeds, st.integers(2, 6), st.sampled_from(["bayes", "mle"]))
@example(177, 2, "mle")  # a sampled row [2e-17, 1.0, 8e-18, 0]: needs the exit-mass solve
@example(514009, 3, "mle")  # greedy rounding residues (1e-16) made {s1, s3} leak: no residue
def test_sampled_matrices_lie_inside_and_the_bounds_are_attained(
    seed: int, n: int, estimator: str
) -> None:
    scg = counted(seed, n, estimator)
    props = normalise_properties(PROPS + UNBOUNDED)
    lo, hi = interval_matrices(scg, 0.8)
    low, high = robust_state_values(scg, props, lo, hi)
    rng = np.random.default_rng(seed)
    for _ in range(4):
        # A random matrix inside the intervals: a random point between two greedy vertices.
        a = resolve(lo, hi, rng.random(scg.n_states), "max")
        b = resolve(lo, hi, rng.random(scg.n_states), "min")
        t = rng.random((scg.n_states, 1))
        inner = AugmentedSCG.from_matrix(
            t * a + (1 - t) * b,
            states=scg.states,
            failures=scg.failures,
            labels={"ttc=short": [s for s in scg.states if scg.label("ttc=short")[scg.index(s)]]},
        )
        values = check(inner, props).state_values
        assert np.all(values >= low - 1e-9) and np.all(values <= high + 1e-9)
    # Unbounded reachability: the minimum is attained by the greedy matrix of its values (the
    # maximum only bounds it, a greedy matrix may pick a trap among equal values).
    target = scg.label("f1")
    cases: list[tuple[Resolution, np.ndarray]] = [("max", high), ("min", low)]
    for how, ref in cases:
        x = robust_until(lo, hi, np.ones(scg.n_states, bool), target, None, how)
        np.testing.assert_allclose(x, ref[:, 5], atol=1e-12)
        extremal = AugmentedSCG.from_matrix(
            resolve(lo, hi, x, how),
            states=scg.states,
            failures=scg.failures,
        )
        attained = check(extremal, ['P=? [ F "f1" ]']).state_values[:, 0]
        if how == "min":
            np.testing.assert_allclose(attained, x, atol=1e-9)
        else:
            assert np.all(attained <= x + 1e-9)
        nxt = robust_step(lo, hi, target.astype(float), how)
        np.testing.assert_allclose(nxt, ref[:, 3], atol=1e-12)


def test_wider_intervals_give_wider_values() -> None:
    scg = counted(11, 6)
    props = PROPS + UNBOUNDED
    narrow = robust_check(scg, props, confidence=0.5)
    wide = robust_check(scg, props, confidence=0.99)
    assert np.all(wide.lower <= narrow.lower + 1e-12)
    assert np.all(wide.upper >= narrow.upper - 1e-12)
    assert np.all(narrow.lower <= narrow.point + 1e-12)
    assert np.all(narrow.point <= narrow.upper + 1e-12)
    assert (wide.upper - wide.lower).max() > (narrow.upper - narrow.lower).max()


def test_model_simultaneity_is_the_default_and_widest() -> None:
    scg = counted(5, 5)
    default = robust_check(scg, PROPS[:1])
    model = robust_check(scg, PROPS[:1], simultaneous="model")
    per_entry = robust_check(scg, PROPS[:1], simultaneous="none")
    np.testing.assert_array_equal(default.upper, model.upper)
    assert default.simultaneous == "model"
    assert np.all(model.upper >= per_entry.upper - 1e-12)
    assert (model.upper - per_entry.upper).max() > 0


# -- worst case and the result -----------------------------------------------------------------
def test_worst_case_is_max_for_upper_and_min_for_lower_bounds() -> None:
    scg = counted(2, 6)
    r = robust_check(scg, ['P<0.3 [ F<=10 "f1" ]', 'P>=0.6 [ G<=8 !"f2" ]', 'P=? [ F "f1" ]'])
    np.testing.assert_array_equal(r.values[:, 0], r.upper[:, 0])
    np.testing.assert_array_equal(r.values[:, 1], r.lower[:, 1])
    np.testing.assert_array_equal(r.values[:, 2], r.upper[:, 2])
    np.testing.assert_array_equal(r.best[:, 0], r.lower[:, 0])
    np.testing.assert_array_equal(r.best[:, 1], r.upper[:, 1])
    assert not r.violated[:, 2].any()


def test_robust_verdict_is_stricter_than_the_point_verdict() -> None:
    counts = np.array([[30.0, 5.0, 5.0], [0, 0, 0], [0, 0, 0]])
    scg = AugmentedSCG.from_counts(
        counts, situations=["s1"], failures=["f1", "f2"], estimator="mle"
    )
    props = ['P<0.2 [ F<=1 "f1" ]']
    assert not check(scg, props).any_violated  # point 0.125
    r = robust_check(scg, props, confidence=0.95)
    assert isinstance(r, CheckResult) and isinstance(r, RobustResult)
    assert r.any_violated and r.ranking() == ["s1"]
    assert r.undecided.tolist() == [[True]]
    assert r.criticality[0] == pytest.approx(r.upper[0, 0] - 0.2)
    more = AugmentedSCG.from_counts(
        counts * 40, situations=["s1"], failures=["f1", "f2"], estimator="mle"
    )
    assert not robust_check(more, props).any_violated


def test_failures_and_sinks_are_exact() -> None:
    scg = counted(4, 5).with_sinks(["s2"])
    r = robust_check(scg, ['P=? [ F<=5 "f1" ]', 'P=? [ F "sink" ]'])
    i = scg.index("s2")
    assert r.lower[i, 0] == r.upper[i, 0] == 0.0
    assert r.lower[i, 1] == r.upper[i, 1] == 1.0
    f1 = scg.index("f1")
    assert r.state_lower[f1, 0] == r.state_upper[f1, 0] == 1.0


def test_to_dict_and_read_only() -> None:
    scg = counted(6, 4)
    r = robust_check(scg, PROPS[:2], confidence=0.9)
    data = r.to_dict()
    assert data["engine"] == "native" and data["confidence"] == 0.9
    assert data["method"] == {"engine": "native", "robust": True, "confidence": 0.9}
    row = data["situations"][0]
    assert set(row) >= {"values", "lower", "upper", "point", "undecided", "violated"}
    assert row["lower"][0] <= row["point"][0] <= row["upper"][0]
    with pytest.raises(ValueError):
        r.lower[0, 0] = 1.0
    assert r.worst is r.values


def test_explicit_bounds_replace_the_data() -> None:
    scg = counted(8, 4)
    _lo, hi = interval_matrices(scg, 0.9)
    P = scg.dense_matrix()
    only_upper = robust_check(scg, PROPS[:1], upper=hi, lower=P)
    assert only_upper.confidence is None and only_upper.simultaneous == "explicit"
    full = robust_check(scg, PROPS[:1], confidence=0.9)
    assert np.all(only_upper.upper <= full.upper + 1e-12)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda lo, hi: (lo[:2], hi), "shape"),
        (lambda lo, hi: (hi + 0.1, hi), "in \\[0, 1\\]|above"),
        (lambda lo, hi: (lo * 0.0, np.eye(len(hi)) * 0.5), "admits no distribution"),
        (lambda lo, hi: (lo, np.where(hi > 0, np.nan, 0.0)), "in \\[0, 1\\]"),
    ],
)
def test_bad_intervals_are_rejected(change: object, message: str) -> None:
    scg = counted(1, 3)
    lo, hi = interval_matrices(scg, 0.9)
    bad_lo, bad_hi = change(lo, hi)  # type: ignore[operator]
    with pytest.raises(SaveOddError, match=message):
        robust_check(scg, PROPS[:1], lower=bad_lo, upper=bad_hi)


@pytest.mark.parametrize("confidence", [0.0, 1.0, 1.5])
def test_bad_confidence(confidence: float) -> None:
    with pytest.raises(SaveOddError, match="confidence"):
        robust_check(counted(1, 3), PROPS[:1], confidence=confidence)
    with pytest.raises(OptionError, match="confidence"):
        interval_matrices(counted(1, 3), confidence)


def test_result_records_the_robust_method() -> None:
    scg = counted(3, 4)
    r = robust_check(scg, PROPS[:2], confidence=0.9)
    assert r.method == CheckMethod(robust=True, confidence=0.9)
    assert r.engine == "native"  # an EngineName: the robust check runs natively


@pytest.mark.parametrize(
    "method",
    [
        CheckMethod(),
        CheckMethod(robust=True),
        CheckMethod(robust=True, confidence=0.8),
        CheckMethod(engine="storm"),
    ],
)
def test_checked_dispatches_on_the_method(method: CheckMethod) -> None:
    if method.engine == "storm":
        pytest.importorskip("stormpy")
    scg = counted(5, 5)
    got = checked(scg, PROPS[:3], method=method, aggregation="sum")
    if method.robust:
        want: CheckResult = robust_check(scg, PROPS[:3], method.confidence, aggregation="sum")
        assert isinstance(got, RobustResult)
        np.testing.assert_array_equal(got.upper, want.upper)
    else:
        want = check(scg, PROPS[:3], engine=method.engine, aggregation="sum")
        assert not isinstance(got, RobustResult)
    assert got.method == method and got.aggregation == "sum"
    np.testing.assert_array_equal(got.values, want.values)
    np.testing.assert_array_equal(got.criticality, want.criticality)


def test_check_robust_output(tmp_path: object, capsys: pytest.CaptureFixture[str]) -> None:
    import json
    from pathlib import Path

    from save_odd.cli.check import robust_check_output
    from save_odd.pctl.parser import parse_property

    counts = np.array([[30.0, 5.0, 5.0], [0, 0, 0], [0, 0, 0]])
    scg = AugmentedSCG.from_counts(
        counts, situations=["s1"], failures=["f1", "f2"], estimator="mle"
    )
    props = [parse_property('P<0.2 [ F<=1 "f1" ]')]
    path = Path(str(tmp_path)) / "m.json"
    assert robust_check_output(scg, props, path, confidence=0.95) is True
    out = capsys.readouterr().out
    assert "data needed" in out and "undecided" in out and "0.125" not in out.split("\n")[0]
    assert robust_check_output(scg, props, path, json_out=True) is True
    row = json.loads(capsys.readouterr().out)["situations"][0]
    assert row["lower"][0] < row["point"][0] == 0.125 < 0.2 < row["upper"][0]
    assert row["data_needed"][0] > 0 and row["data_needed_total"] == row["data_needed"][0]


def test_cached_intervals_equal_the_models_own() -> None:
    base = counted(9, 6)
    for scg in (base, base.with_sinks(["s2"]), base.with_sinks(["s2", "s4"]), base):
        for simultaneous in ("model", "row"):
            lo, hi = interval_matrices(scg, 0.9, simultaneous=simultaneous)
            ref_lo, ref_hi = scg.intervals(0.9, simultaneous=simultaneous)
            np.testing.assert_array_equal(lo, ref_lo)
            np.testing.assert_array_equal(hi, ref_hi)


# -- huge step bounds --------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(3))
def test_huge_robust_bound_is_the_fixed_point(seed: int) -> None:
    scg = counted(seed, 12)
    huge = robust_check(
        scg, ['P<0.3 [ F<=1000000000000 "f1" ]', 'P>=0.6 [ G<=1000000000000 !"f2" ]']
    )
    past = robust_check(scg, ['P<0.3 [ F<=20000 "f1" ]', 'P>=0.6 [ G<=20000 !"f2" ]'])
    np.testing.assert_array_equal(huge.state_lower, past.state_lower)
    np.testing.assert_array_equal(huge.state_upper, past.state_upper)


def test_huge_robust_bound_without_fixed_point_is_refused() -> None:
    from save_odd.engine import budget
    from save_odd.engine.interval_step import ROBUST_STEP_WORK, robust_until

    lo = np.array([[0.0, 1.0, 0.0], [0.5, 0.0, 0.5], [0.0, 0.0, 1.0]])
    slow = np.array([[0.0, 1.0, 0.0], [1 - 1e-6, 0.0, 1e-6], [0.0, 0.0, 1.0]])
    left, right = np.array([True, True, False]), np.array([False, False, True])
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(budget, "MAX_ITERATION_WORK", 100 * ROBUST_STEP_WORK)  # 100 steps
        with pytest.raises(LimitError, match=r"robust max until: step bound 1000000000000"):
            robust_until(slow, slow, left, right, 10**12, "max")  # far from its limit 1
        assert robust_until(lo, lo, left, right, 90, "max")[0] == pytest.approx(1.0)
        # within 100 steps the iterates meet the unbounded value: any bound is answered
        far = robust_until(lo, lo, left, right, 10**12, "max")
        np.testing.assert_allclose(far, robust_until(lo, lo, left, right, None, "max"))


def test_robust_refuses_dense_arrays_past_the_memory_available(
    small_scg: AugmentedSCG, monkeypatch: pytest.MonkeyPatch
) -> None:
    from save_odd.io import memory

    monkeypatch.setattr(memory, "available_memory", lambda: 1000)
    with pytest.raises(LimitError, match=r"robust checking of 5 states \(8 dense 5 x 5 arrays\)"):
        robust_check(small_scg, PROPS)


# -- sparse and rank-one models at scale ---------------------------------------------------------
def sparse_counts(seed: int, n_sit: int, successors: int = 6, failing: float = 0.6) -> sp.csr_array:
    """Counts of ``n_sit`` situations and two failures, ``successors`` observed per row."""
    rng = np.random.default_rng(seed)
    n = n_sit + 2
    rows = np.repeat(np.arange(n_sit), successors)
    cols = rng.integers(0, n, size=rows.size)
    cols[::successors] = np.minimum(np.arange(n_sit) + 1, n_sit - 1)  # a walk through the grid
    to_failure = rng.random(n_sit) < failing
    cols[1::successors] = np.where(to_failure, n_sit + rng.integers(0, 2, n_sit), np.arange(n_sit))
    data = rng.integers(1, 40, size=rows.size).astype(float)
    counts = sp.csr_array((data, (rows, cols)), shape=(n, n))
    counts.sum_duplicates()
    never_left = np.flatnonzero(rng.random(n_sit) < 0.01)
    keep = np.ones(n)
    keep[never_left] = 0.0
    counts = sp.csr_array(sp.diags_array(keep) @ counts)
    counts.eliminate_zeros()
    return counts


def sparse_model(counts: sp.csr_array, n_sit: int, estimator: str = "mle") -> AugmentedSCG:
    """The MLE model of sparse counts (CSR matrix, CSR counts), labels ``low`` on a tenth."""
    n = counts.shape[0]
    totals = np.asarray(counts.sum(axis=1)).ravel()
    scale = np.divide(1.0, totals, out=np.zeros(n), where=totals > 0)
    loops = np.flatnonzero(totals <= 0)  # never left, and the failures: self-loops
    matrix = sp.csr_array(sp.diags_array(scale) @ counts) + sp.csr_array(
        (np.ones(loops.size), (loops, loops)), shape=(n, n)
    )
    situations = tuple(f"s{i}" for i in range(n_sit))
    return AugmentedSCG(
        situations=situations,
        failures=("f1", "f2"),
        matrix=sp.csr_array(matrix),
        counts=counts,
        estimator=EstimatorConfig(estimator),  # type: ignore[arg-type]
        extra_labels={"low": frozenset(situations[::10])},
    )


def rank_one_point(counts: sp.csr_array, n_sit: int, alpha: float) -> SparsePlusRankOne:
    """The uniform-prior Bayes estimate ``diag(w) C + alpha w 1^T``, failures absorbing."""
    n = counts.shape[0]
    w = np.zeros(n)
    w[:n_sit] = 1.0 / (np.asarray(counts.sum(axis=1)).ravel()[:n_sit] + alpha * n)
    fail = np.arange(n_sit, n)
    loops = sp.csr_array((np.ones(fail.size), (fail, fail)), shape=(n, n))
    return SparsePlusRankOne.uniform(sp.csr_array(sp.diags_array(w) @ counts) + loops, alpha * w)


def dense_rows(bound: SparseBound, rows: np.ndarray) -> np.ndarray:
    """Rows of a sparse bound, dense (len(rows) x n)."""
    return np.vstack([bound.row(int(i)) for i in rows])


SCALE_PROPS = ['P<0.3 [ F<=3 "f1" ]', 'P>=0.6 [ G<=2 !"f2" ]', 'P<0.5 [ X "f1" ]']


def test_ten_thousand_situations_rank_one_step_by_step_against_dense_rows() -> None:
    """Every robust step of F<=3 on a 10^4-state uniform-prior model, checked row by row.

    The bounds are never dense; a sample of rows is, and each step's values on those rows are
    the dense greedy's (:func:`resolve`) applied to the previous step's vector.
    """
    n_sit = 10_000
    counts = sparse_counts(11, n_sit)
    model = sparse_model(counts, n_sit, "bayes")
    lo, hi = interval_bounds(model, 0.95)
    assert isinstance(lo, SparseBound) and isinstance(hi, SparseBound)
    assert lo.explicit.nnz == counts.nnz + 2  # no N^2 anywhere
    sample = np.random.default_rng(0).choice(n_sit, size=120, replace=False)
    lo_rows, hi_rows = dense_rows(lo, sample), dense_rows(hi, sample)
    bounds = SparseIntervals.of(lo, hi)
    target = np.zeros(n_sit + 2)
    target[n_sit] = 1.0
    transient = np.arange(n_sit + 2) < n_sit
    for how in ("max", "min"):
        x = target
        for _ in range(3):
            new = np.where(transient, sparse_robust_step(bounds, x, how), target)
            expected = resolve(lo_rows, hi_rows, x, how) @ x
            np.testing.assert_allclose(new[sample], expected, atol=1e-12, rtol=0)
            x = new
        until = sparse_robust_until(bounds, np.ones(n_sit + 2, bool), target > 0, 3, how)
        np.testing.assert_array_equal(until, x)


def test_ten_thousand_situations_rank_one_bracket_the_point_estimate() -> None:
    """lower <= point <= upper for the uniform-prior estimate, bounded and unbounded."""
    n_sit = 10_000
    counts = sparse_counts(5, n_sit)
    model = sparse_model(counts, n_sit, "bayes")
    lo, hi = interval_bounds(model, 0.9)
    props = normalise_properties([*SCALE_PROPS, 'P=? [ F "f1" ]'])
    low, high = robust_state_values(model, props, lo, hi)
    point_matrix = rank_one_point(counts, n_sit, 1.0)
    f1 = np.zeros(n_sit + 2)
    f1[n_sit] = 1.0
    f2 = np.roll(f1, 1)
    transient = np.arange(n_sit + 2) < n_sit
    point = np.zeros((n_sit + 2, len(props)))
    reach, avoid = f1.copy(), 1.0 - f2
    for _ in range(3):
        reach = np.where(transient, point_matrix @ reach, f1)
    for _ in range(2):
        avoid = np.where(transient, point_matrix @ avoid, 1.0 - f2)
    point[:, 0], point[:, 1], point[:, 2] = reach, avoid, point_matrix @ f1
    # unbounded: (I - P_AA) x = P_A f1 by GMRES on the rank-one products (scipy only)
    from scipy.sparse.linalg import LinearOperator, gmres

    idx = np.flatnonzero(transient)

    def product(y: np.ndarray) -> np.ndarray:
        full = np.zeros(n_sit + 2)
        full[idx] = y.ravel()
        return np.asarray(y.ravel() - (point_matrix @ full)[idx])

    system = LinearOperator((idx.size, idx.size), matvec=product, dtype=np.float64)
    solved, info = gmres(system, (point_matrix @ f1)[idx], rtol=1e-13, atol=0.0, restart=80)
    assert info == 0
    x = f1.copy()
    x[idx] = solved
    point[:, 3] = x
    assert (low <= point + 1e-9).all() and (point <= high + 1e-9).all()
    assert (high - low).max() > 0.01  # the intervals are not points


@pytest.mark.parametrize("estimator", ["mle", "bayes"])
def test_sparse_counts_check_as_the_same_dense_model(estimator: str) -> None:
    """A model stored sparse (CSR counts) gets the robust verdict of its dense twin."""
    n_sit = 300
    counts = sparse_counts(3, n_sit)
    sparse = sparse_model(counts, n_sit, estimator)
    dense = replace(sparse, counts=counts.toarray())
    props = SCALE_PROPS + UNBOUNDED[:2]
    for sunk in ((), ("s4", "s17")):
        ours = robust_check(sparse.with_sinks(sunk) if sunk else sparse, props, 0.9)
        reference = robust_check(dense.with_sinks(sunk) if sunk else dense, props, 0.9)
        for a, b in ((ours.lower, reference.lower), (ours.upper, reference.upper)):
            np.testing.assert_allclose(a, b, atol=1e-9, rtol=0)
        np.testing.assert_array_equal(ours.violated, reference.violated)
        if estimator == "mle":  # the model's matrix is the MLE estimate
            assert (ours.lower <= ours.point + 1e-9).all()
            assert (ours.point <= ours.upper + 1e-9).all()


def test_ten_thousand_situations_mle_robust_check_end_to_end() -> None:
    """robust_check on a 10^4-situation model stored sparse: every row has a shared upper bound."""
    n_sit = 10_000
    model = sparse_model(sparse_counts(9, n_sit), n_sit, "mle")
    result = robust_check(model, SCALE_PROPS, 0.95)
    assert result.values.shape == (n_sit, 3)
    assert (result.lower <= result.point + 1e-9).all()
    assert (result.point <= result.upper + 1e-9).all()
    _, hi = interval_bounds(model, 0.95)
    assert isinstance(hi, SparseBound) and (hi.rest[:n_sit][model.row_totals() > 0] > 0).all()


def test_sparse_robust_checking_refuses_before_allocating(monkeypatch: pytest.MonkeyPatch) -> None:
    from save_odd.io import memory

    model = sparse_model(sparse_counts(1, 2000), 2000)
    monkeypatch.setattr(memory, "available_memory", lambda: 10_000)
    with pytest.raises(LimitError, match="robust checking of 2002 states"):
        robust_check(model, SCALE_PROPS[:1])
