"""Closing the loop on any domain: baseline vs SAVE on the same seeds and perturbations."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast, get_args

import numpy as np
from numpy.typing import NDArray

from save_odd.domain import defaults
from save_odd.domain.defaults import (
    AUTO_DESIGNS,
    AUTO_EPISODES,
    REPORT_FILE,
    design_name,
    resolve_properties,
    stress_worlds,
)
from save_odd.domain.defaults import portfolio as default_portfolio
from save_odd.domain.protocol import (
    Design,
    Domain,
    DomainScenario,
    FleetStep,
    ManagedFleet,
    Perturbation,
)
from save_odd.errors import ScenarioError
from save_odd.io.atomic import make_folder
from save_odd.io.json_input import read_json_file
from save_odd.odd import ODD
from save_odd.runtime import (
    Decision,
    MapeLoop,
    Observation,
    RecordingSystem,
    RuntimeConfig,
    SelectionMethod,
    SelectionRank,
)
from save_odd.scg import AugmentedSCG

__all__ = [
    "ARMS",
    "DEPLOY_DWELL_S",
    "DEPLOY_HALF_LIFE_S",
    "DEPLOY_RANK",
    "DEPLOY_SELECTION",
    "ArmResult",
    "ArmSetup",
    "DeployResult",
    "Portfolio",
    "auto_designs",
    "auto_summary",
    "cautious_design",
    "check_mitigation",
    "deploy_config",
    "deploy_metrics",
    "deploy_perturbations",
    "deploy_selection",
    "latency_summary",
    "load_portfolio",
    "run_arm",
    "run_deploy",
    "run_folder",
    "scenario_perturbations",
    "step_observations",
    "write_run",
]

_BASE_KEYS = ("mitigation_steps", "controller_switches")
"""What every :meth:`~save_odd.domain.protocol.ManagedFleet.statistics` has."""

ARMS: tuple[tuple[str, bool, str], ...] = (
    ("baseline", False, "baseline.sqlite"),
    ("save", True, "knowledge.sqlite"),
)
"""The two arms of a deployment: name, whether SAVE adapts, the knowledge base's file."""

DEPLOY_HALF_LIFE_S = 120.0
"""A deployment's half-life of online evidence, seconds of observation time."""

DEPLOY_SELECTION: SelectionMethod = "twin"
"""A deployment's selection method (``point``, ``robust``, ``twin``: :class:`RuntimeConfig`)
on a domain that names no ``default_selection`` of its own (:func:`deploy_selection`).
The twin judges every candidate on the same evidence (simulated in the world the Monitor saw);
``robust`` judges the one in force on the drifted world and the others on their design-time
data: on 20 replicates of the paper drift it had +0.18 failures per ship-episode against the
twin (docs/campaigns.md, "robust against twin selection")."""

DEPLOY_RANK: SelectionRank = "risk"
"""How a deployment ranks the admissible candidates (:attr:`RuntimeConfig.rank`): least risk
first. The paper's rule (least probability of leaving the ODD) chose, in a development
replicate of the paper drift, a design with twice the failures of another admissible one
(docs/campaigns.md, "After P"); with it and the 128-episode twin, SAVE had 23 %, 27 % and 22 %
fewer failures than the baseline in campaigns P2, R2 and R3 (each p < 0.01), at 11-17 % less
progress. ``efficient`` (the most efficient design within 25 % of the least risk) had the same
failures and 8 % more progress on one development seed; it is an option until its campaign
(protocol P4) has run."""

DEPLOY_WORLD_SHIFT: float | None = None
"""A deployment's world watch (:attr:`RuntimeConfig.world_shift`): off. Piloted at 0.5 with a
20 s half-life of the twin's world (dev seed 32, 8 x 20, P's drift, against the same seeds
without it): 24 failures against 19 (baseline 27), two replicates adapted at 0 s on a world
not yet seen enough, the first adaptation no earlier in the others, twice the time
(docs/campaigns.md, "After P2"). Left as an option, not a default."""

DEPLOY_RESELECT_SHIFT: float | None = None
"""A deployment's re-selection on a changed world (:attr:`RuntimeConfig.reselect_shift`): off.
Piloted at 0.25 with a 30 s half-life of the twin's world (dev seed 32, 8 x 20, P's drift): the
first adaptation 5-10 s after the drift, but 20 failures against 19 without it, 3-6 switches a
replicate, 2.8 times the time (docs/campaigns.md, "After S1b"). Left as an option."""

