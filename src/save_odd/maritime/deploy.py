"""Closing the loop in the case study: baseline vs SAVE on the same seeds and perturbations."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign, parse_controller
from save_odd.maritime.geometry import mass_view
from save_odd.maritime.manoeuvres import CONTROLLER, MANOEUVRES
from save_odd.maritime.mitigation import CANDIDATES, Hysteresis, PolicyState, choose, predict
from save_odd.maritime.perturbations import DEFAULT_PERTURBATIONS, Perturbation, parse_perturbation
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.simulator import MITIGATIONS, MaritimeSim, Mitigation
from save_odd.odd import ODD
from save_odd.runtime import Decision, MapeLoop, Observation, RecordingSystem, RuntimeConfig
from save_odd.scg import AugmentedSCG

__all__ = [
    "DEFAULT_MITIGATION",
    "DEPLOY_MITIGATIONS",
    "PREDICTIVE",
    "ArmResult",
    "DeployResult",
    "FleetSystem",
    "Portfolio",
    "auto_designs",
    "deploy_config",
    "deploy_perturbations",
    "load_portfolio",
    "predicted_situations",
    "run_deploy",
]

PREDICTIVE = "predictive"
"""The predictive mitigation (:mod:`save_odd.maritime.mitigation`): every step, each candidate
manoeuvre is rolled forward with the simulator over the look-ahead, and the MASS takes the
first that keeps it out of the blocked situations (the minimal-risk crash stop when none
does), with hysteresis."""

DEPLOY_MITIGATIONS: tuple[str, ...] = ("controller", *MITIGATIONS, PREDICTIVE)
"""What a MASS does when the situation predicted ahead is blocked: ``controller`` nothing more
than the selected controller (it steers the ship), one of the simulator's
:data:`~save_odd.maritime.simulator.MITIGATIONS` (``crash-stop``, ``slow-down``,
``starboard``) whenever the situation predicted on straight courses is blocked, or
:data:`PREDICTIVE`."""

DEFAULT_MITIGATION = "slow-down"
"""The default mitigation: among the fewest failures in every comparison measured, the
predictive one included (docs/maritime.md has what each one does to f1 and f2)."""


@dataclass(frozen=True)
class Portfolio:
    """The pre-deployment designs: their controllers, SCGs and the design-time choice.

    Attributes:
        designs: Controller of each design, by name (``design_00``...).
        scgs: Learned augmented SCG of each design, by name.
        initial: The design-time controller: the first safe design (else the first).
        folder: Where the designs were read from.
    """

    designs: Mapping[str, ControllerDesign]
    scgs: Mapping[str, AugmentedSCG] = field(repr=False)
    initial: str
    folder: Path


def load_portfolio(folder: str | Path) -> Portfolio:
    """Read a ``save-odd design`` folder (``report.json`` and one SCG JSON per design).

    Raises:
        ScenarioError: The folder or its report is missing or unreadable.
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
    designs: dict[str, ControllerDesign] = {}
    scgs: dict[str, AugmentedSCG] = {}
    initial: str | None = None
    for row in rows:
        name = f"design_{int(row['index']):02d}"
        designs[name] = parse_controller(str(row["controller"]))
        scgs[name] = AugmentedSCG.load(root / str(row["scg"]))
        if initial is None and row.get("safe"):
            initial = name
    return Portfolio(designs, scgs, initial or next(iter(designs)), root)


