"""Commands of the maritime case study: ``simulate``, ``design`` and ``deploy``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.table import Table

from save_odd.cli.app import (
    console,
    err_console,
    fail,
    print_json,
    styled,
)
from save_odd.cli.common import (
    CheckEveryOpt,
    ForgettingOpt,
    LoopPropOpt,
    MaxSinksOpt,
    SchedulerOpt,
    WorkersOpt,
    executor_from,
    progress_bar,
)
from save_odd.errors import ScenarioError
from save_odd.maritime.perturbations import DEFAULT_PERTURBATIONS

if TYPE_CHECKING:
    from save_odd.maritime.perturbations import Perturbation
    from save_odd.maritime.scenario import Scenario

__all__ = ["deploy", "design", "register", "simulate"]


def _perturbations(scenario: Scenario, specs: list[str] | None) -> list[Perturbation]:
    """The scenario's perturbations plus those given with ``--perturb``."""
    from save_odd.maritime.perturbations import parse_perturbation

    return scenario.perturbation_list() + [parse_perturbation(s) for s in specs or []]


def simulate(
    scenario_file: Annotated[Path, typer.Argument(help="Scenario (YAML).")],
    controller: Annotated[
        str,
        typer.Option("--controller", help="MASS weights WA,WB,WG (append ,crash for crash stop)."),
    ] = "1,1,1",
    episodes: Annotated[int, typer.Option("--episodes", min=1, help="Simulated episodes.")] = 100,
    seed: Annotated[
        int | None, typer.Option("--seed", help="Seed (default: the scenario's).")
    ] = None,
    output: Annotated[
        Path, typer.Option("-o", "--output", help="Traces file (.parquet, or .csv).")
    ] = Path("traces.parquet"),
    perturb: Annotated[
        list[str] | None,
        typer.Option(
            "--perturb",
            help="Perturbation NAME:FACTOR@TIME (repeatable); NAME is speedup, decelerate, "
            "crowd, oversize or reckless, e.g. speedup:1.5@300.",
        ),
    ] = None,
    batch: Annotated[int, typer.Option("--batch", min=1, help="Episodes run in parallel.")] = 256,
    png: Annotated[Path | None, typer.Option("--png", help="Draw episode 0 (PNG).")] = None,
    gif: Annotated[Path | None, typer.Option("--gif", help="Animate episode 0 (GIF).")] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable summary.")] = False,
) -> None:
    """Simulate the MASS among crewed vessels and write traces for ``save-odd learn``."""
    from save_odd.io.atomic import atomic_outputs
    from save_odd.io.numbers import SEED
    from save_odd.maritime.controller import parse_controller
    from save_odd.maritime.scenario import read_scenario
    from save_odd.maritime.traces import simulate_traces, write_traces

    if seed is not None:
        SEED.check(seed, "--seed")
    sc = read_scenario(scenario_file)
    design = parse_controller(controller)
    perts = _perturbations(sc, perturb)
    s = sc.seed if seed is None else seed
    pictures: dict[str, str] = {}
    with atomic_outputs() as outputs:
        traces_to = outputs.file(output, parents=True)
        png_to = None if png is None else outputs.file(png, parents=True)
        gif_to = None if gif is None else outputs.file(gif, parents=True)
        with progress_bar(json_out) as progress:
            task = progress.add_task("simulating", total=episodes * sc.steps)
            frame = simulate_traces(
                sc,
                design,
                episodes=episodes,
                seed=s,
                perturbations=perts,
                batch=batch,
                progress=lambda done: progress.update(task, completed=done),
            )
        write_traces(frame, traces_to)
        if png_to is not None or gif_to is not None:
            from save_odd.maritime.pictures import (
                animate_episode,
                plot_trajectories,
                record_episode,
            )

            rec = record_episode(sc, design, seed=s, perturbations=perts)
            if png_to is not None:
                plot_trajectories(rec, png_to, title=f"{sc.name}: {design.label}")
                pictures["png"] = str(png)
            if gif_to is not None:
                animate_episode(rec, gif_to, perception_m=sc.mass.perception_m)
                pictures["gif"] = str(gif)
    counts = frame["failure"].value_counts()
    failures = {f: int(counts.get(f, 0)) for f in ("f1", "f2")}
    summary: dict[str, object] = {
        "scenario": sc.name,
        "controller": design.label,
        "seed": s,
        "perturbations": [p.spec() for p in perts],
        "simulated_episodes": episodes,
        "trace_episodes": int(frame["episode"].nunique()),
        "rows": len(frame),
        "failures": failures,
        "output": str(output),
        **pictures,
    }
    if json_out:
        print_json(summary)
        return
    console.print(
        f"wrote {summary['rows']} rows ({summary['trace_episodes']} episodes) to {output}: "
        f"f1 {failures['f1']}, f2 {failures['f2']}"
    )
    for kind, where in pictures.items():
        console.print(f"{kind}: {where}")


