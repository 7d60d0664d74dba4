"""The options ``experiment rq2`` and ``sweep`` share, and the campaign setup both run."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, get_args

import typer

from save_odd.cli.app import choice, err_console, fail
from save_odd.cli.common import (
    ForgettingOpt,
    JsonOpt,
    LoopPropOpt,
    LoopSettings,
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

__all__ = ["CampaignOptions", "run_campaign"]


ArmsOpt = Annotated[
    str | None,
    typer.Option(
        "--arms",
        help="Arms to run, comma-separated among baseline,cautious,save (default: all three; "
        "cautious = the most cautious safe design of the portfolio, never adapted).",
    ),
]
SelectionOpt = Annotated[
    str | None,
    typer.Option(
        "--selection",
        help="How SAVE judges candidate controllers: point, robust (worst case over each "
        "one's own data) or twin (each simulated in the world seen); default the domain's "
        "(twin at sea, robust on the road).",
    ),
]
RankOpt = Annotated[
    str | None,
    typer.Option(
        "--rank",
        help="How SAVE ranks admissible candidates: risk (least failure probability where "
        "each one goes, then least escape; default), efficient (as risk, but a switch goes to "
        "the most efficient design within 25 % of the least risk) or escape (the paper's "
        "rule).",
    ),
]
TwinEpisodesOpt = Annotated[
    int | None,
    typer.Option(
        "--twin-episodes",
        help="Episodes the twin simulates per candidate controller and world seen (default "
        "128; more tell the designs apart at weaker drifts, at more time).",
    ),
]
HalfLifeOpt = Annotated[
    float | None,
    typer.Option(
        "--half-life",
        help="Half-life of SAVE's online evidence in seconds (0: forget per transition with "
        "--forgetting; default 120).",
    ),
]

DeploymentOpt = Annotated[Path, typer.Option(help="Deployment scenario.")]
DesignsOpt = Annotated[str, typer.Option(help="`save-odd design` folder or `auto`.")]
ReplicatesOpt = Annotated[
    int,
    typer.Option(
        "--replicates",
        help="Independent deployments (each its own fleet and knowledge base; the statistics "
        "are over these).",
    ),
]
CampaignSeedOpt = Annotated[
    int, typer.Option("--seed", help="Campaign seed (replicate seeds via numpy SeedSequence).")
]
StepsOpt = Annotated[int | None, typer.Option("--steps", help="Steps (default: the horizon).")]
MitigationOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--mitigation",
        help="Another SAVE arm with this mitigation (repeatable; SAVE itself uses the "
        "domain's default, maritime slow-down).",
    ),
]
PerturbOpt = Annotated[
    list[str] | None,
    typer.Option("--perturb", help="Perturbation NAME:FACTOR@TIME added to the scenario's."),
]
RunFolderOpt = Annotated[Path, typer.Option(help="Run folder (a rerun resumes it).")]


@dataclass(frozen=True)
class CampaignOptions:
    """The options of ``experiment rq2`` and ``sweep``, as given (None: the default).

    Each field is declared as the option it is (see :func:`~save_odd.cli.common.with_options`),
    in the order the commands' help lists them; ``out``'s default is each command's own.
    """

    deployment: DeploymentOpt = Path("examples/maritime/deployment.yaml")
    designs: DesignsOpt = "auto"
    replicates: ReplicatesOpt = 10
    ships: ShipsOpt = None
    seeds: SeedsAliasOpt = None
    seed: CampaignSeedOpt = 0
    steps: StepsOpt = None
    mitigation: MitigationOpt = None
    perturb: PerturbOpt = None
    prop: LoopPropOpt = None
    forgetting: ForgettingOpt = None
    max_sinks: MaxSinksOpt = None
    workers: WorkersOpt = None
    scheduler: SchedulerOpt = None
    out: RunFolderOpt = Path("runs/campaign")
    json_out: JsonOpt = False
    arms: ArmsOpt = None
    selection: SelectionOpt = None
    half_life: HalfLifeOpt = None
    rank: RankOpt = None
    twin_episodes: TwinEpisodesOpt = None


def _check_campaign_options(o: CampaignOptions, ships: int) -> LoopSettings:
    """One line and exit 2 for the first campaign option out of range; else the loop settings."""
    from save_odd.domain.defaults import MAX_STEPS
    from save_odd.io.numbers import SEED, check_option
    from save_odd.runtime import SelectionMethod, SelectionRank
    from save_odd.runtime.config import MAX_TWIN_EPISODES

    check_option(ships, "--ships", ge=1, integer=True)
    SEED.check(o.seed, "--seed")
    if o.steps is not None:
        check_option(o.steps, "--steps", ge=1, le=MAX_STEPS, integer=True)
    loop = loop_settings(o.prop, o.forgetting, o.max_sinks)
    if o.half_life is not None:
        check_option(o.half_life, "--half-life", ge=0)
    if o.selection is not None:
        choice(o.selection, get_args(SelectionMethod), "--selection")
    if o.rank is not None:
        choice(o.rank, get_args(SelectionRank), "--rank")
    if o.twin_episodes is not None:
        check_option(o.twin_episodes, "--twin-episodes", ge=1, le=MAX_TWIN_EPISODES, integer=True)
    return loop


def _campaign_spec(o: CampaignOptions, ships: int) -> Any:
    """The campaign of ``experiment rq2`` and ``sweep`` (auto designs made once in ``out``)."""
    from save_odd.domain.defaults import DESIGNS_FOLDER, REPORT_FILE
    from save_odd.domain.deploy import (
        auto_designs,
        auto_summary,
        check_mitigation,
        deploy_config,
        load_portfolio,
    )
    from save_odd.domain.registry import read_domain_scenario
    from save_odd.experiments.campaign import ARMS, CampaignSpec, bound_defaults

    loop = _check_campaign_options(o, ships)
    chosen = tuple(a.strip() for a in (o.arms or ",".join(ARMS)).split(",") if a.strip())
    bad = [a for a in chosen if a not in ARMS]
    if bad or not chosen:
        fail(f"--arms must be a comma-separated subset of {','.join(ARMS)}; got {o.arms!r}")
    dom, sc = read_domain_scenario(o.deployment)
    mitigations = [dom.default_mitigation]
    for m in o.mitigation or []:
        check_mitigation(dom, m, option="--mitigation")
        if m not in mitigations:
            mitigations.append(m)
    specs = [dom.parse_perturbation(p).spec() for p in o.perturb or []]
    config = deploy_config(dom, sc, **loop)
    if o.designs == "auto":
        folder = o.out / DESIGNS_FOLDER
        if not (folder / REPORT_FILE).is_file():
            if o.json_out:
                auto_designs(dom, sc, folder, properties=config.properties)
            else:
                status = f"designing {dom.name} controllers (auto: {auto_summary(dom)})"
                with err_console.status(status):
                    auto_designs(dom, sc, folder, properties=config.properties)
    else:
        folder = Path(o.designs)
    load_portfolio(dom, folder)  # one line now if the folder is not a design folder
    spec = CampaignSpec(
        scenario=str(o.deployment.resolve()),
        designs=str(folder.resolve()),
        ships=ships,
        seed=o.seed,
        steps=o.steps,
        perturbations=tuple(specs),
        mitigations=tuple(mitigations),
        properties=tuple(o.prop or ()),
        forgetting=o.forgetting,
        max_sinks=o.max_sinks,
        arms=tuple(a for a in ARMS if a in chosen),
        selection=o.selection,
        half_life_s=o.half_life,
        rank=o.rank,
        twin_episodes=o.twin_episodes,
    )
    return bound_defaults(spec, dom)  # today's defaults bound into the campaign id


def run_campaign(
    o: CampaignOptions,
    *,
    per_replicate: int = 1,
    run: Callable[[Any, Any, Callable[[int, int], None]], Any],
) -> Any:
    """Lock ``o.out``, make the campaign's spec there, and ``run(spec, executor, progress)``.

    The lock is taken before auto designs are made in the folder, so a second campaign on
    it refuses; the progress bar counts ``replicates x per_replicate`` (a sweep's strengths).
    """
    from save_odd.experiments.campaign import folder_lock
    from save_odd.experiments.executor import default_workers
    from save_odd.io.numbers import check_option

    ships = ships_from(o.ships, o.seeds, 20)
    check_option(o.replicates, "--replicates", ge=1, integer=True)
    total = o.replicates * per_replicate
    executor = executor_from(o.workers, o.scheduler, default=default_workers())
    with folder_lock(o.out):
        spec = _campaign_spec(o, ships)
        with progress_bar(o.json_out) as progress:
            task = progress.add_task(f"replicates ({executor.describe()})", total=total)
            return run(
                spec,
                executor,
                lambda done, total: progress.update(task, completed=done, total=total),
            )
