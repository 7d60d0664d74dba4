"""Commands on any domain: ``simulate``, ``design`` and ``deploy`` (the scenario names it)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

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
    JsonSummaryOpt,
    LoopDesignsOpt,
    LoopPropOpt,
    MaxSinksOpt,
    SchedulerOpt,
    SeedsAliasOpt,
    ShipsOpt,
    WorkersOpt,
    executor_from,
    loop_settings,
    progress_bar,
    ships_from,
)
from save_odd.errors import ScenarioError
from save_odd.maritime.perturbations import DEFAULT_PERTURBATIONS

if TYPE_CHECKING:
    from rich.progress import Progress, TaskID

    from save_odd.domain import Design, Domain, DomainScenario, Perturbation
    from save_odd.domain.study import TaskRunner
    from save_odd.experiments.executor import Executor

__all__ = ["deploy", "design", "maritime_only", "read_scenario_file", "register", "simulate"]


def read_scenario_file(path: Path) -> tuple[Domain, DomainScenario]:
    """The scenario file's domain (its ``domain:``, maritime without one) and the scenario."""
    from save_odd.domain.registry import read_domain_scenario

    return read_domain_scenario(path)


def maritime_only(domain: Domain, scenario_file: Path, options: dict[str, bool]) -> None:
    """One line if any of ``options`` (flag -> given) is used on a domain other than maritime."""
    used = [flag for flag, given in options.items() if given]
    if used and domain.name != "maritime":
        fail(
            f"{', '.join(used)}: maritime-only (the scenario {scenario_file} is of the "
            f"{domain.name} domain)"
        )


def _perturbations(
    domain: Domain, scenario: DomainScenario, specs: list[str] | None
) -> list[Perturbation]:
    """The scenario's perturbations plus those given with ``--perturb`` (no defaults)."""
    from save_odd.domain.deploy import scenario_perturbations

    return scenario_perturbations(domain, scenario, specs or ())


_ControllerOpt = Annotated[
    str | None,
    typer.Option(
        "--controller",
        help="Controller design in the domain's form (maritime: MASS weights WA,WB,WG, "
        "append ,crash for crash stop; default: the domain's, maritime 1,1,1).",
    ),
]
_SimulatePerturbOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--perturb",
        help="Perturbation in the domain's form (repeatable); maritime NAME:FACTOR@TIME "
        "with NAME speedup, decelerate, crowd, oversize or reckless, e.g. speedup:1.5@300.",
    ),
]
_BatchOpt = Annotated[
    int | None,
    typer.Option("--batch", min=1, help="Episodes run in parallel (maritime-only; 256)."),
]


def simulate(
    scenario_file: Annotated[
        Path, typer.Argument(help="Scenario (YAML; its domain: names the case study).")
    ],
    controller: _ControllerOpt = None,
    episodes: Annotated[int, typer.Option("--episodes", min=1, help="Simulated episodes.")] = 100,
    seed: Annotated[
        int | None, typer.Option("--seed", help="Seed (default: the scenario's).")
    ] = None,
    output: Annotated[
        Path, typer.Option("-o", "--output", help="Traces file (.parquet, or .csv).")
    ] = Path("traces.parquet"),
    perturb: _SimulatePerturbOpt = None,
    batch: _BatchOpt = None,
    png: Annotated[
        Path | None, typer.Option("--png", help="Draw episode 0 (PNG; maritime-only).")
    ] = None,
    gif: Annotated[
        Path | None, typer.Option("--gif", help="Animate episode 0 (GIF; maritime-only).")
    ] = None,
    json_out: JsonSummaryOpt = False,
) -> None:
    """Simulate the scenario's domain and write traces for ``save-odd learn``."""
    from save_odd.io.atomic import atomic_outputs
    from save_odd.io.numbers import SEED
    from save_odd.maritime.traces import write_traces

    if seed is not None:
        SEED.check(seed, "--seed")
    dom, sc = read_scenario_file(scenario_file)
    maritime_only(
        dom,
        scenario_file,
        {"--batch": batch is not None, "--png": png is not None, "--gif": gif is not None},
    )
    design = dom.parse_design(controller or dom.default_design)
    perts = _perturbations(dom, sc, perturb)
    s = sc.seed if seed is None else seed
    pictures: dict[str, str] = {}
    with atomic_outputs() as outputs:
        traces_to = outputs.file(output, parents=True)
        png_to = None if png is None else outputs.file(png, parents=True)
        gif_to = None if gif is None else outputs.file(gif, parents=True)
        frame = _simulated_traces(dom, sc, design, episodes, s, perts, batch, json_out)
        write_traces(frame, traces_to)
        if png_to is not None or gif_to is not None:
            _pictures(sc, design, s, perts, png_to, gif_to)
            pictures.update({"png": str(png)} if png_to is not None else {})
            pictures.update({"gif": str(gif)} if gif_to is not None else {})
    _print_simulation(dom, sc, design, s, perts, episodes, frame, output, pictures, json_out)


