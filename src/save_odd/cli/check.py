"""Model-checking commands: ``check`` (point and robust) and ``export``."""

from __future__ import annotations

import math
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
)
from save_odd.cli.common import (
    BoundsFileOpt,
    JsonOpt,
    PropOpt,
    PropsFileOpt,
    gather_properties,
    print_ranking,
)
from save_odd.errors import PropertyParseError

if TYPE_CHECKING:
    from save_odd.analysis.data_needed import DataNeeded
    from save_odd.engine.check import CheckResult
    from save_odd.engine.degrees import Aggregation
    from save_odd.engine.robust import RobustResult
    from save_odd.pctl.ast import Property
    from save_odd.scg import AugmentedSCG

__all__ = ["check_command", "export_command", "print_robust", "register", "robust_check_output"]


def _print_result(result: CheckResult, scg_file: Path, top: int) -> None:
    table = Table(title=f"{scg_file.name}: {len(result.situations)} situations ({result.engine})")
    table.add_column("situation")
    table.add_column("name")
    for j, _ in enumerate(result.properties):
        table.add_column(f"p{j + 1}", justify="right")
    table.add_column("criticality", justify="right")
    for i, sid in enumerate(result.situations):
        cells = [
            styled(f"{v:.6g}*", "red") if bad else f"{v:.6g}"
            for v, bad in zip(result.values[i], result.violated[i], strict=True)
        ]
        table.add_row(sid, result.names[i], *cells, f"{result.criticality[i]:.6g}")
    console.print(table)
    for j, prop in enumerate(result.properties):
        count = int(result.violated[:, j].sum())
        console.print(f"p{j + 1}: {prop}  violated in {count} situation(s)", highlight=False)
    print_ranking(result, top, satisfied="all properties hold in every situation")


def check_command(
    scg_file: Annotated[Path, typer.Argument(help="SCG: our JSON or the authors' CSV.")],
    prop: PropOpt = None,
    props_file: PropsFileOpt = None,
    bounds_file: BoundsFileOpt = None,
    engine: Annotated[str, typer.Option(help="native or storm (--robust: native).")] = "native",
    aggregation: Annotated[str, typer.Option(help="max, sum or normalised.")] = "max",
    top: Annotated[int, typer.Option(help="Critical situations listed.")] = 20,
    robust: Annotated[
        bool, typer.Option("--robust", help="Worst case over the data's intervals.")
    ] = False,
    confidence: Annotated[float, typer.Option(help="Confidence of --robust.")] = 0.95,
    json_out: JsonOpt = False,
) -> None:
    """Check properties for every situation; exit 1 if any is violated."""
    from save_odd.engine.check import EngineName, check
    from save_odd.engine.degrees import Aggregation
    from save_odd.engine.method import CheckMethod
    from save_odd.io.numbers import check_option
    from save_odd.scg import load_any

    engine_name: EngineName = choice(engine, get_args(EngineName), "--engine")
    how: Aggregation = choice(aggregation, get_args(Aggregation), "--aggregation")
    check_option(top, "--top", ge=0, integer=True)
    method = CheckMethod(engine=engine_name, robust=robust, confidence=confidence)
    props = gather_properties(prop, props_file, bounds_file)
    scg = load_any(scg_file)
    if method.robust:
        violated = robust_check_output(
            scg,
            props,
            scg_file,
            confidence=method.confidence,
            aggregation=how,
            top=top,
            json_out=json_out,
        )
        raise typer.Exit(code=1 if violated else 0)
    result = check(scg, props, engine=method.engine, aggregation=how)
    if json_out:
        print_json(result.to_dict())
    else:
        _print_result(result, scg_file, top)
    if result.any_violated:
        raise typer.Exit(code=1)