DEPLOY_WORLD_HALF_LIFE_S: float | None = None
"""Half-life of a deployment twin's world means (None: the evidence's, ``half_life_s``)."""

DEPLOY_DWELL_S = 60.0
"""A deployment's controller dwell (:attr:`RuntimeConfig.dwell_s`): a fleet shares one
controller, and without a dwell ships in different situations switched it to and fro every
step (hundreds of switches in a 600 s replicate)."""


@dataclass(frozen=True)
class Portfolio:
    """The pre-deployment designs: their controllers, SCGs and the design-time choice.

    Attributes:
        designs: Controller of each design, by name (``design_00``...).
        scgs: Learned augmented SCG of each design, by name.
        initial: The design-time controller: the first safe design (else the first).
        folder: Where the designs were read from.
        efficiency: Progress per hour of each design in its study (the report's
            ``efficiency``; a design without one is absent).
    """

    designs: Mapping[str, Design]
    scgs: Mapping[str, AugmentedSCG] = field(repr=False)
    initial: str
    folder: Path
    efficiency: Mapping[str, float] = field(default_factory=dict)


def load_portfolio(domain: Domain, folder: str | Path) -> Portfolio:
    """Read a ``save-odd design`` folder (``report.json`` and one SCG JSON per design).

    Raises:
        ScenarioError: The folder or its report is missing or unreadable, or a design is
            not one of ``domain``'s.
    """
    root = Path(folder)
    report = root / REPORT_FILE
    if not root.is_dir():
        raise ScenarioError(
            f"{root}: designs folder does not exist (run `save-odd design` or use --designs auto)"
        )
    if not report.is_file():
        raise ScenarioError(f"{root}: no {REPORT_FILE} (not a `save-odd design` folder)")
    try:
        data = read_json_file(report, what="design report", error=ScenarioError)
        rows = data["designs"]
    except (ValueError, KeyError, TypeError) as exc:
        raise ScenarioError(f"{report}: unreadable design report ({exc})") from None
    if not rows:
        raise ScenarioError(f"{report}: the report lists no designs")
    designs: dict[str, Design] = {}
    scgs: dict[str, AugmentedSCG] = {}
    efficiency: dict[str, float] = {}
    initial: str | None = None
    for row in rows:
        name = design_name(int(row["index"]))
        try:
            designs[name] = domain.parse_design(str(row["controller"]))
        except ScenarioError as exc:
            raise ScenarioError(f"{report}: {name} is no {domain.name} design ({exc})") from None
        scgs[name] = AugmentedSCG.load(root / str(row["scg"]))
        value = row.get("efficiency")
        if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
            efficiency[name] = float(value)
        if initial is None and row.get("safe"):
            initial = name
    chosen = data.get("design_time") if isinstance(data, dict) else None
    if isinstance(chosen, int) and design_name(chosen) in designs:
        initial = design_name(chosen)  # the study's choice: the most efficient safe design
    return Portfolio(designs, scgs, initial or next(iter(designs)), root, efficiency)


def cautious_design(portfolio: Portfolio, properties: Sequence[str]) -> str:
    """The portfolio's most cautious safe design (:func:`~save_odd.analysis.most_cautious`)."""
    from save_odd.analysis import most_cautious

    return most_cautious(portfolio.scgs, list(properties))


