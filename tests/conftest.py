"""Shared fixtures: the example files, the data in data/ and the authors' artefacts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from save_odd.scg import AugmentedSCG

# No hypothesis deadline or speed health check: a busy machine must not fail a correct test.
# Every @settings(...) in the suite inherits this profile for what it does not set itself.
settings.register_profile(
    "save-odd", deadline=None, suppress_health_check=[HealthCheck.too_slow], print_blob=True
)
settings.load_profile("save-odd")

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
DATA = ROOT / "data"
AIS_SAMPLE = DATA / "ais" / "noaa-marinecadastre-2022-01-03-sample.csv.gz"
PAPER = ROOT / "src" / "save_odd" / "data" / "paper"


@pytest.fixture
def maritime_odd_path() -> Path:
    return EXAMPLES / "maritime" / "odd.yaml"


@pytest.fixture
def paper_dir() -> Path:
    return PAPER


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
