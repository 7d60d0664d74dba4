"""The batched driving simulator: ``n_episodes`` highway-env scenes stepped together."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.domain.protocol import Design, FleetStep, Perturbation
from save_odd.domain.simulated import EpisodeBatch
from save_odd.driving import scene as sc
from save_odd.driving.controller import DrivingDesign, parse_design
from save_odd.driving.observe import OBSERVATIONS, Observation, SceneState, observe_scene
from save_odd.driving.perturbations import DrivingPerturbation, parse_perturbation
from save_odd.driving.scenario import DrivingScenario
from save_odd.driving.world import scene_world, stack_world
from save_odd.errors import ScenarioError

__all__ = [
    "FAILURE_NAMES",
    "FAIL_COLLISION",
    "FAIL_HEADWAY",
    "MAX_EPISODES",
    "DrivingSim",
    "as_driving_design",
    "as_driving_perturbations",
]

FAILURE_NAMES: tuple[str, ...] = ("", "f1", "f2")
"""``FAILURE_NAMES[code]``: f1 the time headway below the threshold (too little time to react),
f2 a collision (highway-env's crash of the ego)."""

FAIL_HEADWAY, FAIL_COLLISION = 1, 2

MAX_EPISODES = 4096
"""Most episodes one simulator steps (each is a highway-env environment)."""


def as_driving_design(design: Design) -> DrivingDesign:
    """The driving design behind a :class:`~save_odd.domain.protocol.Design` (by its label)."""
    return design if isinstance(design, DrivingDesign) else parse_design(design.label)


def as_driving_perturbations(items: Sequence[Perturbation]) -> list[DrivingPerturbation]:
    """Driving perturbations (others are read back from their ``spec()``)."""
    return [
        p if isinstance(p, DrivingPerturbation) else parse_perturbation(p.spec()) for p in items
    ]


@dataclass
class _Episode:
    """The mutable state of one episode: its environment, ego, random stream and scene facts."""

    env: Any
    rng: np.random.Generator
    ego: Any = None
    applied: set[int] = field(default_factory=set)
    min_headway_s: float = math.inf
    speed_factor: float = 1.0
    aggressive: float = 0.0
    noise: float = 0.0


class DrivingSim(EpisodeBatch[DrivingScenario]):
    """``n_episodes`` highway-env ``highway-v0`` scenes, each with an IDM/MOBIL ego.

    The ego is highway-env's own ``IDMVehicle`` put in place of the env's controlled vehicle,
    its IDM/MOBIL parameters set every policy step from the design and the step's action
    (:data:`~save_odd.driving.scene.ACTIONS`). A step runs ``scenario.frames`` simulation
    frames (``road.act()``, ``road.step(1 / simulation_frequency)``: highway-env's own
    ``_simulate`` loop, without computing an agent observation or reward), so the minimum time
    headway over the frames is seen. Like the maritime simulator, :meth:`step` returns the
    observation of the state it starts from with that state's failure (f2 the ego crashed
    during the last step, else f1 the headway fell below the threshold); a failed episode
    then restarts in a new seeded scene. Episode ``e``'s randomness (scene seeds, styling,
    noise) comes from ``numpy.random.default_rng([seed, e])``, so the same seed gives the
    same run. Perturbations apply from their time (seconds since :meth:`reset`), to the scene
    under way and every new one. ``progress_m`` adds up, per episode, the ego's distance
    along the road (metres; a failed step's scene restarts without progress), the efficiency
    of issue 23.
    """

    def __init__(
        self,
        scenario: DrivingScenario,
        design: Design,
        n_episodes: int = 1,
        seed: int = 0,
        *,
        perturbations: Sequence[Perturbation] | None = None,
    ) -> None:
        if not 1 <= n_episodes <= MAX_EPISODES:
            raise ScenarioError(f"n_episodes must be 1 to {MAX_EPISODES}, got {n_episodes}")
        super().__init__(scenario, n_episodes)
        self.design = as_driving_design(design)
        self.perturbations = as_driving_perturbations(
            scenario.perturbation_list() if perturbations is None else perturbations
        )
        self._seed = seed
        self._envs = [sc.make_env(scenario) for _ in range(n_episodes)]
        self._episodes: list[_Episode] = []
        self.t = 0
        self.scenes = 0
        self.reset(seed=seed)

    def set_controller(self, design: Design) -> None:
        """Every episode's controller from the next step on."""
        self.design = as_driving_design(design)

    def reset(self, *, seed: int | None = None) -> FleetStep:
        """Start every episode in a new scene (the same seed, the same scenes)."""
        if seed is not None:
            self._seed = seed
        self.t = 0
        self.progress_m = np.zeros(self._n)
        self._episodes = [
            _Episode(env, np.random.default_rng([self._seed, e]))
            for e, env in enumerate(self._envs)
        ]
        for ep in self._episodes:
            self._new_scene(ep)
        return self._observe_all()

    def _new_scene(self, ep: _Episode) -> None:
        # highway-env may place the ego right behind a vehicle: a scene that would start in
        # f1 is drawn again (up to 10 times), so that no trace episode starts with a failure
        r, threshold = self.scenario.thresholds.perception_m, self.scenario.thresholds.headway_s
        for _ in range(10):
            ep.ego = sc.new_scene(ep.env, self.scenario, int(ep.rng.integers(2**31)), ep.rng)
            state = sc.scene_state(ep.env.unwrapped.road, ep.ego)
            if observe_scene(state, r).headway_s >= threshold:
                break
        ep.applied = set()
        ep.min_headway_s = math.inf
        ep.speed_factor, ep.aggressive, ep.noise = 1.0, 0.0, 0.0
        self.scenes += 1

    def _traffic(self, ep: _Episode) -> sc.TrafficStyle:
        """How the vehicles episode ``ep`` adds or moves are styled now (its perturbations)."""
        return sc.TrafficStyle(self.scenario, ep.rng, ep.speed_factor, ep.aggressive)

    def apply_perturbations(self) -> None:
        """Start in every episode the perturbations due now (as the next step would)."""
        for ep in self._episodes:
            self._apply_perturbations(ep)

    def _apply_perturbations(self, ep: _Episode) -> None:
        now = self.t * self.dt
        road = ep.env.unwrapped.road
        for k, p in enumerate(self.perturbations):
            if k in ep.applied or p.at_s > now + 1e-9:
                continue
            ep.applied.add(k)
            others = [v for v in road.vehicles if v is not ep.ego]
            if p.name == "faster":
                ep.speed_factor *= p.factor
                sc.set_road_speed(road, ep.speed_factor)
                for v in others:
                    v.target_speed *= p.factor
            elif p.name == "aggressive":
                ep.aggressive = max(ep.aggressive, p.factor)
                for v in others:
                    if ep.rng.random() < p.factor:
                        for name, value in sc.AGGRESSIVE.items():
                            setattr(v, name, value)
            elif p.name == "traffic":
                sc.add_vehicles(road, ep.ego, round(p.factor), self._traffic(ep))
            else:  # noise
                ep.noise = max(ep.noise, p.factor)

    def state(self, e: int) -> SceneState:
        """Episode ``e``'s scene as arrays (the truth, without perception noise)."""
        ep = self._episodes[e]
        return sc.scene_state(ep.env.unwrapped.road, ep.ego)

    def _perceive(self, ep: _Episode, obs: Observation) -> Observation:
        if ep.noise <= 0:
            return obs
        z = ep.rng.normal(size=2)
        kept = int(ep.rng.binomial(obs.vehicles, 1 - ep.noise / 2)) if obs.vehicles else 0
        return Observation(
            kept,
            obs.headway_s * math.exp(ep.noise * z[0]),
            obs.ttc_s * math.exp(ep.noise * z[1]),
            obs.lane_index,
            obs.traffic_speed_ms,
        )

    def _observe_all(self) -> FleetStep:
        r = self.scenario.thresholds.perception_m
        rows: list[Observation] = []
        failure = np.zeros(self._n, dtype=np.int8)
        for e, ep in enumerate(self._episodes):
            truth = observe_scene(self.state(e), r)
            if ep.ego.crashed:
                failure[e] = FAIL_COLLISION
            elif min(truth.headway_s, ep.min_headway_s) < self.scenario.thresholds.headway_s:
                failure[e] = FAIL_HEADWAY
            rows.append(self._perceive(ep, truth))
        values: dict[str, NDArray[Any]] = {
            name: np.array([getattr(o, name) for o in rows], dtype=np.float64)
            for name in OBSERVATIONS
        }
        values["vehicles"] = values["vehicles"].astype(np.int64)
        values["lane_index"] = values["lane_index"].astype(np.int64)
        world = stack_world(
            scene_world(ep.ego, ep.env.unwrapped.road.vehicles, r) for ep in self._episodes
        )
        return FleetStep(step=self.t, values=values, failure=failure, world=world)

    def observe(self) -> FleetStep:
        """The observation of the current state (as the next :meth:`step` returns it)."""
        self.apply_perturbations()
        return self._observe_all()

    def step(self, action: NDArray[np.int8] | None = None) -> FleetStep:
        """Observe, then act and advance one step; failed episodes restart in a new scene.

        Args:
            action: Per episode, a code of :data:`~save_odd.driving.scene.ACTIONS` (None: 0,
                the controller alone, everywhere).

        Returns:
            The observation of the state the step started from, with its failure.

        Raises:
            ScenarioError: ``action`` has the wrong length or an unknown code.
        """
        codes = np.zeros(self._n, dtype=np.int64)
        if action is not None:
            codes = np.asarray(action, dtype=np.int64).reshape(-1)
            if codes.shape != (self._n,):
                raise ScenarioError(f"action needs {self._n} codes, got {codes.size}")
            if ((codes < 0) | (codes >= len(sc.ACTIONS))).any():
                raise ScenarioError(f"action codes must be 0 to {len(sc.ACTIONS) - 1}")
        obs = self.observe()
        f = self.scenario.simulation_frequency
        threshold = self.scenario.thresholds.headway_s
        r = self.scenario.thresholds.perception_m
        for e, ep in enumerate(self._episodes):
            if obs.failure[e]:
                self._new_scene(ep)
                continue
            road = ep.env.unwrapped.road
            sc.drive(ep.ego, self.design, int(codes[e]), self.scenario)
            ep.min_headway_s = math.inf
            start_x = float(ep.ego.position[0])
            for _ in range(self.scenario.frames):
                road.act()
                road.step(1 / f)
                if ep.ego.crashed:
                    break
                h = observe_scene(sc.scene_state(road, ep.ego), r).headway_s
                ep.min_headway_s = min(ep.min_headway_s, h)
                if h < threshold:
                    break
            self.progress_m[e] += float(ep.ego.position[0]) - start_x
            sc.recentre(road, ep.ego)
            sc.recycle(road, ep.ego, self._traffic(ep))
        self.t += 1
        return obs

    def close(self) -> None:
        """Close the environments."""
        for env in self._envs:
            env.close()
