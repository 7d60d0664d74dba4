"""The paper's evaluation: ``experiment rq1|rq2|rq3``, ``sweep``, ``reproduce-authors``, demo."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table
from rich.text import Text

from save_odd.cli.app import (
    choice,
    command_group,
    console,
    err_console,
    fail,
    print_json,
    styled,
    table,
)
from save_odd.cli.campaign import CampaignOptions, run_campaign
from save_odd.cli.common import (
    JsonOpt,
    OutOpt,
    SchedulerOpt,
    SeedsAliasOpt,
    ShipsOpt,
    WorkersOpt,
    executor_from,
    progress_bar,
    save_experiment,
    ships_from,
    with_options,
)

__all__ = [
    "QUICK",
    "demo_command",
    "print_rq2",
    "print_timeline",
    "register",
    "reproduce_authors_command",
    "rq1_command",
    "rq2_command",
    "rq3_command",
    "sweep_command",
]


QUICK = {"designs": 3, "episodes": 8, "ships": 4, "rq3_max": 100}
"""The sizes of ``save-odd demo --quick``: every stage runs, on little data."""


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
        f"the worst failure ({timeline.get('worst_failure', 'f2')}) happened in {bc} of "
        f"{len(seeds)} baseline episodes "
        f"and {sc} of {len(seeds)} SAVE episodes"
    )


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
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    out: OutOpt = None,
    json_out: JsonOpt = False,
) -> None:
    """RQ1: deployment variants made dangerous, and whether SAVE makes them safe again.

    The variants are drawn in order here; their synthesis runs on --workers (default 1) or
    --scheduler, with the same table.
    """
    from save_odd.experiments import default_paper_dir, run_rq1
    from save_odd.io.numbers import SEED, check_option
    from save_odd.report import png_bytes, rq1_figure

    check_option(variants, "--variants", ge=1, integer=True)
    SEED.check(seed, "--seed")
    check_option(max_sinks, "--max-sinks", ge=-1, integer=True)
    check_option(extra_raises, "--extra-raises", ge=0, integer=True)
    executor = executor_from(workers, scheduler, default=1)
    pre_models, props = None, None
    if designs is not None:
        from save_odd.engine import normalise_properties
        from save_odd.experiments.case_study import design_models

        pre_models, texts = design_models(designs)
        props = normalise_properties(texts)
    rq1 = run_rq1(
        pre_models=pre_models,
        properties=props,
        variants=variants,
        seed=seed,
        max_sinks=None if max_sinks < 0 else max_sinks,
        source=choice(source, ("random", "authors"), "--source"),
        paper_dir=paper_dir or default_paper_dir(),
        extra_raises=extra_raises,
        executor=executor,
    )
    data = rq1.to_dict()
    save_experiment(out, "rq1", data, png_bytes(rq1_figure(data["rows"])) if out else None)
    if json_out:
        print_json(data)
        return
    tab = table(
        f"RQ1: {variants} variants, seed {seed}, at most {max_sinks} sinks",
        ("ID", "violated", "worst criticality", "success", "avoided", "vacuous", "baseline"),
    )
    for r in rq1.rows:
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


def _interval(value: float, ci: list[float] | None) -> str:
    return f"{value:.4g}" if ci is None else f"{value:.4g} [{ci[0]:.4g}, {ci[1]:.4g}]"


@with_options(CampaignOptions, out=Path("runs/rq2"))
def rq2_command(campaign: CampaignOptions) -> None:
    """RQ2: baseline vs SAVE failure rates over independent replicates, with 95 % intervals.

    Every replicate is one deployment of --ships ships on its own seed; the baseline and each
    SAVE arm run on the same seeds, so the difference is paired by replicate. A rerun with the
    same --out skips the replicates already written.
    """
    from save_odd.experiments.rq2 import run_rq2

    out, replicates = campaign.out, campaign.replicates
    summary = run_campaign(
        campaign,
        run=lambda spec, executor, progress: run_rq2(
            spec, out, replicates, executor=executor, progress=progress
        ),
    )
    if campaign.json_out:
        print_json(summary)
        return
    print_rq2(summary)
    console.print(f"figure: {out / 'rq2.png'}; replicates in {out / 'replicates'}/")


def print_rq2(summary: dict[str, Any]) -> None:
    """The RQ2 table: per arm its failures, rate per ship-episode and per ship-hour with CIs."""
    tab = Table(
        title=f"RQ2: {summary['replicates']} replicates x {summary['ships']} ships "
        f"({', '.join(summary['perturbations'])}); 95 % t intervals over replicates"
    )
    for col in ("arm", "episodes", "f1", "f2", "failures", "per ship-episode", "per ship-hour"):
        tab.add_column(col, overflow="fold")
    for arm, a in summary["arms"].items():
        tab.add_row(
            arm,
            str(a["episodes"]),
            str(a["f1"]),
            str(a["f2"]),
            str(a["failures"]),
            _interval(a["rate"], a["ci95"]),
            _interval(a["per_ship_hour"], a["per_ship_hour_ci95"]),
        )
    console.print(tab)
    for arm, a in summary["arms"].items():
        eff = a.get("efficiency")
        first = a.get("first_adaptation_s")
        line = f"{arm}: efficiency " + ("-" if eff is None else f"{eff:.4g}") + " per ship-hour"
        if isinstance(first, dict):
            median = first.get("median")
            line += (
                f"; adapted in {first['replicates_adapted']} replicates, median first at "
                + ("-" if median is None else f"{median:.0f} s")
                + f"; {a.get('failures_after_adaptation')} failures after it"
            )
        console.print(line)
    for arm, d in summary["differences"].items():
        p = "-" if d["p_value"] is None else f"{d['p_value']:.3g}"
        console.print(
            f"{arm} - baseline: {_interval(d['value'], d['ci95'])} failures per ship-episode, "
            f"paired t-test p = {p}"
        )


def _sweep_grid(strengths: str, at: float, deployment: Path, steps: int | None) -> list[float]:
    """The factors of ``--strengths``, checked with ``--at`` before any design or replicate.

    One line and exit 2 when they are not numbers, or the sweep would start past the horizon.
    """
    from save_odd.experiments.sweep import check_sweep_start
    from save_odd.io.numbers import check_option

    check_option(at, "--at", ge=0)
    try:
        grid = [float(x) for x in strengths.split(",") if x.strip()]
    except ValueError:
        fail(f"--strengths must be comma-separated numbers, got {strengths!r}")
    if not grid:
        fail("--strengths: give at least one factor")
    check_sweep_start(deployment, at, steps)
    return grid


@with_options(CampaignOptions, out=Path("runs/sweep"))
def sweep_command(
    campaign: CampaignOptions,
    perturbation: Annotated[
        str, typer.Option("--perturbation", help="What is swept: speedup, crowd, reckless...")
    ] = "speedup",
    strengths: Annotated[
        str, typer.Option("--strengths", help="Comma-separated factors, e.g. 1,1.5,2,2.5,3.")
    ] = "1,1.5,2,2.5,3",
    at: Annotated[float, typer.Option("--at", help="Simulated time it starts, seconds.")] = 150.0,
) -> None:
    """The RQ2 campaign at each strength of one perturbation: failure rate against drift.

    The scenario's own perturbation of that name is replaced by the swept one; the others
    stay. Writes sweep.json and sweep.png (baseline and SAVE with 95 % bands).
    """
    from save_odd.experiments.sweep import run_sweep

    out, replicates = campaign.out, campaign.replicates
    grid = _sweep_grid(strengths, at, campaign.deployment, campaign.steps)
    data = run_campaign(
        campaign,
        per_replicate=len(grid),
        run=lambda spec, executor, progress: run_sweep(
            spec,
            out,
            name=perturbation,
            strengths=grid,
            at_s=at,
            replicates=replicates,
            executor=executor,
            progress=progress,
        ),
    )
    if campaign.json_out:
        print_json(data)
        return
    _print_sweep(data, perturbation, at, replicates, int(data["spec"]["ships"]), out)


def _print_sweep(
    data: Any, perturbation: str, at: float, replicates: int, ships: int, out: Path
) -> None:
    """The table of ``sweep``: each strength's rates, their difference and its p-value."""
    tab = Table(
        title=f"sweep of {perturbation} from t = {at:g} s: {replicates} replicates x {ships} "
        "ships per strength, failures per ship-episode, 95 % t intervals"
    )
    arms = list(data["points"][0]["arms"])
    for col in ("factor", *arms, "SAVE - baseline", "p"):
        tab.add_column(col, overflow="fold")
    for pt in data["points"]:
        p, d = pt["p_value"], pt["difference"]  # values null without baseline or SAVE
        tab.add_row(
            f"{pt['strength']:g}",
            *(_interval(pt["arms"][a]["rate"], pt["arms"][a]["ci95"]) for a in arms),
            "-" if d["value"] is None else _interval(d["value"], d["ci95"]),
            "-" if p is None else f"{p:.3g}",
        )
    console.print(tab)
    console.print(f"figure: {out / 'sweep.png'}")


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
    from save_odd.experiments import authors_prism_rows, default_paper_dir, run_rq3
    from save_odd.experiments.rq3 import DEFAULT_SIZES
    from save_odd.io.numbers import SEED, check_option
    from save_odd.report import png_bytes, rq3_figure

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
    with progress_bar(json_out) as progress:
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


