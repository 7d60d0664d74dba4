"""Fixtures of the runtime tests: a four-situation ODD and its safe design-time SCG."""

from __future__ import annotations

import numpy as np
import pytest

from save_odd.odd import ODD
from save_odd.runtime import RuntimeConfig
from save_odd.scg import AugmentedSCG

ODD_SPEC = {
    "name": "toy",
    "attributes": [
        {"name": "d", "values": ["none", "low"]},
        {"name": "ttc", "values": ["short", "long"], "bins": {"observe": "ttc_s", "edges": [100]}},
    ],
    "failures": {"f1": "crash"},
    "out_of_odd": {"ttc_s": [0, 1e9]},
}
PROPS = ('P<0.5 [ F<10 "f1" ]',)


@pytest.fixture
def odd() -> ODD:
    return ODD.from_dict(ODD_SPEC)


def base_counts(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    c = np.zeros((5, 5))
    c[:4, :4] = rng.integers(5, 20, size=(4, 4))
    c[:4, :4] += np.eye(4) * 200
    return c


@pytest.fixture
def model(odd: ODD) -> AugmentedSCG:
    ids = [s.id for s in odd.situations]
    return AugmentedSCG.from_counts(
        base_counts(), situations=ids, failures=["f1"], estimator="bayes", alpha=0.1, odd=odd
    )


@pytest.fixture
def other(odd: ODD) -> AugmentedSCG:
    ids = [s.id for s in odd.situations]
    return AugmentedSCG.from_counts(
        base_counts(1), situations=ids, failures=["f1"], estimator="bayes", alpha=0.1, odd=odd
    )


@pytest.fixture
def config() -> RuntimeConfig:
    return RuntimeConfig(properties=PROPS, forgetting=0.9, max_sinks=2, snapshot_every=7)


def risky_counts(seed: int = 0) -> np.ndarray:
    """``base_counts`` where d=low,ttc=short (s3) fails often: P<0.5 [ F<10 "f1" ] is violated."""
    c = base_counts(seed)
    c[2, 4] = 100.0
    return c


@pytest.fixture
def risky(odd: ODD) -> AugmentedSCG:
    ids = [s.id for s in odd.situations]
    return AugmentedSCG.from_counts(
        risky_counts(), situations=ids, failures=["f1"], estimator="bayes", alpha=0.1, odd=odd
    )