def auto_designs(
    scenario: Scenario,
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
        scenario: The deployment scenario (its perturbations are dropped for the study).
        out_dir: Folder for the designs.
        n_designs: Sampled designs.
        episodes: Simulated episodes per design.
        seed: Seed of the study.
        properties: Properties checked (default: the scenario's, else the runtime defaults).

    Returns:
        The portfolio read back from ``out_dir``.
    """
    from save_odd.maritime.designs import run_designs
    from save_odd.runtime import DEFAULT_PROPERTIES

    pre = scenario.model_copy(update={"perturbations": ()})
    run_designs(
        pre,
        n_designs=n_designs,
        seed=seed,
        episodes=episodes,
        out_dir=out_dir,
        properties=tuple(properties or scenario.properties or DEFAULT_PROPERTIES),
    )
    return load_portfolio(out_dir)


def deploy_perturbations(scenario: Scenario, specs: Sequence[str] = ()) -> list[Perturbation]:
    """The scenario's perturbations plus ``specs``; :data:`DEFAULT_PERTURBATIONS` when none."""
    perts = scenario.perturbation_list() + [parse_perturbation(s) for s in specs]
    return perts or [parse_perturbation(s) for s in DEFAULT_PERTURBATIONS]


def deploy_config(
    scenario: Scenario,
    *,
    properties: Sequence[str] | None = None,
    forgetting: float | None = None,
    max_sinks: int | None = None,
    check_every: float | None = None,
) -> RuntimeConfig:
    """The SAVE arm's runtime configuration: the given options over the runtime's defaults.

    The properties are ``properties``, else the scenario's, else the runtime's default (the
    authors'); ``deploy`` and ``serve`` build their loops from this one rule. The model is
    checked once per ``check_every`` seconds of observation time, by default the scenario's
    time step: every ship of a fleet reports at each step, and one check per step serves them
    all (a failure or an adaptation is checked at once; 0 checks after every observation).
    """
    updates: dict[str, object] = {
        "check_every": scenario.time_step_s if check_every is None else check_every
    }
    if properties or scenario.properties:
        updates["properties"] = tuple(properties or scenario.properties)
    if forgetting is not None:
        updates["forgetting"] = forgetting
    if max_sinks is not None:
        updates["max_sinks"] = max_sinks
    return RuntimeConfig.model_validate(updates)


class FleetSystem:
    """The managed system: the MASS of every episode, told controller and blocked situations.

    A blocked situation must not be entered: :meth:`mitigation` says, per episode, whether
    the situation predicted ``lookahead_s`` ahead is blocked, and the MASS then carries out
    ``action`` (:data:`DEPLOY_MITIGATIONS`; with ``controller`` the selected controller alone
    steers it, and no episode is told to mitigate). With :data:`PREDICTIVE` it says which
    episodes carry out a manoeuvre other than their controller's, chosen by
    :func:`~save_odd.maritime.mitigation.choose` from a prediction over ``lookahead_s``.

    Attributes:
        manoeuvre_steps: Steps (summed over episodes) spent in each manoeuvre other than the
            controller alone.
        manoeuvre_changes: Times (summed over episodes) the manoeuvre changed.
    """

    def __init__(
        self,
        sim: MaritimeSim,
        designs: Mapping[str, ControllerDesign],
        action: str = DEFAULT_MITIGATION,
    ) -> None:
        if action not in DEPLOY_MITIGATIONS:
            known = ", ".join(DEPLOY_MITIGATIONS)
            raise ScenarioError(f"unknown mitigation {action!r} (known: {known})")
        self.action = action
        self.sim = sim
        self.designs = dict(designs)
        self.controller: str | None = None
        self.blocked: tuple[str, ...] = ()
        self.switches = 0
        self.hysteresis = Hysteresis()
        self.policy = PolicyState.initial(sim.n_episodes)
        self.manoeuvre_steps: dict[str, int] = {}
        self.manoeuvre_changes = 0

    def apply(self, controller: str | None, blocked_situations: tuple[str, ...]) -> None:
        """Switch every MASS to ``controller`` (effective next step) and block situations."""
        if controller is not None and controller != self.controller:
            self.sim.set_controller(self.designs[controller])
            self.switches += 1
        self.controller = controller if controller is not None else self.controller
        self.blocked = tuple(blocked_situations)

    def mitigation(self, odd: ODD, lookahead_s: float) -> NDArray[np.bool_]:
        """Episodes whose predicted situation is blocked (none with the ``controller`` action)."""
        if self.action == PREDICTIVE:
            return self._predictive(odd, lookahead_s)
        if not self.blocked or self.action == "controller":
            return np.zeros(self.sim.n_episodes, dtype=bool)
        ids = np.array([s.id for s in odd.situations] + [""], dtype=object)
        predicted = ids[predicted_situations(self.sim, odd, lookahead_s)]
        return np.isin(predicted, list(self.blocked))

    def _predictive(self, odd: ODD, lookahead_s: float) -> NDArray[np.bool_]:
        sim = self.sim
        if not self.blocked:
            new = PolicyState.initial(sim.n_episodes)  # nothing to keep out of
        else:
            steps = max(1, round(lookahead_s / sim.dt))
            blocked = np.isin([s.id for s in odd.situations], list(self.blocked))
            pred = predict(sim, odd, CANDIDATES, steps)
            now, hy = sim.t * sim.dt, self.hysteresis
            new = choose(pred, blocked, self.policy, now_s=now, dt=sim.dt, hysteresis=hy)
        self.manoeuvre_changes += int((new.action != self.policy.action).sum())
        self.policy = new
        codes, counts = np.unique(new.action[new.action != CONTROLLER], return_counts=True)
        for code, count in zip(codes, counts, strict=True):
            name = MANOEUVRES[int(code)]
            self.manoeuvre_steps[name] = self.manoeuvre_steps.get(name, 0) + int(count)
        told: NDArray[np.bool_] = new.action != CONTROLLER
        return told

    def step(self, mitigate: NDArray[np.bool_] | None) -> Any:
        """Advance the simulation, the ``mitigate`` episodes carrying out the mitigation."""
        if self.action == PREDICTIVE:
            codes = None if mitigate is None else np.where(mitigate, self.policy.action, CONTROLLER)
            obs = self.sim.step(manoeuvre=codes)
            failed = obs.failure > 0
            if failed.any():  # a new scene: nothing under way in it
                fresh = PolicyState.initial(self.sim.n_episodes)
                self.policy = PolicyState(
                    np.where(failed, fresh.action, self.policy.action).astype(np.int8),
                    np.where(failed, fresh.since_s, self.policy.since_s),
                    np.where(failed, fresh.clear_s, self.policy.clear_s),
                )
            return obs
        if mitigate is None or self.action == "controller":
            return self.sim.step(mitigate if mitigate is not None and mitigate.any() else None)
        return self.sim.step(mitigate, action=cast(Mitigation, self.action))


def predicted_situations(sim: MaritimeSim, odd: ODD, lookahead_s: float) -> NDArray[np.int64]:
    """Each episode's situation index ``lookahead_s`` ahead on straight courses (-1: outside)."""
    dx, dy = np.sin(sim.h) * sim.s * lookahead_s, np.cos(sim.h) * sim.s * lookahead_s
    moving = sim.active
    view = mass_view(
        np.where(moving, sim.x + dx, sim.x),
        np.where(moving, sim.y + dy, sim.y),
        sim.h,
        sim.s,
        sim.length,
        sim.active,
        is_a=sim.table.is_a,
        goal=sim.goal,
        weights=np.zeros((sim.n_episodes, 3)),
        mass=sim.scenario.mass,
        thresholds=sim.scenario.thresholds,
        step=sim.t,
    )
    obs = view.obs
    cols = {"count_a": obs.count_a, "count_b": obs.count_b, "ttc_s": obs.ttc_s}
    return odd.classify_columns(cols).index


@dataclass(frozen=True)
class ArmResult:
    """One arm (baseline or SAVE) of the deployment.

    Attributes:
        failures: ``(steps, episodes)`` failure codes (0 none, 1 f1, 2 f2).
        decisions: The loop's decisions other than ``keep``.
        violation_steps: Observations whose current situation's model violated a property.
        latencies_s: Wall time of every loop iteration.
        mitigations: Steps (summed over episodes) the MASS carried out the mitigation to avoid
            a blocked situation.
        switches: Controller switches.
        mitigation: The mitigation action (:data:`DEPLOY_MITIGATIONS`).
        first_violation_s: When a property was first violated.
        manoeuvre_steps: Steps (summed over episodes) in each manoeuvre of the predictive
            mitigation other than the controller alone.
        manoeuvre_changes: Manoeuvre changes (summed over episodes) of the predictive
            mitigation.
    """

    failures: NDArray[np.int8] = field(repr=False)
    decisions: tuple[Decision, ...] = field(repr=False)
    violation_steps: int
    latencies_s: NDArray[np.float64] = field(repr=False)
    mitigations: int
    switches: int
    mitigation: str = DEFAULT_MITIGATION
    first_violation_s: float | None = None
    manoeuvre_steps: Mapping[str, int] = field(default_factory=dict)
    manoeuvre_changes: int = 0

    def summary(self) -> dict[str, Any]:
        """``{"f1", "f2", "violations", ...}`` summed over the seeds, and first times."""
        kinds = [d.kind for d in self.decisions]
        detect = next((d.t for d in self.decisions if d.kind in ("adapt", "unresolved")), None)
        adapt = next((d.t for d in self.decisions if d.kind == "adapt"), None)
        return {
            "f1": int((self.failures == 1).sum()),
            "f2": int((self.failures == 2).sum()),
            "violations": self.violation_steps,
            "detections": kinds.count("adapt") + kinds.count("unresolved"),
            "adaptations": kinds.count("adapt"),
            "recoveries": kinds.count("recovered"),
            "mitigation_steps": self.mitigations,
            "controller_switches": self.switches,
            "manoeuvre_steps": dict(sorted(self.manoeuvre_steps.items())),
            "manoeuvre_changes": self.manoeuvre_changes,
            "first_violation_s": self.first_violation_s,
            "first_detection_s": detect,
            "first_adaptation_s": adapt,
            "controllers": sorted({d.controller for d in self.decisions if d.controller}),
        }


@dataclass(frozen=True)
class DeployResult:
    """Both arms and what was written.

    Attributes:
        baseline: The design-time controller, monitored but never adapted.
        save: The same ship with the SAVE loop.
        metrics: The content of ``metrics.json``.
        timeline: The content of ``timeline.json``.
        files: Written files by role.
    """

    baseline: ArmResult = field(repr=False)
    save: ArmResult = field(repr=False)
    metrics: dict[str, Any]
    timeline: dict[str, Any] = field(repr=False)
    files: dict[str, str]


def _run_arm(
    scenario: Scenario,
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
    mitigation: str = DEFAULT_MITIGATION,
) -> ArmResult:
    design = portfolio.designs[portfolio.initial]
    sim = MaritimeSim(scenario, design, seeds, seed, perturbations=perturbations)
    fleet = FleetSystem(sim, portfolio.designs, mitigation)
    fleet.controller = portfolio.initial
    cfg = config if adapt else config.model_copy(update={"max_sinks": 0})
    loop = MapeLoop.open(
        knowledge,
        model=portfolio.scgs[portfolio.initial],
        managed=fleet if adapt else RecordingSystem(),
        config=cfg,
        odd=odd,
        candidates=portfolio.scgs if adapt else None,
        controller=portfolio.initial,
    )
    names = ("", "f1", "f2")
    fail = np.zeros((steps, seeds), dtype=np.int8)
    lat = np.zeros(steps * seeds)
    decisions: list[Decision] = []
    violated = mitigated = 0
    first_violation: float | None = None
    dt = sim.dt
    try:
        for t in range(steps):
            mitigate = fleet.mitigation(odd, lookahead_s) if adapt else None
            if mitigate is not None:
                mitigated += int(mitigate.sum())
            obs = fleet.step(mitigate)
            fail[t] = obs.failure
            for e in range(seeds):
                code = int(obs.failure[e])
                d = loop.step(
                    Observation(
                        seq=t * seeds + e + 1,
                        t=t * dt,
                        stream=e,
                        values={
                            "count_a": int(obs.count_a[e]),
                            "count_b": int(obs.count_b[e]),
                            "ttc_s": float(obs.ttc_s[e]),
                        },
                        failure=names[code] if code else None,
                    )
                )
                lat[t * seeds + e] = d.latency_s
                violated += bool(d.violated)
                if d.violated and first_violation is None:
                    first_violation = d.t
                if d.kind != "keep":
                    decisions.append(d)
            if progress is not None:
                progress(t + 1)
    finally:
        loop.close()
    return ArmResult(
        fail,
        tuple(decisions),
        violated,
        lat,
        mitigated,
        fleet.switches,
        mitigation if adapt else "none",
        first_violation,
        manoeuvre_steps=dict(fleet.manoeuvre_steps),
        manoeuvre_changes=fleet.manoeuvre_changes,
    )


def run_deploy(
    scenario: Scenario,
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
    mitigation: str = DEFAULT_MITIGATION,
) -> DeployResult:
    """Run the baseline and SAVE on the same seeds and perturbations; write the run folder.

    The seeds are the parallel episodes of one vectorised simulation (same initial scenes in
    both arms). All episodes feed one shared knowledge base (fleet learning: one stream per
    episode, one controller for all), so a violation seen in one episode adapts every ship.

    Args:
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
        mitigation: What a MASS whose predicted situation is blocked does
            (:data:`DEPLOY_MITIGATIONS`).
        progress: Called with ``(arm, steps done, steps)``.

    Returns:
        Both arms, the metrics and the timeline.
    """
    from save_odd.maritime.timeline import build_timeline, plot_timeline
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
    if mitigation not in DEPLOY_MITIGATIONS:
        known = ", ".join(DEPLOY_MITIGATIONS)
        raise ScenarioError(f"unknown mitigation {mitigation!r} (known: {known})")
    cfg = config or RuntimeConfig(properties=scenario.properties or DEFAULT_PROPERTIES)
    odd = ODD.from_yaml(scenario.odd_path())
    perts = list(perturbations) if perturbations is not None else deploy_perturbations(scenario)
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

        arms[arm] = _run_arm(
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
            mitigation=mitigation,
        )
    wall = time.perf_counter() - started
    base, save = arms["baseline"], arms["save"]
    lat_ms = save.latencies_s * 1000.0
    metrics: dict[str, Any] = {
        "scenario": scenario.name,
        "seeds": seeds,
        "seed": s,
        "steps": n,
        "perturbations": [p.spec() for p in perts],
        "initial_controller": portfolio.initial,
        "mitigation": mitigation,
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