def auto_designs(
    domain: Domain,
    scenario: DomainScenario,
    out_dir: str | Path,
    *,
    n_designs: int | None = None,
    episodes: int = AUTO_EPISODES,
    seed: int = 0,
    properties: Sequence[str] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Portfolio:
    """Run the pre-deployment design study (the scenario without perturbations).

    The designs are the domain's :func:`~save_odd.domain.defaults.portfolio` (``n_designs``
    given, or a domain without one: that many sampled, by default
    :data:`~save_odd.domain.defaults.AUTO_DESIGNS`), each also simulated in the domain's held-out
    :func:`~save_odd.domain.defaults.stress_worlds`; the design-time controller is the most
    efficient safe design, else the least-violating one
    (:func:`~save_odd.domain.study.design_time_choice`).
    ``properties`` default to the scenario's own (``properties:`` in its YAML), else the
    domain's (:func:`~save_odd.domain.defaults.resolve_properties`).

    Args:
        domain: The scenario's domain.
        scenario: The deployment scenario (its perturbations are dropped for the study).
        out_dir: Folder for the designs.
        n_designs: Sample this many designs instead of the portfolio (None: the portfolio).
        episodes: Simulated episodes per design and world.
        seed: Seed of the study.
        properties: Properties checked (default: the scenario's, else the domain's).
        progress: Called with ``(design index, episode-steps simulated in it)``.

    Returns:
        The portfolio read back from ``out_dir``.
    """
    from save_odd.domain.study import run_designs

    labels = default_portfolio(domain) if n_designs is None else ()
    run_designs(
        domain,
        scenario.without_perturbations(),
        n_designs=AUTO_DESIGNS if n_designs is None else n_designs,
        seed=seed,
        episodes=episodes,
        out_dir=out_dir,
        properties=resolve_properties(domain, scenario, properties),
        designs=[domain.parse_design(t) for t in labels] if labels else None,
        stress=stress_worlds(domain),
        progress=progress,
    )
    return load_portfolio(domain, out_dir)


def auto_summary(domain: Domain) -> str:
    """What :func:`auto_designs` studies, in words (a progress line).

    >>> class D: portfolio = ("a", "b"); stress_worlds = (("x",),)
    >>> auto_summary(D())
    '2 designs x 16 episodes, in 2 worlds'
    """
    labels = default_portfolio(domain)
    n = len(labels) if labels else AUTO_DESIGNS
    worlds = 1 + len(stress_worlds(domain))
    return f"{n} designs x {AUTO_EPISODES} episodes, in {worlds} world{'s' if worlds > 1 else ''}"


def scenario_perturbations(
    domain: Domain, scenario: DomainScenario, specs: Sequence[str] = ()
) -> list[Perturbation]:
    """The scenario's perturbations, then those of ``specs`` (``--perturb``), in order.

    Raises:
        ScenarioError: A perturbation of ``specs`` starts at or after the horizon.
    """
    extra = [domain.parse_perturbation(s) for s in specs]
    horizon = scenario.steps * scenario.time_step_s
    for text, p in zip(specs, extra, strict=True):
        at = getattr(p, "at_s", None)
        if at is not None and at >= horizon:
            raise ScenarioError(
                f"--perturb {text}: starts at {at:g} s, not before the horizon of "
                f"{horizon:g} s: it would never act"
            )
    return [*scenario.perturbation_list(), *extra]


def deploy_perturbations(
    domain: Domain, scenario: DomainScenario, specs: Sequence[str] = ()
) -> list[Perturbation]:
    """:func:`scenario_perturbations`; the domain's defaults when there are none."""
    perts = scenario_perturbations(domain, scenario, specs)
    return perts or [domain.parse_perturbation(s) for s in domain.default_perturbations]


def deploy_selection(domain: object, given: str | None = None) -> SelectionMethod:
    """How a deployment judges candidates: ``given``, else the domain's own, else the default.

    The domain's own is its ``default_selection`` (driving's:
    :data:`~save_odd.domain.defaults.DRIVING_SELECTION`), the default :data:`DEPLOY_SELECTION`.

    Raises:
        ScenarioError: The selection is not one of :data:`~save_odd.runtime.SelectionMethod`.
    """
    value = given if given is not None else getattr(domain, "default_selection", DEPLOY_SELECTION)
    if value not in get_args(SelectionMethod):
        raise ScenarioError(
            f"selection must be one of {', '.join(get_args(SelectionMethod))}, got {value!r}"
        )
    return cast(SelectionMethod, value)


def deploy_config(
    domain: Domain,
    scenario: DomainScenario,
    *,
    properties: Sequence[str] | None = None,
    forgetting: float | None = None,
    max_sinks: int | None = None,
    check_every: float | None = None,
    half_life_s: float | None = DEPLOY_HALF_LIFE_S,
    selection: SelectionMethod | None = None,
    rank: SelectionRank = DEPLOY_RANK,
    twin_episodes: int | None = None,
) -> RuntimeConfig:
    """The SAVE arm's runtime configuration: the given options over the runtime's defaults.

    The properties are ``properties``, else the scenario's, else the domain's
    (:func:`~save_odd.domain.defaults.resolve_properties`); ``deploy``, ``serve`` and the
    campaigns build their loops from this one rule. The model is
    checked once per ``check_every`` seconds of observation time, by default the scenario's
    time step: every episode of a fleet reports at each step, and one check per step serves
    them all (a failure or an adaptation is checked at once; 0 checks after every observation).
    Evidence is forgotten with ``half_life_s`` (None: per transition, ``forgetting``), and
    candidates are judged by ``selection`` (None: :func:`deploy_selection`) and ranked by
    ``rank``; a switched controller is kept
    :data:`DEPLOY_DWELL_S` seconds at least. The world watch follows
    :data:`DEPLOY_WORLD_SHIFT` (off: piloted, it did not help). ``twin_episodes`` sets the
    twin's episodes per candidate and world (None: :attr:`RuntimeConfig.twin_episodes`).
    """
    selection = deploy_selection(domain, selection)
    updates: dict[str, object] = {
        "dwell_s": DEPLOY_DWELL_S,
        "check_every": scenario.time_step_s if check_every is None else check_every,
        "properties": resolve_properties(domain, scenario, properties),
        "half_life_s": half_life_s,
        "selection": selection,
        "rank": rank,
        "world_shift": DEPLOY_WORLD_SHIFT if selection == "twin" else None,
        "reselect_shift": DEPLOY_RESELECT_SHIFT if selection == "twin" else None,
        "world_half_life_s": DEPLOY_WORLD_HALF_LIFE_S,
    }
    if forgetting is not None:
        updates["forgetting"] = forgetting
    if max_sinks is not None:
        updates["max_sinks"] = max_sinks
    if twin_episodes is not None:
        updates["twin_episodes"] = twin_episodes
    return RuntimeConfig.model_validate(updates)


def check_mitigation(domain: Domain, mitigation: str, *, option: str | None = None) -> str:
    """``mitigation`` if ``domain`` has it (:func:`~save_odd.domain.defaults.check_mitigation`)."""
    return defaults.check_mitigation(
        domain.mitigations, mitigation, domain=domain.name, option=option
    )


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


@dataclass(frozen=True)
class ArmSetup:
    """What both arms of a deployment share.

    Attributes:
        seeds: Parallel episodes.
        seed: Simulation seed (the same initial scenes in both arms).
        steps: Steps simulated.
        perturbations: The perturbations.
        config: The runtime configuration of the SAVE arm (the baseline's blocks nothing).
        lookahead_s: How far ahead the fleet's blocked-situation check predicts.
        mitigation: What an episode heading into a blocked situation does.
    """

    seeds: int
    seed: int
    steps: int
    perturbations: tuple[Perturbation, ...]
    config: RuntimeConfig
    lookahead_s: float
    mitigation: str


def run_arm(
    domain: Domain,
    scenario: DomainScenario,
    portfolio: Portfolio,
    odd: ODD,
    setup: ArmSetup,
    *,
    adapt: bool,
    knowledge: Path,
    progress: Callable[[int], None] | None = None,
) -> ArmResult:
    """One arm: the domain's fleet stepped ``steps`` times, every episode observed by the loop.

    The SAVE arm (``adapt``) hands the fleet to the loop, which switches its controller and
    blocks situations; the baseline's fleet is never told anything (its loop only monitors,
    ``max_sinks`` 0), so it runs the design-time controller alone.
    """
    seeds, steps, mitigation = setup.seeds, setup.steps, setup.mitigation
    # the arm's fleet, its loop (the SAVE arm's manages the fleet) and its twin (or None)
    fleet = domain.fleet(
        scenario,
        portfolio.designs,
        portfolio.initial,
        episodes=seeds,
        seed=setup.seed,
        perturbations=setup.perturbations,
        mitigation=mitigation,
        odd=odd,
        lookahead_s=setup.lookahead_s,
    )
    cfg = setup.config if adapt else setup.config.model_copy(update={"max_sinks": 0})
    twin = _twin(domain, scenario, portfolio, odd, cfg, setup.seed) if adapt else None
    loop = _arm_loop(knowledge, portfolio, fleet if adapt else None, cfg, odd, twin)
    names = domain.failure_names
    fail = np.zeros((steps, seeds), dtype=np.int8)
    lat = np.zeros(steps * seeds)
    decisions: list[Decision] = []
    violated = 0
    first_violation: float | None = None
    dt = float(scenario.time_step_s)
    observed = _classified(odd)  # the ODD is told only what it classifies
    in_force: list[str] = []  # the controller driving every step (the loop's, before the step)
    try:
        for t in range(steps):
            in_force.append(loop.knowledge.state.controller or "")
            obs = fleet.step()
            if twin is not None:
                twin.observe(t * dt, obs)  # the world the Monitor saw (FleetStep.world)
            fail[t] = obs.failure
            # every ship's report of this step in one transaction (the same decisions as one
            # by one: MapeLoop.run_batch), one commit a step instead of one a ship
            for e, d in enumerate(loop.run_batch(step_observations(domain, obs, t, dt, observed))):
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
    stats |= _loop_statistics(loop, twin)
    stats["in_force"] = controller_record(in_force, fail)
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


def _arm_loop(
    knowledge: Path,
    portfolio: Portfolio,
    fleet: ManagedFleet | None,
    config: RuntimeConfig,
    odd: ODD,
    twin: Any,
) -> MapeLoop:
    """An arm's loop: managing ``fleet`` with the portfolio's candidates (None: watching)."""
    return MapeLoop.open(
        knowledge,
        model=portfolio.scgs[portfolio.initial],
        managed=fleet if fleet is not None else RecordingSystem(),
        config=config,
        odd=odd,
        candidates=portfolio.scgs if fleet is not None else None,
        controller=portfolio.initial,
        twin=twin,
        efficiency=portfolio.efficiency,
    )


def _classified(odd: ODD) -> set[str]:
    """The quantities ``odd`` classifies: its attributes and what their bins observe.

    A domain may observe more; a deployment tells the ODD only these.
    """
    return {a.name for a in odd.attributes} | {
        a.bins.observe for a in odd.attributes if a.bins is not None
    }


def _loop_statistics(loop: MapeLoop, twin: Any) -> dict[str, Any]:
    """What the twin simulated and the world watch judged, where the arm had them."""
    out: dict[str, Any] = {}
    if twin is not None:
        out["twin_simulations"] = twin.simulated
    if loop.watch is not None:
        out["world_judgements"] = loop.watch.judgements
    return out


def controller_record(in_force: Sequence[str], failures: NDArray[np.int8]) -> dict[str, Any]:
    """Steps each controller drove and the failures in those steps (all episodes together).

    ``in_force[t]`` is the controller driving step ``t`` (``""``: the loop had none). What a
    campaign reports per replicate: which designs SAVE ran, and how safe each was meanwhile.

    >>> controller_record(["a", "b", "b"], np.array([[1], [0], [2]], dtype=np.int8))
    {'a': {'steps': 1, 'failures': 1}, 'b': {'steps': 2, 'failures': 1}}
    """
    out: dict[str, dict[str, int]] = {}
    for t, name in enumerate(in_force):
        row = out.setdefault(name, {"steps": 0, "failures": 0})
        row["steps"] += 1
        row["failures"] += int((failures[t] > 0).sum())
    return {k: out[k] for k in sorted(out)}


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
        half_life_s=config.twin_half_life_s,
    )


