"""Analysis commands: ``synthesise``, ``select`` and ``explain``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, get_args

import typer
from rich.table import Table
from rich.text import Text

from save_odd.cli.app import (
    choice,
    console,
    print_json,
    styled,
    table,
)
from save_odd.cli.common import (
    BoundsFileOpt,
    EngineOpt,
    JsonOpt,
    PropOpt,
    PropsFileOpt,
    gather_properties,
)
from save_odd.errors import OptionError, PropertyParseError

if TYPE_CHECKING:
    from save_odd.analysis.explain import Explanation

__all__ = [
    "explain_command",
    "print_explanation",
    "register",
    "select_command",
    "synthesise_command",
]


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
    from save_odd.analysis import synthesise
    from save_odd.engine.check import EngineName
    from save_odd.engine.degrees import Aggregation
    from save_odd.engine.method import CheckMethod
    from save_odd.io.atomic import atomic_outputs
    from save_odd.io.numbers import check_option
    from save_odd.scg import load_any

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
        rounds = (
            (
                str(k),
                ", ".join(it.sinks) or "-",
                str(it.violations),
                f"{it.worst:.6g}",
                it.chosen or "-",
            )
            for k, it in enumerate(result.iterations)
        )
        columns = ("round", "sinks so far", "violations", "worst criticality", "sunk next")
        title = f"synthesis on {scg_file.name} (max sinks {max_sinks})"
        console.print(table(title, columns, rows=rounds))
        verdict = styled("success", "green") if result.success else styled("failure", "red")
        extra = " (vacuous: every situation is a sink)" if result.vacuous else ""
        unchanged = "" if result.changed else " (nothing to change)"
        console.print(
            verdict, f"{extra}{unchanged}: sinks {', '.join(result.sinks) or 'none'}", sep=""
        )
    raise typer.Exit(0 if result.success else 1)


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
    from save_odd.analysis import select
    from save_odd.engine.check import EngineName
    from save_odd.engine.method import CheckMethod
    from save_odd.io.numbers import SEED
    from save_odd.scg import load_any

    SEED.check(seed, "--seed")
    props = gather_properties(prop, props_file, bounds_file)
    names = [p.name for p in scg_files]
    if len(set(names)) < len(names):  # same file name in different folders: use the paths
        names = [str(p) for p in scg_files]
    candidates = {n: load_any(p) for n, p in zip(names, scg_files, strict=True)}
    if any(current in scg.failures for scg in candidates.values()):
        raise OptionError(f"--current {current} is a failure state, not a situation")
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
        chosen = styled(" <- chosen", "bold green")
        rows = (
            (
                Text.assemble(c.name, chosen if c.name == result.choice else ""),
                "yes" if c.admissible else styled("no", "red"),
                str(c.violations),
                f"{c.escape:.6g}",
                f"{c.worst_criticality:.6g}",
            )
            for c in result.candidates
        )
        columns = ("candidate", "admissible", "violations", "escape", "worst criticality")
        title = f"candidates from {current}: {result.escape_property}"
        console.print(table(title, columns, rows=rows))
        if result.choice is None:
            console.print(styled("no candidate satisfies every property", "red"))
        elif len(result.tied) > 1:
            console.print(f"tie between {', '.join(result.tied)} broken with seed {seed}")
    raise typer.Exit(0 if result.choice is not None else 1)


def print_explanation(explanation: Explanation, transitions: int) -> None:
    """Print an explanation: value, most probable paths, most helpful transitions.

    Args:
        explanation: The explanation.
        transitions: How many transitions to list.
    """
    e = explanation
    console.print(f"{e.property} from {e.situation}: value {e.value:.6g}", highlight=False)
    table = Table(title=f"most probable paths (event probability {e.event:.6g})")
    table.add_column("#", justify="right")
    table.add_column("path")
    table.add_column("probability", justify="right")
    table.add_column("share", justify="right")
    for k, path in enumerate(e.paths, start=1):
        table.add_row(
            str(k), " -> ".join(path.states), f"{path.probability:.6g}", f"{path.share:.1%}"
        )
    console.print(table)
    if not e.paths_complete:
        console.print(
            f"path search stopped at its budget ({e.expansions} prefixes extended): "
            "more probable paths may exist than those listed"
        )
    helpful = e.helpful(transitions)
    if not helpful:
        console.print("no transition changes the value")
        return
    table = Table(title="transitions whose change would help most")
    table.add_column("transition")
    table.add_column("p", justify="right")
    table.add_column("d value / d p", justify="right")
    table.add_column("mass moved onto it", justify="right")
    table.add_column("helps")
    for t in helpful:
        table.add_row(
            f"{t.source} -> {t.target}",
            f"{t.probability:.6g}",
            f"{t.derivative:.6g}",
            f"{t.shift:+.6g}",
            t.change,
        )
    console.print(table)


def explain_command(
    scg_file: Annotated[Path, typer.Argument(help="SCG: our JSON or the authors' CSV.")],
    situation: Annotated[str, typer.Option("--situation", help="The situation to explain.")],
    prop: PropOpt = None,
    props_file: Annotated[
        Path | None, typer.Option("--props", help="Properties file (one property).")
    ] = None,
    bounds_file: BoundsFileOpt = None,
    paths: Annotated[int, typer.Option(help="Most probable paths listed.")] = 5,
    transitions: Annotated[int, typer.Option(help="Helpful transitions listed.")] = 10,
    json_out: JsonOpt = False,
) -> None:
    """Explain a situation's value: most probable paths to the target and sensitivities."""
    from save_odd.analysis.explain import explain
    from save_odd.io.numbers import check_option
    from save_odd.scg import load_any

    check_option(paths, "--paths", ge=1, integer=True)
    check_option(transitions, "--transitions", ge=0, integer=True)
    props = gather_properties(prop, props_file, bounds_file)
    if len(props) != 1:
        raise PropertyParseError(f"explain takes one property, got {len(props)}")
    scg = load_any(scg_file)
    explanation = explain(scg, props[0], situation, paths)
    if json_out:
        print_json(explanation.to_dict(transitions))
    else:
        print_explanation(explanation, transitions)


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("synthesise")(synthesise_command)
    app.command("select")(select_command)
    app.command("explain")(explain_command)
