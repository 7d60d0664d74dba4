"""Closing the loop on any domain: baseline vs SAVE on the same seeds and perturbations."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.domain.protocol import Design, Domain, DomainScenario, Perturbation
from save_odd.errors import ScenarioError
from save_odd.odd import ODD
from save_odd.runtime import (
    Decision,
    MapeLoop,
    Observation,
    RecordingSystem,
    RuntimeConfig,
    SelectionMethod,
)
from save_odd.scg import AugmentedSCG

__all__ = [
    "DEPLOY_HALF_LIFE_S",
    "DEPLOY_SELECTION",
    "ArmResult",
    "DeployResult",
    "Portfolio",
    "auto_designs",
    "cautious_design",
    "check_mitigation",
    "deploy_config",
    "deploy_perturbations",
    "load_portfolio",
    "run_arm",
    "run_deploy",
]

_BASE_KEYS = ("mitigation_steps", "controller_switches")
"""What every :meth:`~save_odd.domain.protocol.ManagedFleet.statistics` has."""

DEPLOY_HALF_LIFE_S = 120.0
"""A deployment's half-life of online evidence, seconds of observation time."""

DEPLOY_SELECTION: SelectionMethod = "robust"
"""A deployment's selection method (``point``, ``robust``, ``twin``: :class:`RuntimeConfig`)."""


@dataclass(frozen=True)
class Portfolio:
    """The pre-deployment designs: their controllers, SCGs and the design-time choice.

    Attributes:
        designs: Controller of each design, by name (``design_00``...).
        scgs: Learned augmented SCG of each design, by name.
        initial: The design-time controller: the first safe design (else the first).
        folder: Where the designs were read from.
    """

    designs: Mapping[str, Design]
    scgs: Mapping[str, AugmentedSCG] = field(repr=False)
    initial: str
    folder: Path


def load_portfolio(domain: Domain, folder: str | Path) -> Portfolio:
    """Read a ``save-odd design`` folder (``report.json`` and one SCG JSON per design).

    Raises:
        ScenarioError: The folder or its report is missing or unreadable, or a design is
            not one of ``domain``'s.
    """
    root = Path(folder)
    report = root / "report.json"
    if not root.is_dir():
        raise ScenarioError(
            f"{root}: designs folder does not exist (run `save-odd design` or use --designs auto)"
        )
    if not report.is_file():
        raise ScenarioError(f"{root}: no report.json (not a `save-odd design` folder)")
    try:
        data = json.loads(report.read_text(encoding="utf-8"))
        rows = data["designs"]
    except (ValueError, KeyError, TypeError) as exc:
        raise ScenarioError(f"{report}: unreadable design report ({exc})") from None
    if not rows:
        raise ScenarioError(f"{report}: the report lists no designs")
    designs: dict[str, Design] = {}
    scgs: dict[str, AugmentedSCG] = {}
    initial: str | None = None
    for row in rows:
        name = f"design_{int(row['index']):02d}"
        try:
            designs[name] = domain.parse_design(str(row["controller"]))
        except ScenarioError as exc:
            raise ScenarioError(f"{report}: {name} is no {domain.name} design ({exc})") from None
        scgs[name] = AugmentedSCG.load(root / str(row["scg"]))
        if initial is None and row.get("safe"):
            initial = name
    return Portfolio(designs, scgs, initial or next(iter(designs)), root)


def cautious_design(portfolio: Portfolio, properties: Sequence[str]) -> str:
    """The portfolio's most cautious safe design (:func:`~save_odd.analysis.most_cautious`)."""
    from save_odd.analysis import most_cautious

    return most_cautious(portfolio.scgs, list(properties))


