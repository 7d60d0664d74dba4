"""The managed driving fleet: controller switches and a look-ahead mitigation of blocked ones."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.domain.protocol import Design, FleetStep
from save_odd.driving.observe import OBSERVATIONS, observe_scene
from save_odd.driving.scene import ACTIONS
from save_odd.driving.simulator import DrivingSim
from save_odd.errors import ScenarioError
from save_odd.odd import ODD

__all__ = ["DEFAULT_MITIGATION", "MITIGATIONS", "DrivingFleet", "predicted_situations"]

MITIGATIONS: tuple[str, ...] = ACTIONS
"""What ``deploy --mitigation`` accepts: ``controller`` (no mitigation) or one of the actions."""

DEFAULT_MITIGATION = "larger-gap"
"""The default: the time headway is what f1 watches, and a larger desired gap keeps the ego's
lane and speed otherwise."""


def predicted_situations(sim: DrivingSim, odd: ODD, lookahead_s: float) -> NDArray[np.int64]:
    """Each episode's situation index ``lookahead_s`` ahead at constant velocities (-1: outside).

    Every vehicle keeps its lane and speed (a constant-velocity look-ahead, without
    perception noise); ``lookahead_s = 0`` classifies the current scene.
    """
    r = sim.scenario.thresholds.perception_m
    rows = [observe_scene(sim.state(e).ahead(lookahead_s), r) for e in range(sim.n_episodes)]
    columns = {name: np.array([getattr(o, name) for o in rows]) for name in OBSERVATIONS}
    index: NDArray[np.int64] = np.asarray(odd.classify_columns(columns).index, dtype=np.int64)
    return index


class DrivingFleet:
    """The Execute side of a driving deployment (a :class:`~save_odd.domain.ManagedFleet`).

    :meth:`apply` switches every episode's controller and sets the blocked situations; each
    :meth:`step` predicts every episode's situation ``lookahead_s`` ahead
    (:func:`predicted_situations`) and, where that one is blocked, the ego carries out the
    mitigation for the step (the controller alone elsewhere).
    """

    def __init__(
        self,
        sim: DrivingSim,
        designs: Mapping[str, Design],
        initial: str,
        *,
        odd: ODD,
        mitigation: str = DEFAULT_MITIGATION,
        lookahead_s: float = 3.0,
    ) -> None:
        if mitigation not in MITIGATIONS:
            raise ScenarioError(
                f"unknown mitigation {mitigation!r} (known: {', '.join(MITIGATIONS)})"
            )
        if initial not in designs:
            raise ScenarioError(f"initial controller {initial!r} is not among the designs")
        if not lookahead_s >= 0:
            raise ScenarioError(f"lookahead_s must be >= 0, got {lookahead_s}")
        self.sim = sim
        self.designs = dict(designs)
        self.odd = odd
        self.mitigation = mitigation
        self.lookahead_s = float(lookahead_s)
        self.controller = initial
        self.blocked: tuple[str, ...] = ()
        self.switches = 0
        self.mitigation_steps = 0
        self.sim.set_controller(self.designs[initial])

    def apply(self, controller: str | None, blocked_situations: tuple[str, ...]) -> None:
        """Switch to ``controller`` (None: keep the one running) and block the situations.

        Raises:
            ScenarioError: ``controller`` is not one of the fleet's designs.
        """
        if controller is not None and controller != self.controller:
            if controller not in self.designs:
                raise ScenarioError(f"unknown controller {controller!r}")
            self.sim.set_controller(self.designs[controller])
            self.controller = controller
            self.switches += 1
        self.blocked = tuple(blocked_situations)

    def mitigating(self) -> NDArray[np.bool_]:
        """Per episode: whether its predicted situation is blocked (and it will mitigate)."""
        if not self.blocked or self.mitigation == "controller":
            return np.zeros(self.sim.n_episodes, dtype=bool)
        self.sim.apply_perturbations()  # the scene the next step starts from
        ids = np.array([*self.odd.situation_ids(), ""], dtype=object)
        predicted = ids[predicted_situations(self.sim, self.odd, self.lookahead_s)]
        out: NDArray[np.bool_] = np.isin(predicted, list(self.blocked))
        return out

    def step(self) -> FleetStep:
        """One step of every episode, mitigating where a blocked situation is ahead."""
        told = self.mitigating()
        self.mitigation_steps += int(told.sum())
        code = MITIGATIONS.index(self.mitigation)
        action = np.where(told, code, 0).astype(np.int8) if told.any() else None
        return self.sim.step(action)

    def statistics(self) -> dict[str, Any]:
        """``mitigation_steps``, ``controller_switches``, the controller running, scenes started.

        Scenes count the first ones and one after every failure; ``progress`` is the
        fleet's total distance along the road (metres) and ``ship_hours`` its simulated
        vehicle-hours (the name is the campaigns'): efficiency is their ratio.
        """
        return {
            "mitigation_steps": self.mitigation_steps,
            "controller_switches": self.switches,
            "controller": self.controller,
            "scenes": self.sim.scenes,
            "progress": float(self.sim.progress_m.sum()),
            "ship_hours": self.sim.n_episodes * self.sim.t * self.sim.dt / 3600.0,
        }
