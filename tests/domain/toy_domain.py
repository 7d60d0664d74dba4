"""A toy domain for the tests: random walkers on 0..10, written against the interface only.

``x`` starts at 5 and moves one up (probability ``up``) or down each step; 0 is failure
``f1``, 10 failure ``f2`` (then the walker starts again at 5). A perturbation ``push:P@T``
sets the probability of moving up to ``P`` from step ``T``. The mitigation ``stay`` keeps a
walker where it is when its next step up would enter a blocked situation.

For the twin (issue 23 b) each step reports ``FleetStep.world["up"]``: 1 where the walker's
last move was up, 0 where down, NaN where it did not move; ``world_perturbations`` turns the
mean back into a push from step 0. A fleet's ``progress`` is the moves its walkers made.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from save_odd.domain import FleetStep
from save_odd.domain.fleet import ManagedSimulatorFleet
from save_odd.domain.simulated import SimulatedDomain
from save_odd.errors import ScenarioError

__all__ = ["TOY", "ToyDesign", "ToyDomain", "ToyPush", "ToyScenario"]


@dataclass(frozen=True)
class ToyDesign:
    """A walker's controller: its probability of moving up."""

    up: float

    @property
    def label(self) -> str:
        """``UP``."""
        return f"{self.up:.4g}"

    def params(self) -> dict[str, float | bool]:
        """``{"up": ...}``."""
        return {"up": self.up}


@dataclass(frozen=True)
class ToyPush:
    """From step ``at`` on, walkers move up with probability ``up``."""

    up: float
    at: int

    def spec(self) -> str:
        """``push:UP@AT``."""
        return f"push:{self.up:g}@{self.at}"


@dataclass(frozen=True)
class ToyScenario:
    """The toy scenario file."""

    name: str
    seed: int
    steps: int
    properties: tuple[str, ...]
    odd_file: Path
    pushes: tuple[ToyPush, ...] = field(default=())
    time_step_s: float = 1.0

    def odd_path(self) -> Path:
        """The ODD file."""
        return self.odd_file

    def perturbation_list(self) -> list[ToyPush]:
        """The pushes."""
        return list(self.pushes)

    def without_perturbations(self, names: Collection[str] | None = None) -> ToyScenario:
        """Without pushes (their name is ``push``)."""
        if names is not None and "push" not in names:
            return self
        return replace(self, pushes=())


class ToySimulator:
    """``n_episodes`` walkers stepped together."""

    def __init__(
        self, design: ToyDesign, n_episodes: int, seed: int, pushes: Sequence[ToyPush]
    ) -> None:
        self.n_episodes, self.dt, self.seed = n_episodes, 1.0, seed
        self.pushes = tuple(pushes)
        self.design = design
        self.reset(seed=seed)

    def reset(self, *, seed: int | None = None) -> FleetStep:
        """All walkers at 5."""
        self.rng = np.random.default_rng(self.seed if seed is None else seed)
        self.t = 0
        self.x = np.full(self.n_episodes, 5, dtype=np.int64)
        self.last = np.zeros(self.n_episodes, dtype=np.int64)
        self.moves = 0
        return self.observe()

    def observe(self) -> FleetStep:
        """Positions and failures now, and the world (the last move's direction)."""
        fail = np.where(self.x <= 0, 1, np.where(self.x >= 10, 2, 0)).astype(np.int8)
        up = np.where(self.last == 0, np.nan, (self.last > 0).astype(float))
        return FleetStep(step=self.t, values={"x": self.x.copy()}, failure=fail, world={"up": up})

    def up(self) -> float:
        """The probability of moving up this step."""
        ups = [p.up for p in self.pushes if self.t >= p.at]
        return ups[-1] if ups else self.design.up

    def step(self, action: NDArray[np.int8] | None = None) -> FleetStep:
        """Observe, then move (action 1: stay)."""
        obs = self.observe()
        move = np.where(self.rng.random(self.n_episodes) < self.up(), 1, -1)
        if action is not None:
            move = np.where(action == 1, 0, move)
        move = np.where(obs.failure > 0, 0, move)
        self.x = np.where(obs.failure > 0, 5, self.x + move)
        self.last = move
        self.moves += int(np.abs(move).sum())
        self.t += 1
        return obs

    def set_controller(self, design: Any) -> None:
        """The walkers' controller from the next step on."""
        self.design = design


class ToyFleet(ManagedSimulatorFleet):
    """The managed walkers: a walker whose step up enters a blocked situation stays."""

    domain = "toy"
    mitigations = ("controller", "stay")
    actions = ("controller", "stay")

    def predicted_situations(self) -> NDArray[np.int64]:
        """Where every walker would be after a step up."""
        assert self.odd is not None
        index: NDArray[np.int64] = self.odd.classify_columns({"x": self.sim.x + 1}).index
        return index

    def extra_statistics(self) -> dict[str, Any]:
        """Progress: the moves made."""
        return {"progress": float(self.sim.moves)}


class ToyDomain(SimulatedDomain):
    """Random walkers."""

    name: str = "toy"
    failure_names: tuple[str, ...] = ("", "f1", "f2")
    observations: tuple[str, ...] = ("x",)
    actions: tuple[str, ...] = ToyFleet.actions
    mitigations: tuple[str, ...] = ToyFleet.mitigations
    default_mitigation: str = "stay"
    default_perturbations: tuple[str, ...] = ("push:0.9@20",)
    default_design: str = "0.5"
    default_properties: tuple[str, ...] = ('P<=0.5 [ F<=10 "f2" ]',)
    trace_batch = 100_000  # every walker in one batch
    fleet_class = ToyFleet

    def read_scenario(self, path: Path) -> ToyScenario:
        """The YAML file."""
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
        push = data.get("push_at")
        return ToyScenario(
            name=str(data["name"]),
            seed=int(data["seed"]),
            steps=int(data["steps"]),
            properties=tuple(data.get("properties", ())),
            odd_file=Path(path).parent / str(data["odd"]),
            pushes=(ToyPush(0.9, int(push)),) if push is not None else (),
        )

    def parse_design(self, text: str) -> ToyDesign:
        """``UP``."""
        try:
            return ToyDesign(float(text))
        except ValueError:
            raise ScenarioError(f"toy design {text!r}: expected a probability") from None

    def sample_designs(self, n: int, rng: np.random.Generator) -> list[Any]:
        """Probabilities of moving up in [0.3, 0.7]."""
        return [ToyDesign(round(float(u), 3)) for u in rng.uniform(0.3, 0.7, n)]

    def world_perturbations(self, scenario: Any, world: Mapping[str, float]) -> tuple[ToyPush, ...]:
        """A push from step 0 to the mean up-rate seen (none when ``up`` was not seen)."""
        up = world.get("up")
        if up is None or not np.isfinite(up):
            return ()
        return (ToyPush(float(min(max(up, 0.0), 1.0)), 0),)

    def parse_perturbation(self, text: str) -> ToyPush:
        """``push:UP@AT``."""
        name, _, rest = text.partition(":")
        up, _, at = rest.partition("@")
        if name != "push":
            raise ScenarioError(f"toy perturbation {text!r}: expected push:UP@STEP")
        return ToyPush(float(up), int(at))

    def simulator(
        self,
        scenario: Any,
        design: Any,
        episodes: int,
        seed: int,
        perturbations: Sequence[Any] | None = None,
    ) -> ToySimulator:
        """``episodes`` walkers."""
        pushes = scenario.perturbation_list() if perturbations is None else perturbations
        return ToySimulator(design, episodes, seed, pushes)


TOY = ToyDomain()
"""The toy domain."""