def _simulated_traces(
    dom: Domain,
    sc: DomainScenario,
    design: Design,
    episodes: int,
    seed: int,
    perts: list[Perturbation],
    batch: int | None,
    json_out: bool,
) -> Any:
    """The traces of ``episodes`` episodes, with a progress bar (``--batch``: maritime's)."""
    with progress_bar(json_out) as progress:
        task = progress.add_task(f"simulating ({dom.name})", total=episodes * sc.steps)

        def tick(done: int) -> None:
            progress.update(task, completed=done)

        if batch is not None:
            from save_odd.maritime.domain import MARITIME

            return MARITIME.simulate_traces(
                sc,
                design,
                episodes=episodes,
                seed=seed,
                perturbations=perts,
                batch=batch,
                progress=tick,
            )
        return dom.simulate_traces(
            sc, design, episodes=episodes, seed=seed, perturbations=perts, progress=tick
        )


def _print_simulation(
    dom: Domain,
    sc: DomainScenario,
    design: Design,
    s: int,
    perts: list[Perturbation],
    episodes: int,
    frame: Any,
    output: Path,
    pictures: dict[str, str],
    json_out: bool,
) -> None:
    """The summary of ``simulate``: JSON, or a line of rows and failures and the pictures."""
    counts = frame["failure"].value_counts()
    failures = {f: int(counts.get(f, 0)) for f in dom.failure_names if f}
    summary: dict[str, object] = {
        "scenario": sc.name,
        "domain": dom.name,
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
    shown = ", ".join(f"{f} {n}" for f, n in failures.items())
    console.print(
        f"wrote {summary['rows']} rows ({summary['trace_episodes']} episodes) to {output}: {shown}"
    )
    for kind, where in pictures.items():
        console.print(f"{kind}: {where}")


def _pictures(
    scenario: DomainScenario,
    design: Design,
    seed: int,
    perturbations: list[Perturbation],
    png_to: Path | None,
    gif_to: Path | None,
) -> None:
    """The maritime episode 0 drawn (``--png``) and animated (``--gif``)."""
    from save_odd.maritime.domain import as_controller, as_perturbations, as_scenario
    from save_odd.maritime.pictures import animate_episode, plot_trajectories, record_episode

    sc, controller = as_scenario(scenario), as_controller(design)
    rec = record_episode(sc, controller, seed=seed, perturbations=as_perturbations(perturbations))
    if png_to is not None:
        plot_trajectories(rec, png_to, title=f"{sc.name}: {controller.label}")
    if gif_to is not None:
        animate_episode(rec, gif_to, perception_m=sc.mass.perception_m)


_CrashStopOpt = Annotated[
    str,
    typer.Option(
        "--crash-stop", help="Crash stop in sampled designs: off, on or random (maritime-only)."
    ),
]
_DesignPropOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--property",
        help="PCTL property (repeatable; default: the scenario's, else the domain's, for "
        "maritime the paper's).",
    ),
]


