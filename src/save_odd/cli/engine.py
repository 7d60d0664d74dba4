"""CLI commands over the model-checking engine: ``check`` and ``export``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated, get_args

import typer
from rich.table import Table

from save_odd.cli.app import app, choice, console, print_json
from save_odd.engine.check import CheckResult, EngineName, check
from save_odd.engine.degrees import Aggregation
from save_odd.engine.prism import export_prism
from save_odd.errors import PropertyParseError
from save_odd.io.text import read_text
from save_odd.pctl.ast import Property
from save_odd.pctl.parser import apply_bounds, parse_bounds, parse_properties, parse_property
from save_odd.scg import load_any

__all__ = ["check_command", "export_command", "gather_properties", "print_ranking"]


def gather_properties(
    texts: list[str] | None, props_file: Path | None, bounds_file: Path | None
) -> list[Property]:
    """Properties from ``-p`` options and/or a file, with a bounds file applied in order.

    Args:
        texts: Properties given on the command line.
        props_file: A properties file (one per line, ``//`` comments).
        bounds_file: A bounds file (one ``<0.99`` per line).

    Returns:
        The parsed properties.

    Raises:
        PropertyParseError: None given, one does not parse, or the bounds do not match.
    """
    props = [parse_property(t) for t in texts or []]
    if props_file is not None:
        props += parse_properties(
            read_text(props_file, what="properties file", error=PropertyParseError)
        )
    if not props:
        raise PropertyParseError("no properties: give -p PROP or a properties file")
    if bounds_file is not None:
        bounds = read_text(bounds_file, what="bounds file", error=PropertyParseError)
        props = apply_bounds(props, parse_bounds(bounds))
    return props


def print_ranking(
    result: CheckResult,
    top: int,
    *,
    satisfied: str,
    extra: Callable[[int], str] | None = None,
) -> None:
    """The ranked critical situations (``extra(i)`` appends to situation ``i``'s line)."""
    ranking = result.ranking()
    if not ranking:
        console.print(f"[green]{satisfied}[/]")
        return
    console.print(f"critical situations ({len(ranking)}), most critical first:")
    index = {s: i for i, s in enumerate(result.situations)}
    for rank, sid in enumerate(ranking[:top], start=1):
        i = index[sid]
        more = "" if extra is None else f", {extra(i)}"
        console.print(
            f"  {rank}. {sid} ({result.names[i]}): {result.criticality[i]:.6g}{more}",
            highlight=False,
        )
    if len(ranking) > top:
        console.print(f"  ... {len(ranking) - top} more (use --top or --json)")


def _print_result(result: CheckResult, scg_file: Path, top: int) -> None:
    table = Table(title=f"{scg_file.name}: {len(result.situations)} situations ({result.engine})")
    table.add_column("situation")
    table.add_column("name")
    for j, _ in enumerate(result.properties):
        table.add_column(f"p{j + 1}", justify="right")
    table.add_column("criticality", justify="right")
    for i, sid in enumerate(result.situations):
        cells = [
            f"[red]{v:.6g}*[/]" if bad else f"{v:.6g}"
            for v, bad in zip(result.values[i], result.violated[i], strict=True)
        ]
        table.add_row(sid, result.names[i], *cells, f"{result.criticality[i]:.6g}")
    console.print(table)
    for j, prop in enumerate(result.properties):
        count = int(result.violated[:, j].sum())
        console.print(f"p{j + 1}: {prop}  violated in {count} situation(s)", highlight=False)
    print_ranking(result, top, satisfied="all properties hold in every situation")


@app.command("check")
def check_command(
    scg_file: Annotated[Path, typer.Argument(help="SCG: our JSON or the authors' CSV.")],
    prop: Annotated[
        list[str] | None, typer.Option("-p", "--property", help="A PCTL property (repeatable).")
    ] = None,
    props_file: Annotated[
        Path | None, typer.Option("--props", help="Properties file, one per line.")
    ] = None,
    bounds_file: Annotated[
        Path | None, typer.Option("--bounds", help="Bounds file, one '<0.99' per line.")
    ] = None,
    engine: Annotated[str, typer.Option(help="native or storm.")] = "native",
    aggregation: Annotated[str, typer.Option(help="max, sum or normalised.")] = "max",
    top: Annotated[int, typer.Option(help="Critical situations listed.")] = 20,
    robust: Annotated[
        bool, typer.Option("--robust", help="Worst case over the data's intervals.")
    ] = False,
    confidence: Annotated[float, typer.Option(help="Confidence of --robust.")] = 0.95,
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable output.")] = False,
) -> None:
    """Check properties for every situation; exit 1 if any is violated."""
    engine_name: EngineName = choice(engine, get_args(EngineName), "--engine")
    how: Aggregation = choice(aggregation, get_args(Aggregation), "--aggregation")
    props = gather_properties(prop, props_file, bounds_file)
    scg = load_any(scg_file)
    if robust:
        from save_odd.cli.robust import robust_check_output  # cli.robust imports this module

        violated = robust_check_output(
            scg,
            props,
            scg_file,
            confidence=confidence,
            aggregation=how,
            top=top,
            json_out=json_out,
        )
        raise typer.Exit(code=1 if violated else 0)
    result = check(scg, props, engine=engine_name, aggregation=how)
    if json_out:
        print_json(result.to_dict())
    else:
        _print_result(result, scg_file, top)
    if result.any_violated:
        raise typer.Exit(code=1)


@app.command("export")
def export_command(
    scg_file: Annotated[Path, typer.Argument(help="SCG: our JSON or the authors' CSV.")],
    prism: Annotated[
        Path | None, typer.Option("--prism", help="Write the PRISM model here.")
    ] = None,
    props_out: Annotated[
        Path | None, typer.Option("--props", help="Write the properties here.")
    ] = None,
    prop: Annotated[
        list[str] | None, typer.Option("-p", "--property", help="A PCTL property (repeatable).")
    ] = None,
    props_file: Annotated[
        Path | None, typer.Option("--properties", help="Properties to export, one per line.")
    ] = None,
    bounds_file: Annotated[
        Path | None, typer.Option("--bounds", help="Bounds file, one '<0.99' per line.")
    ] = None,
    initial: Annotated[
        str | None, typer.Option(help="Initial situation id (default: the first).")
    ] = None,
) -> None:
    """Export the SCG as a plain PRISM DTMC (one step per transition) and its properties."""
    if prism is None and props_out is None:
        raise PropertyParseError("nothing to export: give --prism FILE and/or --props FILE")
    props = (
        gather_properties(prop, props_file, bounds_file)
        if props_out is not None or prop or props_file
        else []
    )
    scg = load_any(scg_file)
    export_prism(scg, prism, props, props_out, initial=initial)
    written = [str(p) for p in (prism, props_out) if p is not None]
    console.print(f"wrote {' and '.join(written)}", highlight=False)
