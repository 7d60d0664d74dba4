"""The main job: a case study end to end (maritime by default), from designs to a report."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from save_odd.domain import Design, Domain, DomainScenario
from save_odd.domain.defaults import (
    DESIGNS_FOLDER,
    REPORT_FILE,
    agent_noun,
    design_name,
    resolve_properties,
    stress_worlds,
)
from save_odd.domain.deploy import DeployResult, load_portfolio, run_deploy
from save_odd.domain.study import DesignReport, design_steps, run_designs
from save_odd.engine import normalise_properties
from save_odd.engine.storm import storm_missing
from save_odd.errors import ScenarioError
from save_odd.experiments.paths import default_paper_dir
from save_odd.experiments.rq1 import run_rq1
from save_odd.experiments.rq3 import authors_prism_rows, run_rq3
from save_odd.io.json_input import read_json_file
from save_odd.report import build_report
from save_odd.scg import AugmentedSCG

__all__ = ["CaseStudy", "Stage", "design_models", "run_case_study"]

Stage = Callable[[str, int, int], None]
"""Progress callback: ``(stage description, done, total)``."""


@dataclass(frozen=True)
class CaseStudy:
    """What the main job produced (all files under ``out``)."""

    out: Path
    report: Path
    designs: DesignReport = field(repr=False)
    deploy: DeployResult = field(repr=False)
    seconds: dict[str, float]
    skipped: tuple[str, ...] = ()
    """Parts left out, each with how to get it (e.g. Storm's timings without stormpy)."""
    agent: str = "agent"
    """What one deployed system is called (the domain's ``agent``: ship, vehicle)."""

    def summary(self) -> dict[str, Any]:
        """The figures the command prints."""
        m = self.deploy.metrics
        return {
            "out": str(self.out),
            "report": str(self.report),
            "designs": len(self.designs.outcomes),
            "safe_designs": list(self.designs.safe_designs),
            "baseline": {k: m["baseline"].get(k) for k in ("f1", "f2", "violations")},
            "save": {k: m["save"].get(k) for k in ("f1", "f2", "violations", "adaptations")},
            "seconds": self.seconds,
            "skipped": list(self.skipped),
            "agent": self.agent,
        }


def _scenario(path: Path) -> tuple[Domain, DomainScenario]:
    from save_odd.domain.registry import read_domain_scenario

    if not path.is_file():
        raise ScenarioError(
            f"{path}: scenario not found (run from the repository root, or "
            "give --scenario and --deployment)"
        )
    return read_domain_scenario(path)


def run_case_study(
    *,
    out: Path,
    scenario_path: Path = Path("examples/maritime/scenario.yaml"),
    deployment_path: Path = Path("examples/maritime/deployment.yaml"),
    designs: int = 8,
    episodes: int = 32,
    seeds: int = 20,
    seed: int = 0,
    rq3_max: int = 500,
    deploy_steps: int | None = None,
    stress: bool = True,
    progress: Stage | None = None,
) -> CaseStudy:
    """Run the case study end to end, seeded, writing everything under ``out``.

    Designs -> pre-deployment analysis -> deployment with an out-of-ODD perturbation ->
    adaptation -> experiments (RQ1 on random and on simulator-learned SCGs, RQ3) -> report.
    The requirements are the scenario's own (``properties:``), else the paper's. With
    ``stress`` each sampled design is also simulated, ``episodes`` more, in each of the domain's
    held-out stress worlds (as ``--designs auto`` does), so that the rows of dense, fast
    traffic the deployment's drift visits have design-time data.
    """

    def tick(stage: str, done: int, total: int) -> None:
        if progress is not None:
            progress(stage, done, total)

    domain, pre, dep = _scenarios(scenario_path, deployment_path)
    props = list(resolve_properties(domain, pre))
    out.mkdir(parents=True, exist_ok=True)

    seconds: dict[str, float] = {}
    worlds = stress_worlds(domain) if stress else ()
    with _timed(seconds, "designs"):
        steps = design_steps(pre, episodes, worlds)
        report = run_designs(
            domain,
            pre,
            n_designs=designs,
            seed=seed,
            episodes=episodes,
            out_dir=out / DESIGNS_FOLDER,
            properties=props,
            stress=worlds,
            progress=lambda i, done: tick(
                f"designs: {i + 1}/{designs}", i * steps + done, designs * steps
            ),
        )
    with _timed(seconds, "deploy"):
        deploy = _deploy(domain, dep, out, seeds=seeds, steps=deploy_steps, seed=seed, tick=tick)
    with _timed(seconds, "experiments"):
        skipped = _experiments(domain, out, props, seed, rq3_max, tick)
    with _timed(seconds, "report"):
        tick("report", 2, 3)
        path = build_report(out, title=f"SAVE-ODD: {domain.name} case study", properties=props)
    tick("done", 3, 3)
    return CaseStudy(
        out=out,
        report=path,
        designs=report,
        deploy=deploy,
        seconds=seconds,
        skipped=skipped,
        agent=agent_noun(domain),
    )


@contextmanager
def _timed(seconds: dict[str, float], stage: str) -> Iterator[None]:
    """Record the wall time of the ``with`` body as ``seconds[stage]``."""
    t0 = time.perf_counter()
    yield
    seconds[stage] = time.perf_counter() - t0


def _scenarios(
    scenario_path: Path, deployment_path: Path
) -> tuple[Domain, DomainScenario, DomainScenario]:
    """The domain, its pre-deployment and its deployment scenario (both of that one domain).

    Raises:
        ScenarioError: A file is missing or unreadable, or the two are of different domains.
    """
    (domain, pre), (dep_domain, dep) = _scenario(scenario_path), _scenario(deployment_path)
    if dep_domain.name != domain.name:
        raise ScenarioError(
            f"{deployment_path}: of the {dep_domain.name} domain, but {scenario_path} is of "
            f"the {domain.name} domain"
        )
    return domain, pre, dep


def _deploy(
    domain: Domain,
    dep: DomainScenario,
    out: Path,
    *,
    seeds: int,
    steps: int | None,
    seed: int,
    tick: Stage,
) -> DeployResult:
    """Deploy the designs under ``out`` (baseline and SAVE); at sea also draw trajectories."""
    portfolio = load_portfolio(domain, out / DESIGNS_FOLDER)
    deploy = run_deploy(
        domain,
        dep,
        portfolio,
        out / "deploy",
        seeds=seeds,
        steps=steps,
        progress=lambda arm, done, total: tick(f"deploy: {arm}", done, total),
    )
    if domain.name == "maritime":
        _trajectories(dep, portfolio.designs[portfolio.initial], seed, out / "deploy")
    return deploy


def _experiments(
    domain: Domain,
    out: Path,
    props: list[str],
    seed: int,
    rq3_max: int,
    tick: Stage,
) -> tuple[str, ...]:
    """RQ1 (random and simulator-learned SCGs) and RQ3, written to ``out``.

    Returns:
        What was skipped (RQ3's Storm timings without Storm).
    """
    tick("experiments: RQ1", 0, 3)
    rq1 = run_rq1(variants=20, seed=seed, extra_raises=20)
    (out / "rq1.json").write_text(json.dumps(rq1.to_dict(), indent=2) + "\n")
    sim_rq1 = run_rq1(
        variants=20,
        seed=seed,
        pre_models=design_models(out / DESIGNS_FOLDER, domain)[0],
        properties=normalise_properties(props),
    )
    (out / "rq1-simulator.json").write_text(json.dumps(sim_rq1.to_dict(), indent=2) + "\n")
    tick("experiments: RQ3", 1, 3)
    sizes = [n for n in (5, 10, 50, 100, 200, 500, 1000, 2000, 5000) if n <= rq3_max]
    missing = storm_missing()
    skipped = () if missing is None else (f"RQ3's Storm timings ({missing})",)
    rows = [r.to_dict() for r in run_rq3(sizes=sizes, repeats=3, seed=seed, storm=missing is None)]
    prism = default_paper_dir() / "rq3-prism-times.csv"
    if prism.exists():
        rows += [r.to_dict() for r in authors_prism_rows(prism)]
    rq3 = {"rows": rows, "seed": seed, "skipped": list(skipped)}
    (out / "rq3.json").write_text(json.dumps(rq3, indent=2) + "\n")
    return skipped


def _trajectories(scenario: DomainScenario, design: Design, seed: int, folder: Path) -> None:
    """The maritime deployment episode ``seed`` drawn into ``folder/trajectories.png``."""
    from save_odd.maritime.domain import as_controller, as_scenario
    from save_odd.maritime.pictures import plot_trajectories, record_episode

    sc = as_scenario(scenario)
    rec = record_episode(
        sc,
        as_controller(design),
        seed=seed,
        perturbations=sc.perturbation_list() or None,
    )
    plot_trajectories(
        rec,
        folder / "trajectories.png",
        title=f"deployment episode (seed {seed}), design-time controller",
    )


def design_models(
    folder: Path, domain: Domain | None = None
) -> tuple[list[AugmentedSCG], list[str]]:
    """The safe designs' SCGs of a ``save-odd design`` folder (all if none), and its properties.

    ``domain`` reads the designs (None: the maritime domain, from the registry).
    """
    from save_odd.domain.registry import DEFAULT_DOMAIN, get_domain

    portfolio = load_portfolio(domain or get_domain(DEFAULT_DOMAIN), folder)
    data = read_json_file(Path(folder) / REPORT_FILE, what="design report", error=ScenarioError)
    names = [design_name(i) for i in data.get("safe_designs", [])]
    safe = [portfolio.scgs[name] for name in names if name in portfolio.scgs]
    return safe or list(portfolio.scgs.values()), list(data["properties"])
