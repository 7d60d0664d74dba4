from __future__ import annotations

import importlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.engine.check import normalise_properties
from save_odd.engine.robust import interval_matrices, robust_state_values
from save_odd.engine.storm import require_stormpy
from save_odd.engine.storm_interval import storm_interval_values
from save_odd.engine.testing import random_scg
from save_odd.errors import DependencyNotInstalled, SaveOddError
from save_odd.scg import AugmentedSCG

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
