"""Command ``report``: a self-contained HTML report of any run folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from save_odd.cli.app import (
    console,
)
from save_odd.errors import ExperimentError

__all__ = ["register", "report_command"]


def report_command(
    run_dir: Annotated[Path, typer.Argument(help="A run folder (experiment, design, deploy).")],
    output: Annotated[Path | None, typer.Option("-o", help="Where to write the HTML.")] = None,
) -> None:
    """Write a self-contained HTML report (figures embedded) for a run folder."""
    from save_odd.io.atomic import atomic_outputs
    from save_odd.report import build_report

    if not run_dir.is_dir():
        raise ExperimentError(f"{run_dir}: not a run folder")
    target = output or run_dir / "report.html"
    with atomic_outputs() as outputs:
        build_report(run_dir, output=outputs.file(target, parents=output is not None))
    console.print(f"report: {target}")


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("report")(report_command)
