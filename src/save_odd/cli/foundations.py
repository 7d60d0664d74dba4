"""CLI commands over ODDs and augmented SCGs: ``situations``, ``learn``, ``show``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, get_args

import typer
from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from save_odd.cli.app import app, choice, console, err_console, print_json
from save_odd.odd import ODD
from save_odd.scg import AugmentedSCG, count_transitions, load_any, read_traces
from save_odd.scg.estimators import EstimatorName, UnseenPolicy
from save_odd.scg.traces import CountMode

__all__ = ["learn", "show", "situations"]

THIN_ROW = 30
"""Rows resting on fewer observed transitions than this are flagged as thin."""


@app.command()
def situations(
    odd_file: Annotated[Path, typer.Argument(help="ODD specification (YAML).")],
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable output.")] = False,
) -> None:
    """List the Situation Coverage Grid of an ODD."""
    odd = ODD.from_yaml(odd_file)
    if json_out:
        print_json(
            {
                "odd": odd.name,
                "attributes": [{"name": a.name, "values": list(a.values)} for a in odd.attributes],
                "failures": list(odd.failures),
                "situations": [
                    {"id": s.id, "name": s.name, "values": s.as_dict()} for s in odd.situations
                ],
            }
        )
        return
    table = Table(title=f"{odd.name}: {len(odd.situations)} situations")
    table.add_column("id", style="bold")
    for a in odd.attributes:
        table.add_column(a.name)
    for s in odd.situations:
        table.add_row(s.id, *s.values)
    console.print(table)
    console.print(
        f"failures: {', '.join(f'{k} ({v})' if v else k for k, v in odd.spec.failures.items())}"
    )


@app.command()
def learn(
    odd_file: Annotated[Path, typer.Argument(help="ODD specification (YAML).")],
    traces: Annotated[Path, typer.Argument(help="Traces (CSV or Parquet).")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Where to write the SCG JSON.")],
    estimator: Annotated[str, typer.Option(help="mle or bayes.")] = "bayes",
    alpha: Annotated[float, typer.Option(help="Dirichlet concentration (bayes).")] = 1.0,
    count: Annotated[str, typer.Option(help="ticks (every row) or changes.")] = "ticks",
    unseen: Annotated[str, typer.Option(help="self-loop, uniform or error.")] = "self-loop",
    prior: Annotated[
        Path | None, typer.Option(help="Earlier SCG as an informative prior (bayes).")
    ] = None,
    prior_weight: Annotated[
        float | None, typer.Option("--prior-weight", help="Weight c of the prior SCG.")
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable summary.")] = False,
) -> None:
    """Learn an augmented SCG from traces."""
    est = choice(estimator, get_args(EstimatorName), "--estimator")
    mode = choice(count, get_args(CountMode), "--count")
    policy = choice(unseen, get_args(UnseenPolicy), "--unseen")
    odd = ODD.from_yaml(odd_file)
    with Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
        disable=json_out,
    ) as progress:
        task = progress.add_task(f"reading {traces}", total=None)
        table = read_traces(traces)
        progress.update(task, description=f"counting {len(table):,} rows")
        counted = count_transitions(odd, table, count=mode, source=str(traces))
        scg = AugmentedSCG.from_counts(
            counted.counts,
            situations=[s.id for s in odd.situations],
            failures=odd.failures,
            estimator=est,
            alpha=alpha,
            unseen=policy,
            prior=None if prior is None else load_any(prior),
            prior_weight=prior_weight,
            names=[s.name for s in odd.situations],
            odd=odd,
            out_of_odd_rows=counted.out_of_odd_rows,
        )
    scg.save(output)
    summary = {
        **scg.describe(),
        "output": str(output),
        "rows": counted.rows,
        "episodes": counted.episodes,
        "observed_transitions": int(counted.counts.sum()),
        "failures_observed": counted.failures,
        "out_of_odd_rows": counted.out_of_odd_rows,
    }
    if json_out:
        print_json(summary)
        return
    console.print(
        f"learned {scg.n_situations} situations + {len(scg.failures)} failures from "
        f"{counted.rows:,} rows in {counted.episodes:,} episodes "
        f"({summary['observed_transitions']:,} transitions, {counted.failures:,} failures, "
        f"{counted.out_of_odd_rows:,} rows out of the ODD) -> {output}"
    )
    if scg.unseen:
        console.print(
            f"[yellow]never left in the data[/] ({scg.estimator.unseen if scg.estimator else ''}): "
            f"{', '.join(scg.unseen)}"
        )


@app.command()
def show(
    scg_file: Annotated[Path, typer.Argument(help="SCG: our JSON or the authors' CSV.")],
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable output.")] = False,
    top: Annotated[int, typer.Option(help="Transitions shown per row.")] = 4,
) -> None:
    """Show an SCG: its states, main transitions, and rows resting on little data."""
    scg = load_any(scg_file)
    main = scg.main_transitions(top)  # row by row: a sparse model is never made dense
    totals = scg.row_totals()
    rows: list[dict[str, Any]] = []
    for i, s in enumerate(scg.situations):
        rows.append(
            {
                "id": s,
                "name": scg.names[i],
                "observed": float(totals[i]) if scg.counts is not None else None,
                "sink": s in scg.sinks,
                "unseen": s in scg.unseen,
                "top": [{"to": scg.states[j], "p": p} for j, p in main[i]],
            }
        )
    if json_out:
        print_json({**scg.describe(), "rows": rows})
        return
    d = scg.describe()
    console.print(
        f"[bold]{d['situations']} situations, failures {', '.join(scg.failures)}[/]; "
        f"{d['transitions']} transitions, {d['storage']} storage, estimator "
        f"{d['estimator'] or 'none (probabilities given)'}"
    )
    table = Table()
    for col in ("id", "name", "observed", "main transitions"):
        table.add_column(col)
    for r in rows:
        obs = "-" if r["observed"] is None else f"{r['observed']:,.0f}"
        if r["observed"] is not None and r["observed"] < THIN_ROW:
            obs = f"[yellow]{obs} (thin)[/]"
        trans = ", ".join(f"{t['to']} {t['p']:.3f}" for t in r["top"])
        flags = " [red](sink)[/]" if r["sink"] else ""
        table.add_row(r["id"] + flags, r["name"], obs, trans)
    console.print(table)