def auto_designs(
    domain: Domain,
    scenario: DomainScenario,
    out_dir: str | Path,
    *,
    n_designs: int = 4,
    episodes: int = 16,
    seed: int = 0,
    properties: Sequence[str] | None = None,
) -> Portfolio:
    """Run a small pre-deployment design study (the scenario without perturbations).

    ``properties`` default to the scenario's own (``properties:`` in its YAML), else the
    runtime defaults (the authors').

    Args:
        domain: The scenario's domain.
        scenario: The deployment scenario (its perturbations are dropped for the study).
        out_dir: Folder for the designs.
        n_designs: Sampled designs.
        episodes: Simulated episodes per design.
        seed: Seed of the study.
        properties: Properties checked (default: the scenario's, else the runtime defaults).

    Returns:
        The portfolio read back from ``out_dir``.
    """
    from save_odd.domain.study import run_designs
    from save_odd.runtime import DEFAULT_PROPERTIES

    run_designs(
        domain,
        scenario.without_perturbations(),
        n_designs=n_designs,
        seed=seed,
        episodes=episodes,
        out_dir=out_dir,
        properties=tuple(properties or scenario.properties or DEFAULT_PROPERTIES),
    )
    return load_portfolio(domain, out_dir)


def deploy_perturbations(
    domain: Domain, scenario: DomainScenario, specs: Sequence[str] = ()
) -> list[Perturbation]:
    """The scenario's perturbations plus ``specs``; the domain's defaults when none."""
    perts = [*scenario.perturbation_list(), *(domain.parse_perturbation(s) for s in specs)]
    return perts or [domain.parse_perturbation(s) for s in domain.default_perturbations]


def deploy_config(
    scenario: DomainScenario,
    *,
    properties: Sequence[str] | None = None,
    forgetting: float | None = None,
    max_sinks: int | None = None,
    check_every: float | None = None,
    half_life_s: float | None = DEPLOY_HALF_LIFE_S,
    selection: SelectionMethod = DEPLOY_SELECTION,
) -> RuntimeConfig:
    """The SAVE arm's runtime configuration: the given options over the runtime's defaults.

    The properties are ``properties``, else the scenario's, else the runtime's default (the
    authors'); ``deploy`` and ``serve`` build their loops from this one rule. The model is
    checked once per ``check_every`` seconds of observation time, by default the scenario's
    time step: every episode of a fleet reports at each step, and one check per step serves
    them all (a failure or an adaptation is checked at once; 0 checks after every observation).
    Evidence is forgotten with ``half_life_s`` (None: per transition, ``forgetting``), and
    candidates are judged by ``selection``.
    """
    updates: dict[str, object] = {
        "check_every": scenario.time_step_s if check_every is None else check_every,
        "half_life_s": half_life_s,
        "selection": selection,
    }
    if properties or scenario.properties:
        updates["properties"] = tuple(properties or scenario.properties)
    if forgetting is not None:
        updates["forgetting"] = forgetting
    if max_sinks is not None:
        updates["max_sinks"] = max_sinks
    return RuntimeConfig.model_validate(updates)


def check_mitigation(domain: Domain, mitigation: str) -> str:
    """``mitigation`` if ``domain`` has it (one line naming the known ones otherwise)."""
    if mitigation not in domain.mitigations:
        known = ", ".join(domain.mitigations)
        raise ScenarioError(
            f"unknown mitigation {mitigation!r} of the {domain.name} domain (known: {known})"
        )
    return mitigation


