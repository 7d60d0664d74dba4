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

from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from save_odd.domain import FleetStep
from save_odd.errors import ScenarioError
from save_odd.odd import ODD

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


class ToyFleet:
    """The managed walkers: a walker whose step up enters a blocked situation stays."""

    def __init__(self, sim: ToySimulator, designs: Mapping[str, Any], odd: ODD, stay: bool):
        self.sim, self.designs, self.odd, self.stay = sim, dict(designs), odd, stay
        self.blocked: tuple[str, ...] = ()
        self.controller: str | None = None
        self.switches = self.stays = 0

    def apply(self, controller: str | None, blocked_situations: tuple[str, ...]) -> None:
        """Switch controller, block situations."""
        if controller is not None and controller != self.controller:
            self.sim.set_controller(self.designs[controller])
            self.switches += 1
            self.controller = controller
        self.blocked = tuple(blocked_situations)

    def step(self) -> FleetStep:
        """One step, staying where a step up would enter a blocked situation."""
        action = None
        if self.stay and self.blocked:
            ids = np.array([s.id for s in self.odd.situations] + [""], dtype=object)
            ahead = ids[self.odd.classify_columns({"x": self.sim.x + 1}).index]
            action = np.isin(ahead, list(self.blocked)).astype(np.int8)
            self.stays += int(action.sum())
        return self.sim.step(action)

    def statistics(self) -> dict[str, Any]:
        """Stays, switches and progress (the moves made)."""
        return {
            "mitigation_steps": self.stays,
            "controller_switches": self.switches,
            "progress": float(self.sim.moves),
        }


class ToyDomain:
    """Random walkers."""

    name: str = "toy"
    failure_names: tuple[str, ...] = ("", "f1", "f2")
    observations: tuple[str, ...] = ("x",)
    actions: tuple[str, ...] = ("controller", "stay")
    mitigations: tuple[str, ...] = ("controller", "stay")
    default_mitigation: str = "stay"
    default_perturbations: tuple[str, ...] = ("push:0.9@20",)
    default_design: str = "0.5"
    default_properties: tuple[str, ...] = ('P<=0.5 [ F<=10 "f2" ]',)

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

    def simulate_traces(
        self,
        scenario: Any,
        design: Any,
        *,
        episodes: int,
        seed: int,
        perturbations: Sequence[Any] | None = None,
        progress: Callable[[int], None] | None = None,
    ) -> Any:
        """One row per walker and step; a failure starts a new trace episode."""
        import pandas as pd

        sim = self.simulator(scenario, design, episodes, seed, perturbations)
        rows = []
        episode = np.arange(episodes)
        start = np.zeros(episodes, dtype=np.int64)
        next_id = episodes
        for t in range(scenario.steps):
            obs = sim.step()
            for e in range(episodes):
                code = int(obs.failure[e])
                rows.append(
                    (
                        int(episode[e]),
                        t - int(start[e]),
                        int(obs.values["x"][e]),
                        self.failure_names[code],
                    )
                )
                if code:
                    episode[e], start[e], next_id = next_id, t + 1, next_id + 1
            if progress is not None:
                progress((t + 1) * episodes)
        frame = pd.DataFrame(rows, columns=["episode", "step", "x", "failure"])
        return frame.sort_values(["episode", "step"], kind="stable").reset_index(drop=True)

    def fleet(
        self,
        scenario: Any,
        designs: Mapping[str, Any],
        initial: str,
        *,
        episodes: int,
        seed: int,
        perturbations: Sequence[Any],
        mitigation: str,
        odd: ODD,
        lookahead_s: float,
    ) -> ToyFleet:
        """The managed walkers."""
        sim = ToySimulator(designs[initial], episodes, seed, perturbations)
        fleet = ToyFleet(sim, designs, odd, stay=mitigation == "stay")
        fleet.controller = initial
        return fleet


TOY = ToyDomain()
"""The toy domain."""
