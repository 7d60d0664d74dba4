"""Fixtures for the engine tests."""

from __future__ import annotations

import numpy as np
import pytest

from save_odd.scg import AugmentedSCG


@pytest.fixture
def small_scg() -> AugmentedSCG:
    """s1 -> s2 -> f1 chain with a branch to f2; s3 unreachable; hand-checkable numbers."""
    P = [
        [0.5, 0.4, 0.0, 0.1, 0.0],
        [0.0, 0.5, 0.0, 0.3, 0.2],
        [0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0],
    ]
    return AugmentedSCG.from_matrix(
        np.array(P),
        states=["s1", "s2", "s3", "f1", "f2"],
        failures=["f1", "f2"],
        labels={"ttc=short": ["s2"], "out_of_odd": ["s3"]},
    )
