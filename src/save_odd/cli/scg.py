"""Commands over ODDs and augmented SCGs: ``situations``, ``learn``, ``show``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, get_args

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
from save_odd.cli.common import JsonOpt, JsonSummaryOpt, progress_bar

__all__ = ["THIN_ROW", "learn", "register", "show", "situations"]


THIN_ROW = 30
"""Rows resting on fewer observed transitions than this are flagged as thin."""


def situations(
    odd_file: Annotated[Path, typer.Argument(help="ODD specification (YAML).")],
    json_out: JsonOpt = False,
) -> None:
    """List the Situation Coverage Grid of an ODD."""
    from save_odd.odd import ODD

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


_PriorSupportOpt = Annotated[
    str,
    typer.Option(
        "--prior-support",
        help="Where alpha goes (bayes): all states, the ODD's possible successors, or the "
        "observed ones (failures always).",
    ),
]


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
    prior_support: _PriorSupportOpt = "all",
    json_out: JsonSummaryOpt = False,
) -> None:
    """Learn an augmented SCG from traces."""
    from save_odd.io.atomic import atomic_outputs
    from save_odd.io.numbers import check_option
    from save_odd.odd import ODD
    from save_odd.scg import AugmentedSCG, count_transitions, load_any
    from save_odd.scg.estimators import EstimatorName, PriorSupport, UnseenPolicy
    from save_odd.scg.storage import CountMode

    est = choice(estimator, get_args(EstimatorName), "--estimator")
    mode = choice(count, get_args(CountMode), "--count")
    policy = choice(unseen, get_args(UnseenPolicy), "--unseen")
    support = choice(prior_support, get_args(PriorSupport), "--prior-support")
    check_option(alpha, "--alpha", gt=0)
    if prior_weight is not None:
        check_option(prior_weight, "--prior-weight", gt=0)
    odd = ODD.from_yaml(odd_file)
    with (
        atomic_outputs() as outputs,
        progress_bar(json_out) as progress,
    ):
        scg_to = outputs.file(output)
        task = progress.add_task(f"counting the transitions in {traces}", total=None)
        counted = count_transitions(odd, traces, count=mode, source=str(traces))  # streamed
        progress.update(task, description=f"estimating from {counted.rows:,} rows")
        scg = AugmentedSCG.from_counts(
            counted.counts,
            situations=odd.situation_ids(),
            failures=odd.failures,
            estimator=est,
            alpha=alpha,
            unseen=policy,
            prior=None if prior is None else load_any(prior),
            prior_weight=prior_weight,
            names=odd.situation_names(),
            odd=odd,
            out_of_odd_rows=counted.out_of_odd_rows,
            prior_support=support,
        )
        scg.save(scg_to)
    _print_learned(scg, counted, output, json_out)


def _print_learned(scg: Any, counted: Any, output: Path, json_out: bool) -> None:
    """The summary of ``learn``: JSON, or what was learned, unseen and prior-dominated rows."""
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
            styled("never left in the data", "yellow"),
            f" ({scg.estimator.unseen if scg.estimator else ''}): {', '.join(scg.unseen)}",
            sep="",
        )
    from save_odd.scg.dominance import prior_dominated_warning

    warning = prior_dominated_warning(scg)
    if warning:
        console.print(warning, markup=False, highlight=False, soft_wrap=True)


def show(
    scg_file: Annotated[Path, typer.Argument(help="SCG: our JSON or the authors' CSV.")],
    json_out: JsonOpt = False,
    top: Annotated[int, typer.Option(help="Transitions shown per row.")] = 4,
) -> None:
    """Show an SCG: its states, main transitions, and rows resting on little data."""
    from save_odd.io.numbers import check_option
    from save_odd.scg import load_any

    check_option(top, "--top", ge=0, integer=True)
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
        styled(f"{d['situations']} situations, failures {', '.join(scg.failures)}", "bold"),
        f"; {d['transitions']} transitions, {d['storage']} storage, estimator "
        f"{d['estimator'] or 'none (probabilities given)'}",
        sep="",
    )
    from save_odd.scg.dominance import prior_dominated_warning

    warning = prior_dominated_warning(scg)
    if warning:
        console.print(warning, markup=False, highlight=False, soft_wrap=True)
    tab = table(None, ("id", "name", "observed", "main transitions"))
    for r in rows:
        obs: str | Text = "-" if r["observed"] is None else f"{r['observed']:,.0f}"
        if r["observed"] is not None and r["observed"] < THIN_ROW:
            obs = styled(f"{obs} (thin)", "yellow")
        trans = ", ".join(f"{t['to']} {t['p']:.3f}" for t in r["top"])
        flags = styled(" (sink)", "red") if r["sink"] else ""
        tab.add_row(Text.assemble(r["id"], flags), r["name"], obs, trans)
    console.print(tab)


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("situations")(situations)
    app.command("learn")(learn)
    app.command("show")(show)