@dataclass(frozen=True)
class ArmResult:
    """One arm (baseline or SAVE) of the deployment.

    Attributes:
        failures: ``(steps, episodes)`` failure codes (0 none, ``k`` the domain's
            ``failure_names[k]``).
        decisions: The loop's decisions other than ``keep``.
        violation_steps: Observations whose current situation's model violated a property.
        latencies_s: Wall time of every loop iteration.
        mitigations: Steps (summed over episodes) an episode carried out the mitigation to
            avoid a blocked situation.
        switches: Controller switches.
        mitigation: The mitigation (one of the domain's ``mitigations``; ``none`` for the
            baseline).
        first_violation_s: When a property was first violated.
        failure_names: The domain's failure names by code.
        statistics: What else the fleet's mitigation counted (the domain's own figures, e.g.
            the maritime ``manoeuvre_steps`` and ``manoeuvre_changes``).
    """

    failures: NDArray[np.int8] = field(repr=False)
    decisions: tuple[Decision, ...] = field(repr=False)
    violation_steps: int
    latencies_s: NDArray[np.float64] = field(repr=False)
    mitigations: int
    switches: int
    mitigation: str
    first_violation_s: float | None = None
    failure_names: tuple[str, ...] = ("", "f1", "f2")
    statistics: Mapping[str, Any] = field(default_factory=dict)
    dt: float = 1.0

    def failures_after(self, t: float | None) -> int | None:
        """Failures at or after time ``t`` (None when ``t`` is)."""
        if t is None:
            return None
        first = max(math.ceil(t / self.dt - 1e-9), 0)
        return int((self.failures[first:] > 0).sum())

    def summary(self) -> dict[str, Any]:
        """``{"f1", "f2", "violations", ...}`` summed over the seeds, and first times."""
        kinds = [d.kind for d in self.decisions]
        detect = next((d.t for d in self.decisions if d.kind in ("adapt", "unresolved")), None)
        adapt = next((d.t for d in self.decisions if d.kind == "adapt"), None)
        counts = {
            name: int((self.failures == code).sum())
            for code, name in enumerate(self.failure_names)
            if code
        }
        return {
            **counts,
            "violations": self.violation_steps,
            "detections": kinds.count("adapt") + kinds.count("unresolved"),
            "adaptations": kinds.count("adapt"),
            "recoveries": kinds.count("recovered"),
            "mitigation_steps": self.mitigations,
            "controller_switches": self.switches,
            **{k: v for k, v in self.statistics.items() if k not in _BASE_KEYS},
            "first_violation_s": self.first_violation_s,
            "first_detection_s": detect,
            "first_adaptation_s": adapt,
            "failures_after_adaptation": self.failures_after(adapt),
            "controllers": sorted({d.controller for d in self.decisions if d.controller}),
        }


@dataclass(frozen=True)
class DeployResult:
    """Both arms and what was written.

    Attributes:
        baseline: The design-time controller, monitored but never adapted.
        save: The same fleet with the SAVE loop.
        metrics: The content of ``metrics.json``.
        timeline: The content of ``timeline.json``.
        files: Written files by role.
    """

    baseline: ArmResult = field(repr=False)
    save: ArmResult = field(repr=False)
    metrics: dict[str, Any]
    timeline: dict[str, Any] = field(repr=False)
    files: dict[str, str]


