"""Evidence per controller, time-based forgetting, the design-time estimator, sinks unseen."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.runtime import (
    Analyser,
    MapeLoop,
    Observation,
    OnlineModel,
    RecordingSystem,
    RuntimeConfig,
    Transition,
    learn,
    row_factor,
    runtime_estimator,
)
from save_odd.scg import AugmentedSCG

from .conftest import PROPS, base_counts
from .stream import stream


def _open(tmp_path, model, candidates, config, controller="a"):
    return MapeLoop.open(
        tmp_path / "k.sqlite",
        model=model,
        managed=RecordingSystem(),
        config=config,
        candidates=candidates,
        controller=controller,
    )


def test_a_switch_does_not_inherit_another_controllers_counts(tmp_path, model, other, config):
    """Each controller's model is its design-time counts plus what was seen while it was in
    force, however often the loop switched."""
    loop = _open(tmp_path, model, {"a": model, "b": other}, config)
    loop.run(stream())
    kb = loop.knowledge
    switches = {int(d["seq"]): d["controller"] for d in kb.decisions() if d["kind"] == "adapt"}
    assert "b" in switches.values(), "the stream must switch to b"
    own = {"a": model, "b": other}
    seen = {"a": 0, "b": 0}
    in_force = "a"
    by_seq: dict[int, list[Transition]] = {}
    for x in kb.transitions():
        by_seq.setdefault(x.seq, []).append(x)
    for seq in sorted(set(by_seq) | set(switches)):
        xs = by_seq.get(seq, [])
        own[in_force] = learn(own[in_force], xs, config.forgetting)
        seen[in_force] += len(xs)
        in_force = switches.get(seq, in_force) or in_force
    assert seen["a"] and seen["b"]
    for name in ("a", "b"):
        got = np.asarray(loop.evidence.scg(name).counts)
        assert np.allclose(got, np.asarray(own[name].counts), rtol=0, atol=1e-9)
    # b's model never saw a's transitions: it differs from the fleet's, which has them all
    assert not np.allclose(np.asarray(loop.evidence.scg("b").counts), loop.fleet_scg.counts)
    assert kb.state.transitions == len(kb.transitions()) == seen["a"] + seen["b"]
    loop.close()


def test_restart_rebuilds_each_controllers_evidence(tmp_path, model, other, config):
    obs = stream()
    loop = _open(tmp_path, model, {"a": model, "b": other}, config)
    loop.run(obs[:200])
    loop.close()
    again = _open(tmp_path, model, {"a": model, "b": other}, config)
    again.run(obs[200:])
    ref = _open(tmp_path / "ref", model, {"a": model, "b": other}, config)
    ref.run(obs)
    for name in ("a", "b"):
        assert np.array_equal(again.evidence.scg(name).counts, ref.evidence.scg(name).counts)
    assert again.state.controller == ref.state.controller
    assert again.sinks.to_dict() == ref.sinks.to_dict()
    again.close()
    ref.close()


@settings(
    deadline=None, max_examples=40, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    per_second=st.integers(1, 12),
    seconds=st.integers(1, 40),
    half_life=st.floats(0.5, 100.0),
)
def test_time_forgetting_is_invariant_to_transitions_per_second(
    model, per_second, seconds, half_life
):
    """The weight left of evidence counted at t0 is 0.5 ** ((t - t0) / half-life), however many
    transitions came in between."""

    def run(k: int) -> np.ndarray:
        online = OnlineModel(model, model.counts, 1.0, half_life, lambda c: model)
        xs = [Transition(1, float(t), 0, "s1", "s2") for t in range(seconds + 1) for _ in range(k)]
        online.count(xs)
        return np.array(online.counts.matrix())

    for k in (1, per_second):
        got = run(k)
        left = 0.5 ** (seconds / half_life)
        # entries of row s1 never counted online: only the design-time counts, decayed
        untouched = [j for j in range(model.n_states) if j != 1]
        assert np.allclose(got[0, untouched], model.counts[0, untouched] * left, rtol=1e-9)
        # other rows are not touched at all
        assert np.array_equal(got[1:], model.counts[1:])


def test_row_factor_per_transition_and_per_time():
    assert row_factor(0.9, None, 100.0, 0.0) == 0.9
    assert row_factor(0.9, 10.0, 5.0, None) == 1.0
    assert row_factor(0.9, 10.0, 30.0, 10.0) == pytest.approx(0.25)
    assert 0 < row_factor(1.0, 1e-3, 1e9, 0.0) < 1e-200  # never 0


def test_the_loop_starts_from_the_certified_model(odd):
    """The default configuration estimates with the design-time model's own estimator."""
    ids = [s.id for s in odd.situations]
    design = AugmentedSCG.from_counts(base_counts(), situations=ids, failures=["f1"], odd=odd)
    build = runtime_estimator(design, RuntimeConfig(properties=PROPS))
    assert np.array_equal(np.asarray(build(design.counts).matrix), np.asarray(design.matrix))
    forced = runtime_estimator(
        design, RuntimeConfig(properties=PROPS, estimator="bayes", alpha=0.1)
    )
    assert not np.allclose(np.asarray(forced(design.counts).matrix), np.asarray(design.matrix))


