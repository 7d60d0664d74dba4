"""The ``save-odd`` command line: one module per area registers its commands on ``app``."""

from __future__ import annotations

import sys

# Importing a command module registers its commands on ``app``.
from save_odd.cli import ais as _ais  # noqa: F401
from save_odd.cli import analysis as _analysis  # noqa: F401
from save_odd.cli import demo as _demo  # noqa: F401
from save_odd.cli import deploy as _deploy  # noqa: F401
from save_odd.cli import engine as _engine  # noqa: F401
from save_odd.cli import experiments as _experiments  # noqa: F401
from save_odd.cli import foundations as _foundations  # noqa: F401
from save_odd.cli import maritime as _maritime  # noqa: F401
from save_odd.cli import monitor as _monitor
from save_odd.cli import robust as _robust  # noqa: F401
from save_odd.cli.app import app, run_app

_monitor.register(app)

__all__ = ["app", "main"]


def main() -> None:
    """Console-script entry point."""
    sys.exit(run_app(sys.argv[1:]))