def step_observations(
    domain: Domain, obs: FleetStep, t: int, dt: float, observed: Collection[str] | None = None
) -> list[Observation]:
    """Every episode's report of step ``t``: one stream an episode, sequence numbers in order.

    ``observed``: the quantities the ODD classifies (None: all the domain's); the loop is told
    only those, since a domain may observe more than a given ODD reads.
    """
    names = domain.failure_names
    n = len(obs.failure)
    columns = [
        (name, obs.values[name])
        for name in domain.observations
        if observed is None or name in observed
    ]
    codes = obs.failure.tolist()
    return [
        Observation(
            seq=t * n + e + 1,
            t=t * dt,
            stream=e,
            values={name: column[e].item() for name, column in columns},
            failure=names[codes[e]] or None,
        )
        for e in range(n)
    ]


def run_folder(out_dir: str | Path) -> Path:
    """The run folder, created, without the knowledge bases of an earlier run."""
    out = make_folder(out_dir, what="run folder")
    for stale in ("knowledge.sqlite", "baseline.sqlite"):
        for suffix in ("", "-wal", "-shm"):
            (out / (stale + suffix)).unlink(missing_ok=True)
    return out


def latency_summary(latencies_s: NDArray[np.float64]) -> dict[str, float | int]:
    """Percentiles 50, 90, 99 and the maximum of the loop's latencies (ms), and their count."""
    lat_ms = latencies_s * 1000.0
    return {f"p{q}": round(float(np.percentile(lat_ms, q)), 4) for q in (50, 90, 99)} | {
        "max": round(float(lat_ms.max()), 4),
        "iterations": int(lat_ms.size),
    }