def run_arm(
    domain: Domain,
    scenario: DomainScenario,
    portfolio: Portfolio,
    odd: ODD,
    *,
    adapt: bool,
    seeds: int,
    seed: int,
    steps: int,
    perturbations: Sequence[Perturbation],
    config: RuntimeConfig,
    knowledge: Path,
    lookahead_s: float,
    progress: Callable[[int], None] | None,
    mitigation: str,
) -> ArmResult:
    """One arm: the domain's fleet stepped ``steps`` times, every episode observed by the loop.

    The SAVE arm (``adapt``) hands the fleet to the loop, which switches its controller and
    blocks situations; the baseline's fleet is never told anything (its loop only monitors,
    ``max_sinks`` 0), so it runs the design-time controller alone.
    """
    fleet = domain.fleet(
        scenario,
        portfolio.designs,
        portfolio.initial,
        episodes=seeds,
        seed=seed,
        perturbations=perturbations,
        mitigation=mitigation,
        odd=odd,
        lookahead_s=lookahead_s,
    )
    cfg = config if adapt else config.model_copy(update={"max_sinks": 0})
    twin = _twin(domain, scenario, portfolio, odd, cfg, seed) if adapt else None
    loop = MapeLoop.open(
        knowledge,
        model=portfolio.scgs[portfolio.initial],
        managed=fleet if adapt else RecordingSystem(),
        config=cfg,
        odd=odd,
        candidates=portfolio.scgs if adapt else None,
        controller=portfolio.initial,
        twin=twin,
    )
    names = domain.failure_names
    fail = np.zeros((steps, seeds), dtype=np.int8)
    lat = np.zeros(steps * seeds)
    decisions: list[Decision] = []
    violated = 0
    first_violation: float | None = None
    dt = float(scenario.time_step_s)
    observed = {a.name for a in odd.attributes} | {
        a.bins.observe for a in odd.attributes if a.bins is not None
    }  # the ODD is told only what it classifies (a domain may observe more)
    try:
        for t in range(steps):
            obs = fleet.step()
            if twin is not None:
                twin.observe(t * dt, obs)  # the world the Monitor saw (FleetStep.world)
            fail[t] = obs.failure
            columns = [(n, obs.values[n]) for n in domain.observations if n in observed]
            codes = obs.failure.tolist()
            step = [
                Observation(
                    seq=t * seeds + e + 1,
                    t=t * dt,
                    stream=e,
                    values={name: column[e].item() for name, column in columns},
                    failure=names[codes[e]] or None,
                )
                for e in range(seeds)
            ]
            # every ship's report of this step in one transaction (the same decisions as one
            # by one: MapeLoop.run_batch), one commit a step instead of one a ship
            for e, d in enumerate(loop.run_batch(step)):
                lat[t * seeds + e] = d.latency_s
                violated += bool(d.violated)
                if d.violated and first_violation is None:
                    first_violation = d.t
                if d.kind != "keep":
                    decisions.append(d)
            if progress is not None:
                progress(t + 1)
        sinks = loop.sinks.to_dict()
    finally:
        loop.close()
    stats = {**fleet.statistics(), **({"sinks": sinks} if adapt else {})}
    if twin is not None:
        stats["twin_simulations"] = twin.simulated
    return ArmResult(
        fail,
        tuple(decisions),
        violated,
        lat,
        int(stats["mitigation_steps"]),
        int(stats["controller_switches"]),
        mitigation if adapt else "none",
        first_violation,
        failure_names=tuple(names),
        statistics={k: v for k, v in stats.items() if k not in _BASE_KEYS},
        dt=dt,
    )


def _twin(
    domain: Domain,
    scenario: DomainScenario,
    portfolio: Portfolio,
    odd: ODD,
    config: RuntimeConfig,
    seed: int,
) -> Any:
    """The twin Plan gets its candidates from (``selection: twin``), else None."""
    if config.selection != "twin":
        return None
    from save_odd.domain.twin import Twin
    from save_odd.runtime import runtime_estimator

    model = portfolio.scgs[portfolio.initial]
    return Twin(
        domain,
        scenario,
        portfolio.designs,
        odd,
        runtime_estimator(model, config),
        n_states=model.n_states,
        episodes=config.twin_episodes,
        steps=config.twin_steps,
        seed=seed + 1,
        half_life_s=config.half_life_s,
    )


