from __future__ import annotations

import importlib

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.engine.check import normalise_properties
from save_odd.engine.robust import interval_bounds, interval_matrices, robust_state_values
from save_odd.engine.storm import require_stormpy
from save_odd.engine.storm_interval import interval_entries, storm_interval_values
from save_odd.errors import DependencyNotInstalled, LimitError, SaveOddError
from save_odd.scg import AugmentedSCG
from save_odd.scg.estimators import EstimatorConfig
from save_odd.scg.intervals import SparseBound
from save_odd.scg.synthetic import random_scg

BOUNDED = [
    'P<0.3 [ F<=20 "f1" ]',
    'P>=0.6 [ G<=8 !"f2" ]',
    'P=? [ "ttc=short" U<=6 "f1" | "f2" ]',
    'P=? [ F<=0 "f1" ]',
]
UNBOUNDED = ['P=? [ F "f1" ]', 'P>=0.1 [ G !"f2" ]', 'P=? [ !"ttc=short" U "f2" ]']
AGREE = 1e-9


def test_missing_stormpy_is_reported(monkeypatch: pytest.MonkeyPatch) -> None:
    real = importlib.import_module

    def fake(name: str, package: str | None = None) -> object:
        if name == "stormpy":
            raise ImportError(name)
        return real(name, package)

    monkeypatch.setattr(importlib, "import_module", fake)
    with pytest.raises(DependencyNotInstalled, match="stormpy"):
        require_stormpy()


def learnt(seed: int, n: int, estimator: str, sinks: int) -> AugmentedSCG:
    base = random_scg(seed, n, self_loops=seed % 2, no_failure_rows=seed % 3, unreachable=1)
    rng = np.random.default_rng(seed)
    counts = np.round(base.dense_matrix() * rng.integers(3, 60, size=(base.n_states, 1)))
    counts[base.n_situations :] = 0.0
    labels = {"ttc=short": [base.states[i] for i in np.flatnonzero(base.label("ttc=short"))]}
    scg = AugmentedSCG.from_counts(
        counts,
        situations=base.situations,
        failures=base.failures,
        estimator=estimator,  # type: ignore[arg-type]
        labels=labels,
    )
    return scg.with_sinks(scg.situations[:sinks])


models = st.fixed_dictionaries(
    {
        "seed": st.integers(0, 2**31),
        "n": st.integers(1, 10),
        "estimator": st.sampled_from(["bayes", "mle"]),
        "sinks": st.integers(0, 2),
        "confidence": st.sampled_from([0.5, 0.9, 0.99]),
    }
)


@pytest.mark.filterwarnings("ignore")
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(models)
def test_agrees_with_storm_interval_models(spec: dict[str, object]) -> None:
    pytest.importorskip("stormpy")
    scg = learnt(
        int(spec["seed"]),  # type: ignore[call-overload]
        int(spec["n"]),  # type: ignore[call-overload]
        str(spec["estimator"]),
        int(spec["sinks"]),  # type: ignore[call-overload]
    )
    lo, hi = interval_matrices(scg, float(spec["confidence"]))  # type: ignore[arg-type]
    # Storm checks unbounded until only on graph-preserving models (Bayes intervals are).
    graph_preserving = not ((hi > 0) & (lo <= 0)).any()
    props = normalise_properties(BOUNDED + (UNBOUNDED if graph_preserving else []))
    ours = robust_state_values(scg, props, lo, hi)
    storm = storm_interval_values(scg, props, lo, hi)
    np.testing.assert_allclose(ours[0], storm[0], atol=AGREE, rtol=0)
    np.testing.assert_allclose(ours[1], storm[1], atol=AGREE, rtol=0)


def test_storm_limits_are_errors() -> None:
    pytest.importorskip("stormpy")
    scg = learnt(3, 4, "mle", 0)
    lo, hi = interval_matrices(scg, 0.9)
    assert ((hi > 0) & (lo <= 0)).any()
    with pytest.raises(SaveOddError, match="graph-preserving"):
        storm_interval_values(scg, normalise_properties(UNBOUNDED[:1]), lo, hi)
    with pytest.raises(SaveOddError, match="X"):
        storm_interval_values(scg, normalise_properties(['P=? [ X "f1" ]']), lo, hi)