def write_run(
    out: Path,
    config: RuntimeConfig,
    portfolio: Portfolio,
    metrics: Mapping[str, Any],
    timeline: Mapping[str, Any],
) -> dict[str, str]:
    """Write the run folder's events, timeline (JSON and figure) and metrics; their paths."""
    from save_odd.domain.timeline import plot_timeline
    from save_odd.runtime import Knowledge

    initial = portfolio.scgs[portfolio.initial]
    with Knowledge.open(
        out / "knowledge.sqlite",
        config=config,
        states=initial.states,
        n_situations=initial.n_situations,
        base_counts=np.zeros((1, 1)),
    ) as kb:
        kb.export_jsonl(out / "events.jsonl")
    (out / "timeline.json").write_text(json.dumps(timeline, indent=2) + "\n", encoding="utf-8")
    plot_timeline(timeline, out / "timeline.png")
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    return {
        "events": str(out / "events.jsonl"),
        "knowledge": str(out / "knowledge.sqlite"),
        "baseline_knowledge": str(out / "baseline.sqlite"),
        "timeline": str(out / "timeline.json"),
        "figure": str(out / "timeline.png"),
        "metrics": str(out / "metrics.json"),
    }


def deploy_metrics(
    domain: Domain,
    scenario: DomainScenario,
    portfolio: Portfolio,
    setup: ArmSetup,
    baseline: ArmResult,
    save: ArmResult,
    *,
    wall_s: float,
) -> dict[str, Any]:
    """The content of ``metrics.json``: the run's setup and both arms' summaries."""
    return {
        "scenario": scenario.name,
        "domain": domain.name,
        "seeds": setup.seeds,
        "seed": setup.seed,
        "steps": setup.steps,
        "perturbations": [p.spec() for p in setup.perturbations],
        "initial_controller": portfolio.initial,
        "mitigation": setup.mitigation,
        "lookahead_s": setup.lookahead_s,
        "config": json.loads(setup.config.to_json()),
        "baseline": baseline.summary(),
        "save": save.summary(),
        "latency_ms": latency_summary(save.latencies_s),
        "wall_s": round(wall_s, 2),
    }


