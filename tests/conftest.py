"""Shared fixtures: the example files, the data in data/ and the authors' artefacts."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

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