def design(
    scenario_file: Annotated[Path, typer.Argument(help="Pre-deployment scenario (YAML).")],
    controllers: Annotated[
        int, typer.Option("--controllers", min=1, help="Designs to sample (weights in [0, 3]).")
    ] = 20,
    seed: Annotated[int, typer.Option("--seed", help="Seed of sampling and simulation.")] = 0,
    output: Annotated[Path, typer.Option("-o", "--output", help="Report folder.")] = Path(
        "designs"
    ),
    episodes: Annotated[
        int, typer.Option("--episodes", min=1, help="Simulated episodes per design.")
    ] = 128,
    crash_stop: Annotated[
        str, typer.Option("--crash-stop", help="Crash stop in sampled designs: off, on or random.")
    ] = "off",
    prop: Annotated[
        list[str] | None,
        typer.Option(
            "--property",
            help="PCTL property (repeatable; default: the scenario's, else the paper's).",
        ),
    ] = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable report.")] = False,
) -> None:
    """Sample controller designs, simulate and learn each SCG, check it, write a report.

    The designs are independent: --workers N (default 1) evaluates them in N local processes
    and --scheduler on a Dask cluster, with the same report.
    """
    from save_odd.io.atomic import atomic_outputs
    from save_odd.io.numbers import SEED
    from save_odd.maritime.designs import PAPER_PROPERTIES, run_designs
    from save_odd.maritime.scenario import read_scenario

    modes = {"off": False, "on": True, "random": None}
    if crash_stop not in modes:
        fail(f"--crash-stop must be one of off, on, random; got {crash_stop!r}")
    SEED.check(seed, "--seed")
    executor = executor_from(workers, scheduler, default=1)
    sc = read_scenario(scenario_file)
    if not sc.odd_path().exists():
        raise ScenarioError(f"{scenario_file}: odd file {sc.odd_path()} does not exist")
    per = episodes * sc.steps
    with atomic_outputs() as outputs, progress_bar(json_out) as progress:
        if not executor.in_process:
            from save_odd.experiments.designs import run_designs_on

            task = progress.add_task(f"designs ({executor.describe()})", total=controllers)
            report = run_designs_on(
                sc,
                n_designs=controllers,
                seed=seed,
                episodes=episodes,
                out_dir=outputs.folder(output),
                properties=tuple(prop or sc.properties or PAPER_PROPERTIES),
                crash_stop=modes[crash_stop],
                executor=executor,
                progress=lambda done, total: progress.update(task, completed=done),
            )
        else:
            task = progress.add_task("designs", total=controllers * per)
            report = run_designs(
                sc,
                n_designs=controllers,
                seed=seed,
                episodes=episodes,
                out_dir=outputs.folder(output),
                properties=tuple(prop or sc.properties or PAPER_PROPERTIES),
                crash_stop=modes[crash_stop],
                progress=lambda i, done: progress.update(
                    task, completed=i * per + done, description=f"design {i + 1}/{controllers}"
                ),
            )
    if json_out:
        print_json(report.to_dict())
        return
    table = Table(title=f"{report.scenario}: {len(report.outcomes)} designs")
    for col in ("#", "w_a", "w_b", "w_goal", "crash", "safe", "f1", "f2", "most critical"):
        table.add_column(col)
    for o in report.outcomes:
        top = list(o.ranking[:3]) or list(o.by_risk[:3])
        table.add_row(
            str(o.index),
            f"{o.design.w_a:.2f}",
            f"{o.design.w_b:.2f}",
            f"{o.design.w_goal:.2f}",
            "yes" if o.design.crash_stop else "no",
            styled("yes", "green") if o.safe else styled("no", "red"),
            str(o.failures.get("f1", 0)),
            str(o.failures.get("f2", 0)),
            ", ".join(top),
        )
    console.print(table)
    safe = ", ".join(map(str, report.safe_designs)) or "none"
    console.print(f"safe designs: {safe}; report and SCGs in {output}/")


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
            + ", ".join(DEFAULT_PERTURBATIONS)
            + ").",
        ),
    ] = None,
    out: Annotated[Path, typer.Option("--out", help="Run folder.")] = Path("runs/deploy"),
    seed: Annotated[
        int | None, typer.Option("--seed", help="Simulation seed (default: the scenario's).")
    ] = None,
    steps: Annotated[
        int | None, typer.Option("--steps", min=1, help="Steps (default: the horizon).")
    ] = None,
    prop: LoopPropOpt = None,
    mitigation: Annotated[
        str,
        typer.Option(
            "--mitigation",
            help="What a MASS heading into a blocked situation does: slow-down (at most half "
            "cruise speed), starboard (alter course 30 deg to starboard), crash-stop (full "
            "astern), controller (the selected controller only), or predictive (rolls each "
            "manoeuvre forward with the simulator and takes one that keeps out of the blocked "
            "situations, crash stop if none does, held with hysteresis).",
        ),
    ] = "slow-down",
    forgetting: ForgettingOpt = None,
    max_sinks: MaxSinksOpt = None,
    check_every: CheckEveryOpt = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print metrics.json.")] = False,
) -> None:
    """Run the design-time controller (baseline) and SAVE on the same seeds and perturbations."""
    from save_odd.io.numbers import SEED, check_option
    from save_odd.maritime.deploy import (
        DEPLOY_MITIGATIONS,
        auto_designs,
        deploy_config,
        deploy_perturbations,
        load_portfolio,
        run_deploy,
    )
    from save_odd.maritime.scenario import MAX_STEPS, read_scenario

    if mitigation not in DEPLOY_MITIGATIONS:
        fail(f"--mitigation must be one of {', '.join(DEPLOY_MITIGATIONS)}; got {mitigation!r}")
    if seed is not None:
        SEED.check(seed, "--seed")
    if forgetting is not None:
        check_option(forgetting, "--forgetting", gt=0, le=1)
    if steps is not None:
        check_option(steps, "--steps", ge=1, le=MAX_STEPS, integer=True)
    if check_every is not None:
        check_option(check_every, "--check-every", ge=0)
    sc = read_scenario(scenario_file)
    config = deploy_config(
        sc, properties=prop, forgetting=forgetting, max_sinks=max_sinks, check_every=check_every
    )
    if designs == "auto":
        with err_console.status("designing controllers (auto: 4 designs x 16 episodes)"):
            portfolio = auto_designs(sc, out / "designs", properties=config.properties)
    else:
        portfolio = load_portfolio(designs)
    perts = deploy_perturbations(sc, perturb or [])
    n = sc.steps if steps is None else steps
    progress = progress_bar(json_out)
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


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("simulate")(simulate)
    app.command("design")(design)
    app.command("deploy")(deploy)
