from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from save_odd import AugmentedSCG, load_any
from save_odd.analysis import synthesise
from save_odd.engine import CheckMethod, check, normalise_properties
from save_odd.pctl.parser import parse_bound

AUTHORS = ["P=?[F<50 s=f1]", "P=?[F<50 s=f2]"]


def authors_properties() -> list[object]:
    return list(normalise_properties(AUTHORS, [parse_bound("<0.99"), parse_bound("<0.95")]))


def test_authors_variant_20_as_published(paper_dir: Path) -> None:
    scg = load_any(paper_dir / "rq1-variant20-deployment.csv")
    props = authors_properties()
    free = synthesise(scg, props, max_sinks=None)  # type: ignore[arg-type]
    assert free.sinks == ("s2", "s1", "s4", "s5", "s3")
    assert free.success and free.vacuous
    # their worst error 0.04999280470967707 comes from a model with a 1/2-per-tick Turn module
    assert free.worst_criticality == pytest.approx(0.04999280470967707, abs=1e-8)
    limited = synthesise(scg, props, max_sinks=4)  # type: ignore[arg-type]
    assert not limited.success and limited.sinks == ("s2", "s1", "s4", "s5")
    assert not limited.vacuous and len(limited.iterations) == 5


def chain() -> AugmentedSCG:
    P = [
        [0.6, 0.3, 0.0, 0.1, 0.0],
        [0.0, 0.5, 0.3, 0.0, 0.2],
        [0.0, 0.0, 0.9, 0.0, 0.1],
        [0, 0, 0, 1, 0],
        [0, 0, 0, 0, 1],
    ]
    return AugmentedSCG.from_matrix(P, states=["s1", "s2", "s3", "f1", "f2"], failures=["f1", "f2"])


def test_current_already_safe_changes_nothing() -> None:
    scg = chain()
    props = ['P<0.5 [ F<=10 "f2" ]']
    r = check(scg, props)
    safe = [s for i, s in enumerate(scg.situations) if not r.violated[i].any()]
    assert safe, "the fixture needs a safe situation"
    out = synthesise(scg, props, current=safe[0])
    assert not out.changed and out.sinks == () and out.model is scg


def test_sinks_most_critical_first_and_respects_limit() -> None:
    scg = chain()
    props = ['P<0.05 [ F<=10 "f2" ]', 'P<0.05 [ F<=10 "f1" ]']
    first = check(scg, props)
    out = synthesise(scg, props, max_sinks=1)
    assert out.sinks == (first.ranking()[0],)
    assert out.iterations[0].chosen == first.ranking()[0]
    zero = synthesise(scg, props, max_sinks=0)
    assert zero.sinks == () and not zero.success


def test_ties_broken_by_situation_order() -> None:
    P = np.zeros((3, 3))
    P[0, 2] = P[1, 2] = 1.0
    P[2, 2] = 1.0
    scg = AugmentedSCG.from_matrix(P, states=["s1", "s2", "f1"], failures=["f1"])
    out = synthesise(scg, ['P<0.5 [ X "f1" ]'], max_sinks=1)
    assert out.sinks == ("s1",)


def test_violation_on_a_strict_bound_is_sunk() -> None:
    P = [[0.5, 0.5], [0.0, 1.0]]
    scg = AugmentedSCG.from_matrix(P, states=["s1", "f1"], failures=["f1"])
    out = synthesise(scg, ['P<0.5 [ X "f1" ]'])
    assert out.iterations[0].worst == 0.0 and out.iterations[0].violations == 1
    assert out.sinks == ("s1",) and out.success and out.vacuous


@given(st.integers(2, 12), st.integers(0, 2**31), st.integers(0, 5))
@settings(max_examples=40, deadline=None)
def test_synthesis_invariants(n: int, seed: int, max_sinks: int) -> None:
    rng = np.random.default_rng(seed)
    P = rng.random((n + 2, n + 2)) * (rng.random((n + 2, n + 2)) < 0.6)
    P[:, n] += 0.05
    P /= P.sum(axis=1, keepdims=True)
    states = [f"s{i + 1}" for i in range(n)] + ["f1", "f2"]
    scg = AugmentedSCG.from_matrix(P, states=states, failures=["f1", "f2"])
    props = ['P<0.3 [ F<=8 "f1" ]']
    out = synthesise(scg, props, max_sinks=max_sinks)
    assert len(out.sinks) <= max_sinks
    assert out.success == (not check(out.model, props).any_violated)
    assert out.vacuous == (len(out.model.sinks) == n)
    assert list(out.sinks) == [it.chosen for it in out.iterations[:-1]]
    worst = [it.worst for it in out.iterations]
    assert worst[-1] <= worst[0] + 1e-12  # sinking never makes the worst situation worse


