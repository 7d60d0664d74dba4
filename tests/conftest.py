"""Shared fixtures: the repository's example files and the authors' published artefacts."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SHARED = ROOT.parent / "shared" / "data"
PAPER = SHARED / "paper"


@pytest.fixture
def maritime_odd_path() -> Path:
    return EXAMPLES / "maritime" / "odd.yaml"


@pytest.fixture
def paper_dir() -> Path:
    if not PAPER.is_dir():
        pytest.skip(f"the authors' artefacts are not at {PAPER} (../shared is absent)")
    return PAPER
