"""The ``save-odd`` command line: one module per area registers its commands on ``app``."""

from __future__ import annotations

import sys

from save_odd.cli import foundations as _foundations  # noqa: F401  (registers commands)
from save_odd.cli.app import app, run_app

__all__ = ["app", "main"]


def main() -> None:
    """Console-script entry point."""
    sys.exit(run_app(sys.argv[1:]))