def test_unknown_label_fails_before_building() -> None:
    pytest.importorskip("stormpy")
    from save_odd.errors import UnknownLabelError

    scg = learnt(1, 3, "bayes", 0)
    lo, hi = interval_matrices(scg, 0.9)
    with pytest.raises(UnknownLabelError):
        storm_interval_values(scg, normalise_properties(['P=? [ F<=3 "nope" ]']), lo, hi)


# -- sparse bounds (explicit entries + a shared value per row) ------------------------------------
def _uniform_prior_model(seed: int, n_sit: int) -> AugmentedSCG:
    """A model with sparse counts and the uniform Dirichlet prior over every state."""
    rng = np.random.default_rng(seed)
    n = n_sit + 2
    rows = np.repeat(np.arange(n_sit), 4)
    cols = rng.integers(0, n, size=rows.size)
    counts = sp.csr_array((rng.integers(1, 30, rows.size).astype(float), (rows, cols)), (n, n))
    totals = np.asarray(counts.sum(axis=1)).ravel()
    scale = np.divide(1.0, totals, out=np.zeros(n), where=totals > 0)
    loops = np.flatnonzero(totals <= 0)
    matrix = sp.csr_array(sp.diags_array(scale) @ counts) + sp.csr_array(
        (np.ones(loops.size), (loops, loops)), shape=(n, n)
    )
    situations = tuple(f"s{i}" for i in range(n_sit))
    return AugmentedSCG(
        situations=situations,
        failures=("f1", "f2"),
        matrix=sp.csr_array(matrix),
        counts=sp.csr_array(counts),
        estimator=EstimatorConfig("bayes", alpha=0.5),
        extra_labels={"ttc=short": frozenset(situations[::7])},
    )


def test_sparse_rank_one_bounds_agree_with_storm() -> None:
    pytest.importorskip("stormpy")
    scg = _uniform_prior_model(4, 300)  # > 256 states: stored sparse
    lo, hi = interval_bounds(scg, 0.9)
    assert isinstance(lo, SparseBound) and isinstance(hi, SparseBound)
    assert float(lo.rest[:300].min()) > 0.0  # graph-preserving: Storm checks unbounded too
    props = normalise_properties(BOUNDED + UNBOUNDED)
    ours = robust_state_values(scg, props, lo, hi)
    storm = storm_interval_values(scg, props, lo, hi)
    np.testing.assert_allclose(ours[0], storm[0], atol=AGREE, rtol=0)
    np.testing.assert_allclose(ours[1], storm[1], atol=AGREE, rtol=0)
    bounded = normalise_properties(BOUNDED)
    dense = robust_state_values(scg, bounded, lo.toarray(), hi.toarray())
    np.testing.assert_allclose(ours[0][:, : len(bounded)], dense[0], atol=1e-12, rtol=0)
    np.testing.assert_allclose(ours[1][:, : len(bounded)], dense[1], atol=1e-12, rtol=0)


def test_sparse_entries_are_the_dense_entries() -> None:
    scg = _uniform_prior_model(2, 300).with_sinks(("s3",))
    lo, hi = interval_bounds(scg, 0.95)
    assert isinstance(lo, SparseBound) and isinstance(hi, SparseBound)
    ours = interval_entries(lo, hi)
    reference = interval_entries(lo.toarray(), hi.toarray())
    for a, b in zip(ours, reference, strict=True):
        np.testing.assert_array_equal(a, b)


def test_too_many_transitions_for_storm_is_refused_before_building(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from save_odd.engine import storm_interval

    scg = _uniform_prior_model(1, 300)
    lo, hi = interval_bounds(scg, 0.9)
    monkeypatch.setattr(storm_interval, "STORM_INTERVAL_TRANSITIONS", 10_000)
    with pytest.raises(LimitError, match=r"at most 10,000 transitions; this one has 90,[0-9]{3}"):
        storm_interval_values(scg, normalise_properties(BOUNDED[:1]), lo, hi)