def test_a_large_loop_model_is_kept_sparse_plus_rank_one_and_certified(monkeypatch):
    """From RANK_ONE_STATES states the loop's models are the design-time model to rounding."""
    import scipy.sparse as sp

    from save_odd.engine import check
    from save_odd.runtime import evidence
    from save_odd.scg.storage import RANK_ONE_STATES

    assert evidence.online_layout(RANK_ONE_STATES) == "sparse"  # numba is a test dependency
    assert evidence.online_layout(RANK_ONE_STATES - 1) is None
    n = 150
    rng = np.random.default_rng(2)
    counts = np.zeros((n + 1, n + 1))
    for i in range(n):
        counts[i, rng.choice(n, 5, replace=False)] = rng.integers(1, 30, 5)
        counts[i, n] = rng.integers(0, 2)
    ids = [f"s{i}" for i in range(n)]
    design = AugmentedSCG.from_counts(counts, situations=ids, failures=["f1"], alpha=0.1)
    build = runtime_estimator(design, RuntimeConfig(properties=PROPS))
    online = build(design.counts)
    assert design.storage == "dense" and online.storage == "csr+rank-one"
    x = rng.random((n + 1, 2))
    np.testing.assert_allclose(online.matrix @ x, design.matrix @ x, rtol=0, atol=1e-15)
    props = ['P<=0.2 [ F<=50 "f1" ]']
    np.testing.assert_allclose(
        check(online, props).values, check(design, props).values, rtol=0, atol=1e-13
    )
    moved = online.observe_many([("s1", "s2", 0.995), ("s7", "f1", 0.995)])
    assert moved.storage == "csr+rank-one" and isinstance(moved.matrix.sparse, sp.csr_array)
    for kwargs in ({"estimator": "mle"}, {"prior_support": "observed"}):  # no rank-one part
        other = AugmentedSCG.from_counts(counts, situations=ids, failures=["f1"], **kwargs)
        again = runtime_estimator(other, RuntimeConfig(properties=PROPS))(other.counts)
        assert again.storage == other.storage == "dense"
        assert np.array_equal(again.matrix, other.matrix)  # the certified bits
    monkeypatch.setenv("SAVE_ODD_KERNEL", "scipy")  # numba turned off: the rule's storage
    assert evidence.online_layout(RANK_ONE_STATES) is None
    monkeypatch.delenv("SAVE_ODD_KERNEL")
    monkeypatch.setattr(evidence, "load_numba", lambda: None)  # without numba: the rule's
    assert evidence.online_layout(RANK_ONE_STATES) is None
    assert runtime_estimator(design, RuntimeConfig(properties=PROPS))(design.counts).storage == (
        "dense"
    )


def test_estimator_and_alpha_go_together():
    with pytest.raises(ValueError, match="both estimator and alpha"):
        RuntimeConfig(estimator="mle")


def test_a_sunk_models_failures_still_appear_in_the_unsunk_check(tmp_path, risky):
    """s3 fails often; once it is blocked the checked model calls it safe (a sink), but the
    decision still names the violation of the model without sinks."""
    cfg = RuntimeConfig(properties=PROPS, max_sinks=2)
    loop = MapeLoop.open(tmp_path / "k.sqlite", model=risky, managed=RecordingSystem(), config=cfg)
    values = {"d": "low", "ttc_s": 20.0}  # s3
    first = loop.step(Observation(1, 0.0, 0, values=values))
    assert first.kind == "adapt" and "s3" in first.blocked
    again = loop.step(Observation(2, 1.0, 0, values=values))  # in s3 again, no failure
    assert again.violated == ()  # the sunk model: s3 is absorbing, never fails
    assert again.unsunk_violated == PROPS  # the model without sinks still fails from s3
    bare = Analyser(PROPS).analyse(loop.scg, "s3")
    assert bare.violated == PROPS
    assert loop.sinks.blocked_visits == 1
    loop.close()


def test_a_block_that_is_not_kept_is_lifted_and_never_blocked_again(tmp_path, risky):
    cfg = RuntimeConfig(properties=PROPS, max_sinks=2)
    loop = MapeLoop.open(tmp_path / "k.sqlite", model=risky, managed=RecordingSystem(), config=cfg)
    values = {"d": "low", "ttc_s": 20.0}
    loop.step(Observation(1, 0.0, 0, values=values))
    failed = loop.step(Observation(2, 1.0, 0, values=values, failure="f1"))
    assert failed.kind == "adapt" and "s3" not in failed.blocked
    assert failed.reason is not None and "block not kept: s3" in failed.reason
    assert loop.sinks.blocked_failures == 1 and loop.sinks.unkeepable == {"s3"}
    later = loop.run(
        [Observation(k, float(k), 1, values=values, failure="f1") for k in range(3, 20)]
    )
    assert all("s3" not in d.blocked for d in later)
    loop.close()


def test_a_precursor_label_lets_the_loop_adapt_before_a_failure(tmp_path, model):
    prop = 'P<0.05 [ F<=3 "precursor" ]'
    cfg = RuntimeConfig(properties=(prop,), precursor=("ttc=short",), max_sinks=1)
    loop = MapeLoop.open(tmp_path / "k.sqlite", model=model, managed=RecordingSystem(), config=cfg)
    short = loop.scg.label("ttc=short")
    assert short.any() and np.array_equal(loop.scg.label("precursor"), short)
    decisions = loop.run(
        [Observation(k, float(k), 0, values={"d": "none", "ttc_s": 20.0}) for k in range(1, 6)]
    )
    assert any(d.violated == (prop,) for d in decisions)
    assert not any(d.kind == "reject" for d in decisions)
    loop.close()


def test_an_unknown_precursor_is_one_line(tmp_path, model):
    from save_odd.errors import OptionError

    cfg = RuntimeConfig(properties=PROPS, precursor=("nope",))
    with pytest.raises(OptionError, match="precursor 'nope' is neither"):
        MapeLoop.open(tmp_path / "k.sqlite", model=model, managed=RecordingSystem(), config=cfg)