def export_command(
    scg_file: Annotated[Path, typer.Argument(help="SCG: our JSON or the authors' CSV.")],
    prism: Annotated[
        Path | None, typer.Option("--prism", help="Write the PRISM model here.")
    ] = None,
    props_out: Annotated[
        Path | None, typer.Option("--props", help="Write the properties here.")
    ] = None,
    prop: PropOpt = None,
    props_file: Annotated[
        Path | None, typer.Option("--properties", help="Properties to export, one per line.")
    ] = None,
    bounds_file: BoundsFileOpt = None,
    initial: Annotated[
        str | None,
        typer.Option(help="One initial situation id for PRISM (default: every situation)."),
    ] = None,
    umb: Annotated[
        Path | None, typer.Option("--umb", help="Write the model as UMB (Storm reads it).")
    ] = None,
    drn: Annotated[
        Path | None, typer.Option("--drn", help="Write the model as Storm's DRN.")
    ] = None,
    confidence: Annotated[
        float | None,
        typer.Option(help="With --umb: write the robust model, intervals at this confidence."),
    ] = None,
    storm: Annotated[
        bool,
        typer.Option(
            "--storm", help="Properties in Storm's dialect (filter values), not PRISM's (printall)."
        ),
    ] = False,
) -> None:
    """Export the SCG for PRISM (model, properties) or Storm (UMB, DRN): every situation initial."""
    from save_odd.engine.prism import export_prism
    from save_odd.io.atomic import atomic_outputs
    from save_odd.scg import load_any

    if prism is None and props_out is None and umb is None and drn is None:
        raise PropertyParseError(
            "nothing to export: give --prism FILE, --props FILE, --umb FILE or --drn FILE"
        )
    if umb is not None or drn is not None:
        from save_odd.cli.formats import export_models

        if prism is not None or props_out is not None:
            raise PropertyParseError("give --umb/--drn or --prism/--props, not both")
        export_models(scg_file, umb, drn, confidence)
        return
    props = (
        gather_properties(prop, props_file, bounds_file)
        if props_out is not None or prop or props_file
        else []
    )
    with atomic_outputs() as outputs:
        prism_to = None if prism is None else outputs.file(prism)
        props_to = None if props_out is None else outputs.file(props_out)
        scg = load_any(scg_file)
        every = None if initial is not None else ("storm" if storm else "prism")
        export_prism(scg, prism_to, props, props_to, initial=initial, every=every)
    written = [str(p) for p in (prism, props_out) if p is not None]
    console.print(f"wrote {' and '.join(written)}", highlight=False)


def _needed(value: float) -> str:
    if value == 0:
        return "-"
    return "never" if math.isinf(value) else f"{value:.0f}"


def print_robust(result: RobustResult, needed: DataNeeded, title: str, top: int) -> None:
    """Print a robust check: per situation and property ``worst [lower, upper]``.

    Args:
        result: The robust check.
        needed: Its data-needed table.
        title: The table's title.
        top: How many critical situations to list.
    """
    table = Table(title=title)
    table.add_column("situation")
    table.add_column("name")
    for j, _ in enumerate(result.properties):
        table.add_column(f"p{j + 1} value [lower, upper]", justify="right")
    table.add_column("criticality", justify="right")
    table.add_column("data needed", justify="right")
    undecided = result.undecided
    for i, sid in enumerate(result.situations):
        cells: list[str | Text] = []
        for j in range(len(result.properties)):
            v = result.values[i, j]
            mark = "?" if undecided[i, j] else "*"
            text = f"{v:.4g}{mark}" if result.violated[i, j] else f"{v:.4g}"
            span = f"[{result.lower[i, j]:.4g}, {result.upper[i, j]:.4g}]"
            cells.append(
                Text.assemble(styled(text, "red"), f" {span}")
                if result.violated[i, j]
                else f"{text} {span}"
            )
        table.add_row(
            sid,
            result.names[i],
            *cells,
            f"{result.criticality[i]:.6g}",
            _needed(float(needed.per_situation()[i])),
        )
    console.print(table)
    confidence = "explicit bounds" if result.confidence is None else f"{result.confidence:g}"
    console.print(
        f"worst case over the intervals ({confidence}, simultaneous: {result.simultaneous}); "
        "* violated, ? undecided (the best case holds)",
        highlight=False,
    )
    for j, prop in enumerate(result.properties):
        bad, open_ = int(result.violated[:, j].sum()), int(undecided[:, j].sum())
        console.print(
            f"p{j + 1}: {prop}  violated in {bad} situation(s), {open_} undecided",
            highlight=False,
        )
    per_situation = needed.per_situation()
    print_ranking(
        result,
        top,
        satisfied="the worst case satisfies every property in every situation",
        extra=lambda i: f"data needed {_needed(float(per_situation[i]))}",
    )


def robust_check_output(
    scg: AugmentedSCG,
    props: list[Property],
    scg_file: Path,
    *,
    confidence: float = 0.95,
    aggregation: Aggregation = "max",
    top: int = 20,
    json_out: bool = False,
) -> bool:
    """Run ``check --robust``: robust check, data needed, printed or as JSON.

    Args:
        scg: The model.
        props: The properties.
        scg_file: The model's file (for the title).
        confidence: 1 - delta of the intervals.
        aggregation: How criticality aggregates degrees.
        top: Critical situations listed.
        json_out: Print JSON instead of the table.

    Returns:
        Whether some worst case violates some property.
    """
    from save_odd.analysis.data_needed import data_needed
    from save_odd.engine.robust import robust_check

    result = robust_check(scg, props, confidence, aggregation=aggregation)
    needed = data_needed(scg, props, confidence, result=result)
    if json_out:
        data = result.to_dict()
        per_situation = needed.per_situation()
        for i, row in enumerate(data["situations"]):
            row["data_needed"] = [None if math.isinf(a) else float(a) for a in needed.additional[i]]
            total = float(per_situation[i])
            row["data_needed_total"] = None if math.isinf(total) else total
        print_json(data)
    else:
        title = f"{scg_file.name}: {len(result.situations)} situations (robust)"
        print_robust(result, needed, title, top)
    return result.any_violated


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("check")(check_command)
    app.command("export")(export_command)
