"""Where the authors' published artefacts are found (shipped with the package)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["PAPER_DIR_ENV", "bundled_paper_dir", "default_paper_dir"]

PAPER_DIR_ENV = "SAVE_ODD_PAPER_DIR"
"""Environment variable that points the experiments at another copy of the artefacts."""


def bundled_paper_dir() -> Path:
    """The copy of the authors' artefacts inside the installed package (``save_odd/data/paper``)."""
    return Path(__file__).resolve().parents[1] / "data" / "paper"


def default_paper_dir() -> Path:
    """The authors' artefacts folder: ``$SAVE_ODD_PAPER_DIR`` if set, else the bundled copy."""
    override = os.environ.get(PAPER_DIR_ENV)
    return Path(override) if override else bundled_paper_dir()