def run_deploy(
    domain: Domain,
    scenario: DomainScenario,
    portfolio: Portfolio,
    out_dir: str | Path,
    *,
    seeds: int = 20,
    seed: int | None = None,
    steps: int | None = None,
    perturbations: Sequence[Perturbation] | None = None,
    config: RuntimeConfig | None = None,
    lookahead_s: float = 10.0,
    progress: Callable[[str, int, int], None] | None = None,
    mitigation: str | None = None,
) -> DeployResult:
    """Run the baseline and SAVE on the same seeds and perturbations; write the run folder.

    The seeds are the parallel episodes of one vectorised simulation (same initial scenes in
    both arms). All episodes feed one shared knowledge base (fleet learning: one stream per
    episode, one controller for all), so a violation seen in one episode adapts every one.

    Args:
        domain: The scenario's domain.
        scenario: The deployment scenario.
        portfolio: The pre-deployment designs (:func:`load_portfolio` or :func:`auto_designs`).
        out_dir: The run folder (created).
        seeds: Parallel episodes.
        seed: Simulation seed (default: the scenario's).
        steps: Steps (default: the scenario's horizon).
        perturbations: Perturbations (default: :func:`deploy_perturbations`).
        config: Runtime configuration (default: :class:`RuntimeConfig` with the scenario's
            properties, else the runtime defaults).
        lookahead_s: How far ahead the blocked-situation check predicts.
        mitigation: What an episode whose predicted situation is blocked does (one of the
            domain's ``mitigations``; None: its ``default_mitigation``).
        progress: Called with ``(arm, steps done, steps)``.

    Returns:
        Both arms, the metrics and the timeline.
    """
    from save_odd.domain.timeline import build_timeline, plot_timeline
    from save_odd.runtime import DEFAULT_PROPERTIES

    if seeds < 1:
        raise ScenarioError(f"seeds must be >= 1, got {seeds}")
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ScenarioError(f"{out}: cannot create run folder ({exc.strerror})") from None
    for stale in ("knowledge.sqlite", "baseline.sqlite"):
        for suffix in ("", "-wal", "-shm"):
            (out / (stale + suffix)).unlink(missing_ok=True)
    action = check_mitigation(domain, mitigation or domain.default_mitigation)
    cfg = config or RuntimeConfig(properties=scenario.properties or DEFAULT_PROPERTIES)
    odd = ODD.from_yaml(scenario.odd_path())
    perts = (
        list(perturbations) if perturbations is not None else deploy_perturbations(domain, scenario)
    )
    n = scenario.steps if steps is None else int(steps)
    s = scenario.seed if seed is None else int(seed)
    started = time.perf_counter()
    arms: dict[str, ArmResult] = {}
    for arm, adapt, db in (
        ("baseline", False, "baseline.sqlite"),
        ("save", True, "knowledge.sqlite"),
    ):

        def tick(done: int, arm: str = arm) -> None:
            if progress is not None:
                progress(arm, done, n)

        arms[arm] = run_arm(
            domain,
            scenario,
            portfolio,
            odd,
            adapt=adapt,
            seeds=seeds,
            seed=s,
            steps=n,
            perturbations=perts,
            config=cfg,
            knowledge=out / db,
            lookahead_s=lookahead_s,
            progress=tick,
            mitigation=action,
        )
    wall = time.perf_counter() - started
    base, save = arms["baseline"], arms["save"]
    lat_ms = save.latencies_s * 1000.0
    metrics: dict[str, Any] = {
        "scenario": scenario.name,
        "domain": domain.name,
        "seeds": seeds,
        "seed": s,
        "steps": n,
        "perturbations": [p.spec() for p in perts],
        "initial_controller": portfolio.initial,
        "mitigation": action,
        "lookahead_s": lookahead_s,
        "config": json.loads(cfg.to_json()),
        "baseline": base.summary(),
        "save": save.summary(),
        "latency_ms": {f"p{q}": round(float(np.percentile(lat_ms, q)), 4) for q in (50, 90, 99)}
        | {"max": round(float(lat_ms.max()), 4), "iterations": int(lat_ms.size)},
        "wall_s": round(wall, 2),
    }
    timeline = build_timeline(
        base.failures,
        save.failures,
        base.decisions,
        save.decisions,
        dt=scenario.time_step_s,
        properties=cfg.properties,
        perturbations=[p.spec() for p in perts],
        failure_names=domain.failure_names,
    )
    from save_odd.runtime import Knowledge

    with Knowledge.open(
        out / "knowledge.sqlite",
        config=cfg,
        states=portfolio.scgs[portfolio.initial].states,
        n_situations=portfolio.scgs[portfolio.initial].n_situations,
        base_counts=np.zeros((1, 1)),
    ) as kb:
        kb.export_jsonl(out / "events.jsonl")
    files = {
        "events": str(out / "events.jsonl"),
        "knowledge": str(out / "knowledge.sqlite"),
        "baseline_knowledge": str(out / "baseline.sqlite"),
        "timeline": str(out / "timeline.json"),
        "figure": str(out / "timeline.png"),
        "metrics": str(out / "metrics.json"),
    }
    (out / "timeline.json").write_text(json.dumps(timeline, indent=2) + "\n", encoding="utf-8")
    plot_timeline(timeline, out / "timeline.png")
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    return DeployResult(base, save, metrics, timeline, files)
