"""CLI commands over SAVE's analysis: ``synthesise`` and ``select``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, get_args

import typer
from rich.table import Table
from rich.text import Text

from save_odd.analysis import select, synthesise
from save_odd.cli.app import app, choice, console, print_json, styled
from save_odd.cli.engine import gather_properties
from save_odd.engine import CheckMethod, EngineName
from save_odd.engine.degrees import Aggregation
from save_odd.errors import SaveOddError
from save_odd.io.atomic import atomic_outputs
from save_odd.io.numbers import SEED, check_option
from save_odd.scg import load_any

__all__ = ["select_command", "synthesise_command"]

PropOpt = Annotated[list[str] | None, typer.Option("-p", "--property", help="A PCTL property.")]
PropsFileOpt = Annotated[Path | None, typer.Option("--props", help="Properties file.")]
BoundsFileOpt = Annotated[
    Path | None, typer.Option("--bounds", help="Bounds file (<0.99 per line).")
]
EngineOpt = Annotated[str, typer.Option("--engine", help="native or storm.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Machine-readable output.")]


@app.command("synthesise")
def synthesise_command(
    scg_file: Annotated[Path, typer.Argument(help="SCG: our JSON or the authors' CSV.")],
    prop: PropOpt = None,
    props_file: PropsFileOpt = None,
    bounds_file: BoundsFileOpt = None,
    max_sinks: Annotated[int, typer.Option("--max-sinks", help="Most sinks (-1: no limit).")] = 4,
    current: Annotated[str | None, typer.Option(help="The current situation.")] = None,
    aggregation: Annotated[str, typer.Option(help="max, sum or normalised.")] = "max",
    engine: EngineOpt = "native",
    output: Annotated[Path | None, typer.Option("-o", help="Write the final SCG here.")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Sink the most critical situations until every property holds (exit 1 if not)."""
    check_option(max_sinks, "--max-sinks", ge=-1, integer=True)
    props = gather_properties(prop, props_file, bounds_file)
    with atomic_outputs() as outputs:
        model_to = None if output is None else outputs.file(output)
        scg = load_any(scg_file)
        result = synthesise(
            scg,
            props,
            max_sinks=None if max_sinks < 0 else max_sinks,
            current=current,
            aggregation=choice(aggregation, get_args(Aggregation), "--aggregation"),
            method=CheckMethod(engine=choice(engine, get_args(EngineName), "--engine")),
        )
        if model_to is not None:
            result.model.save(model_to)
    if json_out:
        print_json(result.to_dict())
    else:
        table = Table(title=f"synthesis on {scg_file.name} (max sinks {max_sinks})")
        for col in ("round", "sinks so far", "violations", "worst criticality", "sunk next"):
            table.add_column(col)
        for k, it in enumerate(result.iterations):
            table.add_row(
                str(k),
                ", ".join(it.sinks) or "-",
                str(it.violations),
                f"{it.worst:.6g}",
                it.chosen or "-",
            )
        console.print(table)
        verdict = styled("success", "green") if result.success else styled("failure", "red")
        extra = " (vacuous: every situation is a sink)" if result.vacuous else ""
        unchanged = "" if result.changed else " (nothing to change)"
        console.print(
            verdict, f"{extra}{unchanged}: sinks {', '.join(result.sinks) or 'none'}", sep=""
        )
    raise typer.Exit(0 if result.success else 1)


@app.command("select")
def select_command(
    scg_files: Annotated[list[Path], typer.Argument(help="One SCG per candidate controller.")],
    current: Annotated[str, typer.Option(help="The current situation.")],
    prop: PropOpt = None,
    props_file: PropsFileOpt = None,
    bounds_file: BoundsFileOpt = None,
    seed: Annotated[int, typer.Option(help="Seed of the random tie-break.")] = 0,
    engine: EngineOpt = "native",
    json_out: JsonOpt = False,
) -> None:
    """Choose the controller with no violation and least chance of leaving the ODD."""
    SEED.check(seed, "--seed")
    props = gather_properties(prop, props_file, bounds_file)
    names = [p.name for p in scg_files]
    if len(set(names)) < len(names):  # same file name in different folders: use the paths
        names = [str(p) for p in scg_files]
    candidates = {n: load_any(p) for n, p in zip(names, scg_files, strict=True)}
    if any(current in scg.failures for scg in candidates.values()):
        raise SaveOddError(f"--current {current} is a failure state, not a situation")
    result = select(
        candidates,
        props,
        current=current,
        seed=seed,
        method=CheckMethod(engine=choice(engine, get_args(EngineName), "--engine")),
    )
    if json_out:
        print_json(result.to_dict())
    else:
        table = Table(title=f"candidates from {current}: {result.escape_property}")
        for col in ("candidate", "admissible", "violations", "escape", "worst criticality"):
            table.add_column(col)
        for c in result.candidates:
            mark = styled(" <- chosen", "bold green") if c.name == result.choice else ""
            table.add_row(
                Text.assemble(c.name, mark),
                "yes" if c.admissible else styled("no", "red"),
                str(c.violations),
                f"{c.escape:.6g}",
                f"{c.worst_criticality:.6g}",
            )
        console.print(table)
        if result.choice is None:
            console.print(styled("no candidate satisfies every property", "red"))
        elif len(result.tied) > 1:
            console.print(f"tie between {', '.join(result.tied)} broken with seed {seed}")
    raise typer.Exit(0 if result.choice is not None else 1)