def test_robust_synthesis_needs_the_worst_case_to_hold() -> None:
    counts = np.zeros((4, 4))
    counts[0] = [30, 5, 0, 2]  # s1: P(f2) in one step about 0.05 on 37 observations
    counts[1] = [5, 30, 0, 0]
    scg = AugmentedSCG.from_counts(
        counts, situations=["s1", "s2"], failures=["f1", "f2"], estimator="mle"
    )
    props = ['P<0.1 [ X "f2" ]']
    point = synthesise(scg, props)
    assert point.success and not point.changed
    robust = synthesise(scg, props, method=CheckMethod(robust=True, confidence=0.95))
    assert robust.changed and robust.sinks[0] == "s1"
    assert robust.success


def test_robust_selection_rejects_thin_evidence() -> None:
    from save_odd.analysis import select

    thin = np.zeros((3, 3))
    thin[0] = [18, 0, 1]
    rich = np.zeros((3, 3))
    rich[0] = [1800, 0, 100]
    thin[1] = rich[1] = [0, 5000, 0]  # s2 well observed in both

    def mk(c: np.ndarray) -> AugmentedSCG:
        return AugmentedSCG.from_counts(
            c, situations=["s1", "s2"], failures=["f1"], estimator="mle"
        )

    props = ['P<0.08 [ X "f1" ]']
    assert select({"thin": mk(thin), "rich": mk(rich)}, props, current="s1", seed=0).tied == (
        "thin",
        "rich",
    )
    robust = select(
        {"thin": mk(thin), "rich": mk(rich)},
        props,
        current="s1",
        seed=0,
        method=CheckMethod(robust=True),
    )
    assert robust.choice == "rich"
    assert not next(c for c in robust.candidates if c.name == "thin").admissible


@settings(max_examples=10, deadline=None)
@given(n=st.integers(2, 120), seed=st.integers(0, 2**31), sparse=st.booleans())
@example(n=2, seed=323, sparse=False)  # random_scg rows with failure weights only
def test_native_synthesis_agrees_with_storm(n: int, seed: int, sparse: bool) -> None:
    """Incremental re-checks (engine.sinking) and Storm on each sunk model pick the same sinks."""
    pytest.importorskip("stormpy")
    from save_odd.scg.synthetic import random_scg

    scg = random_scg(seed, n, sparse=sparse, failure_rates=(0.002, 0.05))
    props = ['P<0.6 [ F<=20 "f1" ]', 'P<0.5 [ F<=20 "f2" ]', 'P>=0.4 [ G<=20 !"f2" ]']
    native = synthesise(scg, props, max_sinks=3)
    storm = synthesise(scg, props, max_sinks=3, method=CheckMethod(engine="storm"))
    for a, b in zip(native.iterations, storm.iterations, strict=False):
        np.testing.assert_allclose(a.criticality, b.criticality, rtol=0, atol=1e-9)
        if a.chosen != b.chosen:  # only a near-tie in criticality may order them otherwise
            assert a.chosen is not None and b.chosen is not None
            crit = np.asarray(a.criticality)
            assert abs(crit[scg.index(a.chosen)] - crit[scg.index(b.chosen)]) < 1e-9
            break
    else:
        assert native.sinks == storm.sinks
        np.testing.assert_allclose(native.values, storm.values, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_synthesis_on_a_rank_one_model_equals_its_dense_twin(seed: int) -> None:
    from save_odd.scg.synthetic import rank_one_scg

    model = rank_one_scg(seed, 300 + seed, successors=8, alpha=0.05, unseen=3, sinks=seed % 2)
    twin = AugmentedSCG.from_matrix(
        model.matrix.toarray(),
        states=model.states,
        failures=model.failures,
        labels={
            k: [model.states[i] for i in np.flatnonzero(model.label(k))] for k in ("ttc=short",)
        },
    )
    twin = twin.with_sinks(model.sinks) if model.sinks else twin
    props = ['P<0.3 [ F<=5 "f1" ]', 'P<0.3 [ F "f1" ]', 'P>=0.5 [ G<=4 !"failure" ]']
    got = synthesise(model, props, max_sinks=5)  # type: ignore[arg-type]
    want = synthesise(twin, props, max_sinks=5)
    assert got.sinks == want.sinks and got.sinks
    assert got.success == want.success
    np.testing.assert_allclose(got.values, want.values, atol=1e-12, rtol=0)
    for a, b in zip(got.iterations, want.iterations, strict=True):
        np.testing.assert_allclose(a.criticality, b.criticality, atol=1e-12, rtol=0)
    np.testing.assert_array_equal(
        got.model.matrix.toarray(), model.with_sinks(got.sinks).matrix.toarray()
    )
