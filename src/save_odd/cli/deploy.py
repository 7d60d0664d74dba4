"""CLI command ``deploy``: run baseline and SAVE in the maritime case study, write a run folder."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from save_odd.cli.app import app, console, err_console, fail, no_progress, print_json
from save_odd.io.numbers import SEED, check_option
from save_odd.maritime.scenario import MAX_STEPS

__all__ = ["deploy"]


@app.command("deploy")
def deploy(
    scenario_file: Annotated[Path, typer.Argument(help="Deployment scenario (YAML).")],
    designs: Annotated[
        str,
        typer.Option("--designs", help="`save-odd design` folder, or `auto` to make a small one."),
    ] = "auto",
    seeds: Annotated[int, typer.Option("--seeds", min=1, help="Parallel episodes.")] = 20,
    perturb: Annotated[
        list[str] | None,
        typer.Option(
            "--perturb",
            help="Perturbation NAME:FACTOR@TIME (repeatable; default: the scenario's, else "
            "reckless:1@150 and speedup:1.5@150).",
        ),
    ] = None,
    out: Annotated[Path, typer.Option("--out", help="Run folder.")] = Path("runs/deploy"),
    seed: Annotated[
        int | None, typer.Option("--seed", help="Simulation seed (default: the scenario's).")
    ] = None,
    steps: Annotated[
        int | None, typer.Option("--steps", min=1, help="Steps (default: the horizon).")
    ] = None,
    prop: Annotated[
        list[str] | None,
        typer.Option(
            "--property",
            help="PCTL property (repeatable; default: the scenario's, else the authors').",
        ),
    ] = None,
    mitigation: Annotated[
        str,
        typer.Option(
            "--mitigation",
            help="What a MASS heading into a blocked situation does: slow-down (at most half "
            "cruise speed), starboard (alter course 30 deg to starboard), crash-stop (full "
            "astern), or controller (the selected controller only).",
        ),
    ] = "slow-down",
    forgetting: Annotated[
        float | None, typer.Option("--forgetting", help="Forgetting factor in (0, 1].")
    ] = None,
    max_sinks: Annotated[
        int | None, typer.Option("--max-sinks", min=0, help="Most situations blocked.")
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print metrics.json.")] = False,
) -> None:
    """Run the design-time controller (baseline) and SAVE on the same seeds and perturbations."""
    from save_odd.maritime.deploy import (
        DEPLOY_MITIGATIONS,
        auto_designs,
        deploy_perturbations,
        load_portfolio,
        run_deploy,
    )
    from save_odd.maritime.scenario import read_scenario
    from save_odd.runtime import RuntimeConfig

    if mitigation not in DEPLOY_MITIGATIONS:
        fail(f"--mitigation must be one of {', '.join(DEPLOY_MITIGATIONS)}; got {mitigation!r}")
    if seed is not None:
        SEED.check(seed, "--seed")
    if forgetting is not None:
        check_option(forgetting, "--forgetting", gt=0, le=1)
    if steps is not None:
        check_option(steps, "--steps", ge=1, le=MAX_STEPS, integer=True)
    sc = read_scenario(scenario_file)
    updates: dict[str, object] = {}
    if prop or sc.properties:
        updates["properties"] = tuple(prop or sc.properties)
    if forgetting is not None:
        updates["forgetting"] = forgetting
    if max_sinks is not None:
        updates["max_sinks"] = max_sinks
    config = RuntimeConfig.model_validate(updates)
    if designs == "auto":
        with err_console.status("designing controllers (auto: 4 designs x 16 episodes)"):
            portfolio = auto_designs(sc, out / "designs", properties=config.properties)
    else:
        portfolio = load_portfolio(designs)
    perts = deploy_perturbations(sc, perturb or [])
    n = sc.steps if steps is None else steps
    progress = Progress(
        TextColumn("{task.description}", markup=False),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
        disable=no_progress(json_out),
    )
    with progress:
        tasks = {arm: progress.add_task(arm, total=n) for arm in ("baseline", "save")}
        result = run_deploy(
            sc,
            portfolio,
            out,
            seeds=seeds,
            seed=seed,
            steps=n,
            perturbations=perts,
            config=config,
            mitigation=mitigation,
            progress=lambda arm, done, total: progress.update(tasks[arm], completed=done),
        )
    m = result.metrics
    if json_out:
        print_json(m)
        return
    b, s = m["baseline"], m["save"]
    console.print(
        f"{seeds} seeds, {', '.join(m['perturbations'])}: "
        f"baseline f1 {b['f1']} f2 {b['f2']} violations {b['violations']}; "
        f"SAVE f1 {s['f1']} f2 {s['f2']} violations {s['violations']} "
        f"adaptations {s['adaptations']} (mitigation {m['mitigation']})"
    )
    for name, arm in (("baseline", b), ("SAVE", s)):
        console.print(
            f"{name}: first violation {arm['first_violation_s']} s, detected "
            f"{arm['first_detection_s']} s, adapted {arm['first_adaptation_s']} s"
        )
    lat = m["latency_ms"]
    console.print(f"MAPE latency p50 {lat['p50']:.2f} ms, p99 {lat['p99']:.2f} ms; run in {out}/")