def _arm_progress(
    progress: Callable[[str, int, int], None] | None, arm: str, steps: int
) -> Callable[[int], None] | None:
    """``progress`` of one arm as the steps-done callback :func:`run_arm` takes."""
    if progress is None:
        return None
    return lambda done: progress(arm, done, steps)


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
    lookahead_s: float | None = None,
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
        config: Runtime configuration (default: :class:`RuntimeConfig` with the properties of
            :func:`~save_odd.domain.defaults.resolve_properties`).
        lookahead_s: How far ahead the blocked-situation check predicts (None: the domain's,
            :func:`~save_odd.domain.defaults.lookahead_s`).
        mitigation: What an episode whose predicted situation is blocked does (one of the
            domain's ``mitigations``; None: its ``default_mitigation``).
        progress: Called with ``(arm, steps done, steps)``.

    Returns:
        Both arms, the metrics and the timeline.
    """
    from save_odd.domain.timeline import build_timeline

    if seeds < 1:
        raise ScenarioError(f"seeds must be >= 1, got {seeds}")
    out = run_folder(out_dir)
    action = check_mitigation(domain, mitigation or domain.default_mitigation)
    ahead = defaults.lookahead_s(domain, lookahead_s)
    cfg = config or RuntimeConfig(properties=resolve_properties(domain, scenario))
    odd = ODD.from_yaml(scenario.odd_path())
    perts = (
        list(perturbations) if perturbations is not None else deploy_perturbations(domain, scenario)
    )
    n = scenario.steps if steps is None else defaults.check_steps(scenario, int(steps))
    s = scenario.seed if seed is None else int(seed)
    started = time.perf_counter()
    setup = ArmSetup(seeds, s, n, tuple(perts), cfg, ahead, action)
    arms = {
        arm: run_arm(
            *(domain, scenario, portfolio, odd, setup),
            adapt=adapt,
            knowledge=out / db,
            progress=_arm_progress(progress, arm, n),
        )
        for arm, adapt, db in ARMS
    }
    wall = time.perf_counter() - started
    base, save = arms["baseline"], arms["save"]
    specs = [p.spec() for p in perts]
    metrics = deploy_metrics(domain, scenario, portfolio, setup, base, save, wall_s=wall)
    timeline = build_timeline(
        *(base.failures, save.failures, base.decisions, save.decisions),
        dt=scenario.time_step_s,
        properties=cfg.properties,
        perturbations=specs,
        failure_names=domain.failure_names,
    )
    files = write_run(out, cfg, portfolio, metrics, timeline)
    return DeployResult(base, save, metrics, timeline, files)
