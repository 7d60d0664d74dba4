"""CLI commands ``demo`` (the main job) and ``experiment rq2`` (the deployment timeline)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table
from rich.text import Text

from save_odd.cli.app import app, console, err_console, no_progress, print_json, styled
from save_odd.cli.experiments import experiment_app
from save_odd.io.numbers import SEED, check_option

__all__ = ["QUICK", "demo_command", "print_timeline", "rq2_command"]

QUICK = {"designs": 3, "episodes": 8, "seeds": 4, "rq3_max": 100}
"""The sizes of ``save-odd demo --quick``: every stage runs, on little data."""


def _progress(disable: bool) -> Progress:
    return Progress(
        TextColumn("{task.description:<28}", markup=False),
        BarColumn(),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
        disable=no_progress(disable),
    )


def print_timeline(timeline: dict[str, Any]) -> None:
    """The paper's Table 2: per requirement, when it was violated, adapted and held again."""

    def at(t: float | None) -> str:
        return "-" if t is None else f"{t:.0f} s"

    tab = Table(title="deployment timeline (" + ", ".join(timeline["perturbations"]) + ")")
    for col in (
        "requirement",
        "detected",
        "adapted",
        "held again",
        "baseline detected",
        "fails base",
        "fails SAVE",
    ):
        tab.add_column(col, overflow="fold")
    for r in timeline["requirements"]:
        tab.add_row(
            r["property"],
            at(r["detected_s"]),
            at(r["adapted_s"]),
            at(r["held_again_s"]),
            at(r["baseline_detected_s"]),
            str(r["baseline_failures"]),
            str(r["save_failures"]),
        )
    console.print(tab)
    for a in timeline["adaptations"][:8]:
        console.print(
            f"  t = {a['t_s']:.0f} s in {a['situation']}: blocked "
            f"{', '.join(a['blocked']) or '-'}, controller {a['controller']}",
            highlight=False,
        )
    seeds = timeline["seeds"]
    bc = sum(s["baseline_collision"] for s in seeds)
    sc = sum(s["save_collision"] for s in seeds)
    console.print(
        f"near collisions (f2) happened in {bc} of {len(seeds)} baseline episodes "
        f"and {sc} of {len(seeds)} SAVE episodes"
    )


@experiment_app.command("rq2")
def rq2_command(
    deployment: Annotated[Path, typer.Option(help="Deployment scenario.")] = Path(
        "examples/maritime/deployment.yaml"
    ),
    designs: Annotated[str, typer.Option(help="`save-odd design` folder or `auto`.")] = "auto",
    seeds: Annotated[int, typer.Option(min=1)] = 20,
    out: Annotated[Path, typer.Option(help="Run folder.")] = Path("runs/rq2"),
    json_out: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """RQ2: baseline vs SAVE over time in deployment, as a table and a figure."""
    from save_odd.maritime.deploy import auto_designs, load_portfolio, run_deploy
    from save_odd.maritime.scenario import read_scenario

    sc = read_scenario(deployment)
    portfolio = auto_designs(sc, out / "designs") if designs == "auto" else load_portfolio(designs)
    with _progress(json_out) as progress:
        task = progress.add_task("deploy", total=2 * sc.steps)
        done = {"baseline": 0, "save": 0}

        def tick(arm: str, n: int, total: int) -> None:
            done[arm] = n
            progress.update(task, completed=sum(done.values()), description=f"deploy: {arm}")

        result = run_deploy(sc, portfolio, out, seeds=seeds, progress=tick)
    if json_out:
        print_json(result.timeline)
        return
    print_timeline(result.timeline)
    console.print(f"figure: {out / 'timeline.png'}")


@app.command("demo")
def demo_command(
    out: Annotated[Path, typer.Option(help="Run folder.")] = Path("runs/demo"),
    designs: Annotated[int, typer.Option(help="Controller designs sampled.")] = 8,
    episodes: Annotated[int, typer.Option(help="Simulated episodes per design.")] = 32,
    seeds: Annotated[int, typer.Option(help="Deployment episodes (seeds).")] = 20,
    seed: Annotated[int, typer.Option()] = 0,
    quick: Annotated[
        bool,
        typer.Option(
            "--quick",
            help="A short run of every stage (CI's smoke test): "
            f"{QUICK['designs']} designs x {QUICK['episodes']} episodes, "
            f"{QUICK['seeds']} deployment seeds, RQ3 up to {QUICK['rq3_max']} situations.",
        ),
    ] = False,
    json_out: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """Run the maritime case study end to end and write a report.

    Designs, pre-deployment analysis, deployment with an out-of-ODD perturbation, adaptation,
    experiments, and a self-contained HTML report.
    """
    from save_odd.experiments.case_study import run_case_study

    for value, name in ((designs, "--designs"), (episodes, "--episodes"), (seeds, "--seeds")):
        check_option(value, name, ge=1, integer=True)
    SEED.check(seed, "--seed")
    rq3_max = 500
    if quick:
        designs, episodes, seeds, rq3_max = (
            QUICK["designs"],
            QUICK["episodes"],
            QUICK["seeds"],
            QUICK["rq3_max"],
        )

    with _progress(json_out) as progress:
        task = progress.add_task("starting", total=1)

        def tick(stage: str, done: int, total: int) -> None:
            progress.update(task, description=stage, completed=done, total=max(total, 1))

        study = run_case_study(
            out=out,
            designs=designs,
            episodes=episodes,
            seeds=seeds,
            seed=seed,
            rq3_max=rq3_max,
            progress=tick,
        )
    s = study.summary()
    if json_out:
        print_json(s)
        return
    rep = study.designs
    console.print(
        styled("pre-deployment", "bold"),
        f": {len(rep.outcomes)} designs, safe: "
        f"{', '.join(map(str, rep.safe_designs)) or 'none'}; properties "
        + "; ".join(rep.properties),
        sep="",
    )
    print_timeline(study.deploy.timeline)
    b, v = s["baseline"], s["save"]
    console.print(
        styled("deployment", "bold"),
        f" ({seeds} seeds): baseline f1 {b['f1']} f2 {b['f2']}; "
        f"SAVE f1 {v['f1']} f2 {v['f2']}, {v['adaptations']} adaptations",
        sep="",
    )
    secs = ", ".join(f"{k} {t:.0f} s" for k, t in s["seconds"].items())
    console.print(f"time: {secs}")
    for item in study.skipped:
        err_console.print(Text(f"skipped: {item}"), soft_wrap=True)
    console.print(styled("report:", "bold green"), str(study.report.resolve()))
