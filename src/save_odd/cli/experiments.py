"""CLI commands for the paper's evaluation: ``experiment``, ``reproduce-authors``, ``report``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.progress import (
    BarColumn,
    Progress,
    TaskProgressColumn,
    TextColumn,
    TimeRemainingColumn,
)
from rich.table import Table
from rich.text import Text

from save_odd.cli.app import app, choice, console, err_console, no_progress, print_json, styled
from save_odd.errors import SaveOddError
from save_odd.experiments import (
    authors_prism_rows,
    default_paper_dir,
    reproduce_authors,
    run_rq1,
    run_rq3,
)
from save_odd.io.atomic import atomic_outputs
from save_odd.io.numbers import SEED, check_option
from save_odd.report import build_report, png_bytes, rq1_figure, rq3_figure

__all__ = ["experiment_app", "report_command", "reproduce_authors_command", "save_experiment"]

experiment_app = typer.Typer(
    help="The paper's research questions, seeded and saved.", no_args_is_help=True
)
app.add_typer(experiment_app, name="experiment")

JsonOpt = Annotated[bool, typer.Option("--json", help="Machine-readable output.")]
OutOpt = Annotated[Path | None, typer.Option("--out", help="Folder for JSON and figures.")]


def save_experiment(out: Path | None, name: str, data: object, png: bytes | None) -> None:
    """Write ``NAME.json`` (and ``NAME.png``) under ``out``, both or neither (nothing if None)."""
    if out is None:
        return
    with atomic_outputs() as outputs:
        outputs.file(out / f"{name}.json", parents=True).write_text(
            json.dumps(data, indent=2) + "\n", encoding="utf-8"
        )
        if png is not None:
            outputs.file(out / f"{name}.png", parents=True).write_bytes(png)


@experiment_app.command("rq1")
def rq1_command(
    variants: Annotated[int, typer.Option(help="Deployment variants.")] = 20,
    seed: Annotated[int, typer.Option(help="Seed of every random choice.")] = 0,
    max_sinks: Annotated[int, typer.Option("--max-sinks", help="Most sinks (-1: none).")] = 4,
    source: Annotated[str, typer.Option(help="random or authors (their count files).")] = "random",
    extra_raises: Annotated[
        int,
        typer.Option(
            "--extra-raises",
            help="Raise failure mass this many more rounds after the first violation.",
        ),
    ] = 0,
    paper_dir: Annotated[Path | None, typer.Option(help="The authors' artefacts.")] = None,
    designs: Annotated[
        Path | None,
        typer.Option(help="A `save-odd design` folder: variants of its safe designs' SCGs."),
    ] = None,
    out: OutOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """RQ1: deployment variants made dangerous, and whether SAVE makes them safe again."""
    check_option(variants, "--variants", ge=1, integer=True)
    SEED.check(seed, "--seed")
    check_option(max_sinks, "--max-sinks", ge=-1, integer=True)
    check_option(extra_raises, "--extra-raises", ge=0, integer=True)
    pre_models, props = None, None
    if designs is not None:
        from save_odd.engine import normalise_properties
        from save_odd.experiments.case_study import design_models

        pre_models, texts = design_models(designs)
        props = normalise_properties(texts)
    table = run_rq1(
        pre_models=pre_models,
        properties=props,
        variants=variants,
        seed=seed,
        max_sinks=None if max_sinks < 0 else max_sinks,
        source=choice(source, ("random", "authors"), "--source"),
        paper_dir=paper_dir or default_paper_dir(),
        extra_raises=extra_raises,
    )
    data = table.to_dict()
    save_experiment(out, "rq1", data, png_bytes(rq1_figure(data["rows"])) if out else None)
    if json_out:
        print_json(data)
        return
    tab = Table(title=f"RQ1: {variants} variants, seed {seed}, at most {max_sinks} sinks")
    for col in ("ID", "violated", "worst criticality", "success", "avoided", "vacuous", "baseline"):
        tab.add_column(col)
    for r in table.rows:
        tab.add_row(
            str(r.id),
            ",".join(r.violated),
            f"{r.worst_criticality:.6g}",
            styled("yes", "green") if r.success else styled("no", "red"),
            ", ".join(r.avoided) or "-",
            "yes" if r.vacuous else "no",
            f"{r.baseline_violations} violations",
        )
    console.print(tab)
    s = data["summary"]
    console.print(
        f"SAVE: {s['success']}/{s['variants']} safe again ({s['vacuous']} vacuous); "
        "baseline: 0 (no adaptation)"
    )


@experiment_app.command("rq3")
def rq3_command(
    max_situations: Annotated[int, typer.Option("--max-situations")] = 5000,
    repeats: Annotated[int, typer.Option(help="Runs per median.")] = 5,
    storm: Annotated[bool, typer.Option(help="Also time Storm.")] = True,
    storm_max: Annotated[int, typer.Option("--storm-max", help="Largest model for Storm.")] = 2000,
    seed: Annotated[int, typer.Option()] = 0,
    paper_dir: Annotated[Path | None, typer.Option(help="The authors' artefacts.")] = None,
    out: OutOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """RQ3: time to check every situation and to synthesise, against the number of situations."""
    from save_odd.engine.storm import storm_missing
    from save_odd.experiments.rq3 import DEFAULT_SIZES

    check_option(repeats, "--repeats", ge=1, integer=True)
    SEED.check(seed, "--seed")

    sizes = [n for n in DEFAULT_SIZES if n <= max_situations]
    skipped: list[str] = []
    missing = storm_missing() if storm else None
    if missing is not None:
        storm = False
        skipped.append(f"Storm timings ({missing})")
        if not json_out:
            err_console.print(Text(f"skipped: Storm timings ({missing})"), soft_wrap=True)
    with Progress(
        TextColumn("{task.description}", markup=False),
        BarColumn(),
        TaskProgressColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=True,
        disable=no_progress(json_out),
    ) as progress:
        task = progress.add_task("RQ3", total=2 * len(sizes))

        def tick(label: str) -> None:
            progress.update(task, advance=1, description=f"RQ3 {label}")

        rows = [
            r.to_dict()
            for r in run_rq3(
                sizes=sizes,
                repeats=repeats,
                seed=seed,
                storm=storm,
                storm_max=storm_max,
                progress=tick,
            )
        ]
    prism = (paper_dir or default_paper_dir()) / "rq3-prism-times.csv"
    if prism.exists():
        rows += [r.to_dict() for r in authors_prism_rows(prism)]
    data = {"rows": rows, "seed": seed, "repeats": repeats, "skipped": skipped}
    save_experiment(out, "rq3", data, png_bytes(rq3_figure(rows)) if out else None)
    if json_out:
        print_json(data)
        return
    tab = Table(
        title="RQ3: median seconds (PRISM: the authors' machine; per-situation Storm: "
        "timed on 20 situations and scaled)"
    )
    for col in ("N", "transitions", "engine", "task", "variant", "seconds"):
        tab.add_column(col, justify="right", no_wrap=True)
    for r in rows:
        mark = "*" if r["extrapolated"] else ""
        tab.add_row(
            str(r["situations"]),
            f"{r['transitions']:,}",
            r["engine"],
            r["task"],
            r["variant"],
            f"{r['seconds']:.4g}{mark}",
        )
    console.print(tab)


@app.command("reproduce-authors")
def reproduce_authors_command(
    paper_dir: Annotated[Path | None, typer.Option(help="The authors' artefacts.")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Our engine on the authors' published inputs, their numbers beside ours."""
    cmp = reproduce_authors(paper_dir or default_paper_dir())
    if json_out:
        print_json(cmp.to_dict())
        return
    v = cmp.variant20
    tab = Table(title="RQ1 variant 20 (their published deployment model)")
    for col in ("", "worst error", "sinks (no limit)", "success"):
        tab.add_column(col)
    t = v["theirs"]
    tab.add_row(
        "authors (PRISM, Turn module)", repr(t["worst"]), ", ".join(t["sinks"]), str(t["success"])
    )
    o = v["ours_one_step"]
    tab.add_row(
        "save-odd (one step per transition)",
        repr(o["worst"]),
        ", ".join(o["sinks"]),
        f"{o['success']} (vacuous: {o['vacuous']})",
    )
    lz = v["ours_turn_semantics"]
    tab.add_row("save-odd (their Turn semantics)", repr(lz["worst"]), ", ".join(lz["sinks"]), "")
    console.print(tab)
    console.print(
        f"difference in worst error: {v['worst_difference']:.3g}; same sinks in the "
        f"same order: {v['same_sinks']}; with at most 4 sinks: success "
        f"{v['ours_max_4_sinks']['success']} (as published)"
    )
    g = cmp.coverage_grid
    tab = Table(title="coverageGrid.csv: P=?[F<50 s=f1] (<0.99), P=?[F<50 s=f2] (<0.95)")
    for col in ("situation", "f1", "f2"):
        tab.add_column(col)
    for s, vals in zip(g["situations"], g["values"], strict=True):
        tab.add_row(s, f"{vals[0]:.6f}", f"{vals[1]:.6f}")
    console.print(tab)
    bad = sum(p["violations"] for p in cmp.pre_deployment)
    console.print(
        f"pre-deployment matrices: {len(cmp.pre_deployment)} checked, "
        f"{bad} violations (the authors' pre-deployment models are compliant)"
    )


@app.command("report")
def report_command(
    run_dir: Annotated[Path, typer.Argument(help="A run folder (experiment, design, deploy).")],
    output: Annotated[Path | None, typer.Option("-o", help="Where to write the HTML.")] = None,
) -> None:
    """Write a self-contained HTML report (figures embedded) for a run folder."""
    if not run_dir.is_dir():
        raise SaveOddError(f"{run_dir}: not a run folder")
    target = output or run_dir / "report.html"
    with atomic_outputs() as outputs:
        build_report(run_dir, output=outputs.file(target, parents=output is not None))
    console.print(f"report: {target}")
