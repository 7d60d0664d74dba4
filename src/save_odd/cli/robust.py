"""CLI for robust checking and explanations: ``explain`` and the output of ``check --robust``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table
from rich.text import Text

from save_odd.analysis.data_needed import DataNeeded, data_needed
from save_odd.analysis.explain import Explanation, explain
from save_odd.cli.app import app, console, print_json, styled
from save_odd.cli.engine import gather_properties, print_ranking
from save_odd.engine.degrees import Aggregation
from save_odd.engine.robust import RobustResult, robust_check
from save_odd.errors import PropertyParseError
from save_odd.io.numbers import check_option
from save_odd.pctl.ast import Property
from save_odd.scg import AugmentedSCG, load_any

__all__ = ["explain_command", "print_explanation", "print_robust", "robust_check_output"]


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


@app.command("explain")
def explain_command(
    scg_file: Annotated[Path, typer.Argument(help="SCG: our JSON or the authors' CSV.")],
    situation: Annotated[str, typer.Option("--situation", help="The situation to explain.")],
    prop: Annotated[
        list[str] | None, typer.Option("-p", "--property", help="The PCTL property.")
    ] = None,
    props_file: Annotated[
        Path | None, typer.Option("--props", help="Properties file (one property).")
    ] = None,
    bounds_file: Annotated[
        Path | None, typer.Option("--bounds", help="Bounds file, one '<0.99' per line.")
    ] = None,
    paths: Annotated[int, typer.Option(help="Most probable paths listed.")] = 5,
    transitions: Annotated[int, typer.Option(help="Helpful transitions listed.")] = 10,
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable output.")] = False,
) -> None:
    """Explain a situation's value: most probable paths to the target and sensitivities."""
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