def design(
    scenario_file: Annotated[
        Path,
        typer.Argument(help="Pre-deployment scenario (YAML; its domain: names the case study)."),
    ],
    controllers: Annotated[
        int,
        typer.Option(
            "--controllers",
            min=1,
            help="Designs to sample from the domain's design space (maritime: weights in [0, 3]).",
        ),
    ] = 20,
    seed: Annotated[int, typer.Option("--seed", help="Seed of sampling and simulation.")] = 0,
    output: Annotated[Path, typer.Option("-o", "--output", help="Report folder.")] = Path(
        "designs"
    ),
    episodes: Annotated[
        int, typer.Option("--episodes", min=1, help="Simulated episodes per design.")
    ] = 128,
    crash_stop: _CrashStopOpt = "off",
    stress: Annotated[
        bool,
        typer.Option(
            "--stress",
            help="Also simulate each design, --episodes more, in each of the domain's held-out "
            "stress worlds (as --designs auto and the demo do).",
        ),
    ] = False,
    prop: _DesignPropOpt = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable report.")] = False,
) -> None:
    """Sample controller designs, simulate and learn each SCG, check it, write a report.

    The designs are independent: --workers N (default 1) evaluates them in N local processes
    and --scheduler on a Dask cluster, with the same report.
    """
    from save_odd.domain.defaults import stress_worlds
    from save_odd.domain.study import design_steps, run_designs
    from save_odd.io.atomic import atomic_outputs
    from save_odd.io.numbers import SEED

    modes = {"off": False, "on": True, "random": None}
    if crash_stop not in modes:
        fail(f"--crash-stop must be one of off, on, random; got {crash_stop!r}")
    SEED.check(seed, "--seed")
    executor = executor_from(workers, scheduler, default=1)
    dom, sc = read_scenario_file(scenario_file)
    maritime_only(dom, scenario_file, {"--crash-stop": crash_stop != "off"})
    if not sc.odd_path().exists():
        raise ScenarioError(f"{scenario_file}: odd file {sc.odd_path()} does not exist")
    chosen = _crash_stop_designs(modes[crash_stop], controllers, seed)
    worlds = stress_worlds(dom) if stress else ()
    per = design_steps(sc, episodes, worlds)
    with atomic_outputs() as outputs, progress_bar(json_out) as progress:
        task, runner = _study_progress(executor, progress, controllers, per)
        report = run_designs(
            dom,
            sc,
            n_designs=controllers,
            seed=seed,
            episodes=episodes,
            out_dir=outputs.folder(output),
            properties=prop or None,
            designs=chosen,
            progress=lambda i, done: progress.update(
                task, completed=i * per + done, description=f"design {i + 1}/{controllers}"
            ),
            run_tasks=runner,
            stress=worlds,
        )
    _print_designs(dom, report, output, json_out)


def _study_progress(
    executor: Executor, progress: Progress, controllers: int, per: int
) -> tuple[TaskID, TaskRunner | None]:
    """The study's progress task and, off this process, the executor's task runner.

    In process the bar counts episode-steps (``per`` a design); on workers, finished designs.
    """
    if executor.in_process:
        return progress.add_task("designs", total=controllers * per), None
    from save_odd.experiments.designs import executor_runner

    task = progress.add_task(f"designs ({executor.describe()})", total=controllers)
    return task, executor_runner(
        executor, lambda done, total: progress.update(task, completed=done)
    )


def _crash_stop_designs(mode: bool | None, controllers: int, seed: int) -> list[Design] | None:
    """Maritime designs sampled with crash stop on (True) or at random (None).

    False: None, and the domain samples its own designs.
    """
    if mode is False:
        return None
    from save_odd.maritime.designs import sampled_controllers

    return list(sampled_controllers(controllers, seed, mode))


def _print_designs(dom: Domain, report: Any, output: Path, json_out: bool) -> None:
    """The report of ``design``: JSON, or a table of the designs and the safe ones."""
    from save_odd.domain.study import format_param

    if json_out:
        print_json(report.to_dict())
        return
    table = Table(title=f"{report.scenario} ({dom.name}): {len(report.outcomes)} designs")
    params = list(dict.fromkeys(k for o in report.outcomes for k in o.params))
    failures = [f for f in dom.failure_names if f]
    for col in ("#", *params, "safe", *failures, "most critical"):
        table.add_column(col)
    for o in report.outcomes:
        top = list(o.ranking[:3]) or list(o.by_risk[:3])
        table.add_row(
            str(o.index),
            *(format_param(o.params[k]) if k in o.params else "" for k in params),
            styled("yes", "green") if o.safe else styled("no", "red"),
            *(str(o.failures.get(f, 0)) for f in failures),
            ", ".join(top),
        )
    console.print(table)
    safe = ", ".join(map(str, report.safe_designs)) or "none"
    console.print(f"safe designs: {safe}; report and SCGs in {output}/")


_DeployPerturbOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--perturb",
        help="Perturbation in the domain's form (repeatable; default: the scenario's, else "
        "the domain's, for maritime NAME:FACTOR@TIME " + ", ".join(DEFAULT_PERTURBATIONS) + ").",
    ),
]
_MitigationOpt = Annotated[
    str | None,
    typer.Option(
        "--mitigation",
        help="What an episode heading into a blocked situation does: one of the domain's "
        "mitigations (default: the domain's). Maritime (default slow-down): slow-down (at "
        "most half cruise speed), starboard (alter course 30 deg to starboard), crash-stop "
        "(full astern), controller (the selected controller only), or predictive (rolls "
        "each manoeuvre forward with the simulator and takes one that keeps out of the "
        "blocked situations, crash stop if none does, held with hysteresis).",
    ),
]


def deploy(
    scenario_file: Annotated[
        Path, typer.Argument(help="Deployment scenario (YAML; its domain: names the case study).")
    ],
    designs: LoopDesignsOpt = "auto",
    ships: ShipsOpt = None,
    seeds: SeedsAliasOpt = None,
    perturb: _DeployPerturbOpt = None,
    out: Annotated[Path, typer.Option("--out", help="Run folder.")] = Path("runs/deploy"),
    seed: Annotated[
        int | None, typer.Option("--seed", help="Simulation seed (default: the scenario's).")
    ] = None,
    steps: Annotated[
        int | None, typer.Option("--steps", min=1, help="Steps (default: the horizon).")
    ] = None,
    prop: LoopPropOpt = None,
    mitigation: _MitigationOpt = None,
    forgetting: ForgettingOpt = None,
    max_sinks: MaxSinksOpt = None,
    check_every: CheckEveryOpt = None,
    json_out: Annotated[bool, typer.Option("--json", help="Print metrics.json.")] = False,
) -> None:
    """Run the design-time controller (baseline) and SAVE on the same seeds and perturbations."""
    from save_odd.domain.defaults import MAX_STEPS
    from save_odd.domain.deploy import (
        check_mitigation,
        deploy_config,
        deploy_perturbations,
        run_deploy,
    )
    from save_odd.io.numbers import SEED, check_option

    ships = ships_from(ships, seeds, 20)
    check_option(ships, "--ships", ge=1, integer=True)
    if seed is not None:
        SEED.check(seed, "--seed")
    if steps is not None:
        check_option(steps, "--steps", ge=1, le=MAX_STEPS, integer=True)
    loop = loop_settings(prop, forgetting, max_sinks, check_every)
    dom, sc = read_scenario_file(scenario_file)
    chosen_mitigation = check_mitigation(
        dom, mitigation or dom.default_mitigation, option="--mitigation"
    )
    config = deploy_config(dom, sc, **loop)
    portfolio = _portfolio(dom, sc, designs, out, config.properties)
    perts = deploy_perturbations(dom, sc, perturb or [])
    n = sc.steps if steps is None else steps
    progress = progress_bar(json_out)
    with progress:
        tasks = {arm: progress.add_task(arm, total=n) for arm in ("baseline", "save")}
        result = run_deploy(
            dom,
            sc,
            portfolio,
            out,
            seeds=ships,
            seed=seed,
            steps=n,
            perturbations=perts,
            config=config,
            mitigation=chosen_mitigation,
            progress=lambda arm, done, total: progress.update(tasks[arm], completed=done),
        )
    _print_deploy(dom, result.metrics, ships, out, json_out)


def _portfolio(dom: Domain, sc: DomainScenario, designs: str, out: Path, properties: Any) -> Any:
    """The designs ``deploy`` switches between: a ``design`` folder, or ``auto`` made in ``out``."""
    from save_odd.domain.defaults import DESIGNS_FOLDER
    from save_odd.domain.deploy import auto_designs, auto_summary, load_portfolio

    if designs != "auto":
        return load_portfolio(dom, designs)
    with err_console.status(f"designing {dom.name} controllers (auto: {auto_summary(dom)})"):
        return auto_designs(dom, sc, out / DESIGNS_FOLDER, properties=properties)


def _print_deploy(dom: Domain, m: dict[str, Any], ships: int, out: Path, json_out: bool) -> None:
    """The metrics of ``deploy``: JSON, or failures, first violations and latency."""
    if json_out:
        print_json(m)
        return
    b, s = m["baseline"], m["save"]
    names = [f for f in dom.failure_names if f]

    def counts(arm: dict[str, object]) -> str:
        return " ".join(f"{f} {arm[f]}" for f in names)

    console.print(
        f"{ships} ships, {', '.join(m['perturbations'])}: "
        f"baseline {counts(b)} violations {b['violations']}; "
        f"SAVE {counts(s)} violations {s['violations']} "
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