def reproduce_authors_command(
    paper_dir: Annotated[Path | None, typer.Option(help="The authors' artefacts.")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Our engine on the authors' published inputs, their numbers beside ours."""
    from save_odd.experiments import default_paper_dir, reproduce_authors

    cmp = reproduce_authors(paper_dir or default_paper_dir())
    if json_out:
        print_json(cmp.to_dict())
        return
    v = cmp.variant20
    tab = table(
        "RQ1 variant 20 (their published deployment model)",
        ("", "worst error", "sinks (no limit)", "success"),
    )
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
    title = "coverageGrid.csv: P=?[F<50 s=f1] (<0.99), P=?[F<50 s=f2] (<0.95)"
    tab = table(title, ("situation", "f1", "f2"))
    for s, vals in zip(g["situations"], g["values"], strict=True):
        tab.add_row(s, f"{vals[0]:.6f}", f"{vals[1]:.6f}")
    console.print(tab)
    bad = sum(p["violations"] for p in cmp.pre_deployment)
    console.print(
        f"pre-deployment matrices: {len(cmp.pre_deployment)} checked, "
        f"{bad} violations (the authors' pre-deployment models are compliant)"
    )


def demo_command(
    out: Annotated[Path, typer.Option(help="Run folder.")] = Path("runs/demo"),
    designs: Annotated[int, typer.Option(help="Controller designs sampled.")] = 8,
    episodes: Annotated[int, typer.Option(help="Simulated episodes per design.")] = 32,
    ships: ShipsOpt = None,
    seeds: SeedsAliasOpt = None,
    seed: Annotated[int, typer.Option()] = 0,
    quick: Annotated[
        bool,
        typer.Option(
            "--quick",
            help="A short run of every stage (CI's smoke test): "
            f"{QUICK['designs']} designs x {QUICK['episodes']} episodes, "
            f"{QUICK['ships']} deployment ships, RQ3 up to {QUICK['rq3_max']} situations.",
        ),
    ] = False,
    domain: Annotated[
        str,
        typer.Option(
            "--domain",
            help="The case study: its examples/DOMAIN/scenario.yaml and deployment.yaml "
            "(maritime, driving, or a registered domain).",
        ),
    ] = "maritime",
    stress: Annotated[
        bool,
        typer.Option(
            "--stress/--no-stress",
            help="Study each design also in the domain's held-out stress worlds "
            "(--episodes more in each).",
        ),
    ] = True,
    json_out: Annotated[bool, typer.Option("--json")] = False,
) -> None:
    """Run a case study (by default the maritime one) end to end and write a report.

    Designs, pre-deployment analysis, deployment with an out-of-ODD perturbation, adaptation,
    experiments, and a self-contained HTML report.
    """
    from save_odd.experiments.case_study import run_case_study
    from save_odd.io.numbers import SEED, check_option

    ships = ships_from(ships, seeds, 20)
    for value, name in ((designs, "--designs"), (episodes, "--episodes"), (ships, "--ships")):
        check_option(value, name, ge=1, integer=True)
    SEED.check(seed, "--seed")
    rq3_max = 500
    if quick:
        designs, episodes, ships, rq3_max = (
            QUICK["designs"],
            QUICK["episodes"],
            QUICK["ships"],
            QUICK["rq3_max"],
        )

    with progress_bar(json_out) as progress:
        task = progress.add_task("starting", total=1)

        def tick(stage: str, done: int, total: int) -> None:
            progress.update(task, description=stage, completed=done, total=max(total, 1))

        study = run_case_study(
            out=out,
            scenario_path=Path("examples") / domain / "scenario.yaml",
            deployment_path=Path("examples") / domain / "deployment.yaml",
            designs=designs,
            episodes=episodes,
            seeds=ships,
            seed=seed,
            rq3_max=rq3_max,
            stress=stress,
            progress=tick,
        )
    _print_case_study(study, ships, json_out)


def _print_case_study(study: Any, ships: int, json_out: bool) -> None:
    """The summary of ``demo``: designs, timeline, deployment, times, what was skipped."""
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
        f" ({ships} {s['agent']}s): baseline f1 {b['f1']} f2 {b['f2']}; "
        f"SAVE f1 {v['f1']} f2 {v['f2']}, {v['adaptations']} adaptations",
        sep="",
    )
    secs = ", ".join(f"{k} {t:.0f} s" for k, t in s["seconds"].items())
    console.print(f"time: {secs}")
    for item in study.skipped:
        err_console.print(Text(f"skipped: {item}"), soft_wrap=True)
    console.print(styled("report:", "bold green"), str(study.report.resolve()))


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    experiment = command_group(None, "The paper's research questions, seeded and saved.")
    experiment.command("rq1")(rq1_command)
    experiment.command("rq2")(rq2_command)
    experiment.command("rq3")(rq3_command)
    app.add_typer(experiment, name="experiment")
    app.command("reproduce-authors")(reproduce_authors_command)
    app.command("demo")(demo_command)
    app.command("sweep")(sweep_command)
