"""Where the authors' published artefacts are found (``../shared/data/paper`` by default)."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["default_paper_dir"]

_ENV = "SAVE_ODD_PAPER_DIR"


def default_paper_dir() -> Path:
    """The authors' artefacts folder.

    ``$SAVE_ODD_PAPER_DIR`` if set, else the first existing ``../shared/data/paper`` seen from
    the working directory or the repository (else the working-directory one, to name in errors).
    """
    if os.environ.get(_ENV):
        return Path(os.environ[_ENV])
    here = Path.cwd().resolve()
    repo = Path(__file__).resolve().parents[3]
    candidates = [
        here.parent / "shared/data/paper",
        repo.parent / "shared/data/paper",
        here / "shared/data/paper",
    ]
    for c in candidates:
        if c.is_dir():
            return c
    return candidates[0]
