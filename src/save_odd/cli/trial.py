"""Command ``trial``: standard encounter sets (Imazu, DNV) with the MASS in own ship's slot."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from save_odd.cli.app import console, fail, print_json
from save_odd.cli.common import JsonOpt

__all__ = ["register", "trial_command"]


def trial_command(
    files: Annotated[
        list[Path],
        typer.Argument(
            help="Encounter files (colav-simulator YAML or DNV traffic-situation JSON, told by "
            "content); a folder means every such file in it."
        ),
    ],
    design: Annotated[
        str | None,
        typer.Option("--design", help="MASS design WA,WB,WG (,crash); default: 1,1,1."),
    ] = None,
    designs: Annotated[
        Path | None, typer.Option("--designs", help="A `save-odd design` folder: every design.")
    ] = None,
    scenario: Annotated[
        Path | None,
        typer.Option(
            "--scenario",
            help="Maritime scenario whose MASS and thresholds to use (default: the defaults).",
        ),
    ] = None,
    odd: Annotated[
        Path | None,
        typer.Option(
            "--odd",
            help="ODD whose failures each case reports (list `colregs` there to count a "
            "COLREGs breach by the MASS as a failure); default: f1, f2.",
        ),
    ] = None,
    json_out: JsonOpt = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Folder for situation_output JSON, track PNGs and the table."),
    ] = None,
) -> None:
    """Run encounter files with the MASS as own ship and tabulate the results.

    Per design and case: separation, CPA, failures, time to goal and COLREGs breaches.
    """
    from save_odd.experiments.trial import (
        designs_from_folder,
        run_trial,
        trial_json,
        trial_table,
        write_trial_outputs,
    )
    from save_odd.io.atomic import atomic_outputs
    from save_odd.maritime.controller import parse_controller
    from save_odd.maritime.encounters import encounter_files
    from save_odd.maritime.scenario import read_scenario

    if design is not None and designs is not None:
        fail("--design and --designs: give one of them")
    chosen = designs_from_folder(designs) if designs is not None else [
        parse_controller(design or "1,1,1")
    ]  # fmt: skip
    sc = read_scenario(scenario) if scenario is not None else None
    kinds: tuple[str, ...] = ("f1", "f2")
    if odd is not None:
        from save_odd.odd import ODD

        kinds = ODD.from_yaml(odd).failures
    cases = encounter_files(files)
    rows = run_trial(
        cases,
        chosen,
        mass=None if sc is None else sc.mass,
        thresholds=None if sc is None else sc.thresholds,
        failure_kinds=kinds,
    )
    if out is not None:
        with atomic_outputs() as outputs:
            write_trial_outputs(rows, outputs.folder(out))
    if json_out:
        print_json(trial_json(rows))
    else:
        console.print(trial_table(rows), end="", soft_wrap=True)
        if out is not None:
            console.print(f"outputs: {out}")


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("trial")(trial_command)
