"""The ``save-odd`` command line: each module's ``register`` adds its commands, in help order.

=================  ============================================================
module             commands
=================  ============================================================
``cli.scg``        ``situations``, ``learn``, ``show``
``cli.check``      ``check`` (point and ``--robust``), ``export``
``cli.analysis``   ``synthesise``, ``select``, ``explain``
``cli.formats``    ``odd export`` (OpenODD), ``import`` (UMB/DRN), ``assure``
``cli.domain``     ``simulate``, ``design``, ``deploy`` (any domain)
``cli.ais``        ``ais``, ``ais-report``, ``calibrate``
``cli.monitor``    ``monitor`` (live AIS into the loop), ``ais-replay``
``cli.serve``      ``serve`` (the MAPE-K loop over HTTP)
``cli.experiments`` ``experiment rq1|rq2|rq3``, ``reproduce-authors``, ``demo``
``cli.trial``      ``trial`` (Imazu / DNV encounter sets)
``cli.report``     ``report``
=================  ============================================================

Command modules import the library inside their commands, so ``save-odd --help`` loads no
numpy, scipy or pandas.
"""

from __future__ import annotations

import sys

from save_odd.cli import (
    ais,
    analysis,
    check,
    domain,
    experiments,
    formats,
    monitor,
    report,
    scg,
    serve,
    trial,
)
from save_odd.cli.app import app, run_app

__all__ = ["app", "main"]

for _commands in (
    scg,
    check,
    analysis,
    formats,
    domain,
    ais,
    monitor,
    serve,
    experiments,
    trial,
    report,
):
    _commands.register(app)


def main() -> None:
    """Console-script entry point."""
    sys.exit(run_app(sys.argv[1:]))
