"""The managed driving fleet: controller switches and a look-ahead mitigation of blocked ones."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.domain.defaults import DRIVING_LOOKAHEAD_S, DRIVING_MITIGATION
from save_odd.domain.fleet import ManagedSimulatorFleet
from save_odd.domain.protocol import Design
from save_odd.driving.observe import OBSERVATIONS, observe_scene
from save_odd.driving.scene import ACTIONS
from save_odd.driving.simulator import DrivingSim
from save_odd.odd import ODD

__all__ = ["DEFAULT_MITIGATION", "MITIGATIONS", "DrivingFleet", "predicted_situations"]

MITIGATIONS: tuple[str, ...] = ACTIONS
"""What ``deploy --mitigation`` accepts: ``controller`` (no mitigation) or one of the actions."""

DEFAULT_MITIGATION = DRIVING_MITIGATION
"""The default mitigation (:data:`~save_odd.domain.defaults.DRIVING_MITIGATION`)."""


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


class DrivingFleet(ManagedSimulatorFleet):
    """The Execute side of a driving deployment (a :class:`~save_odd.domain.ManagedFleet`).

    The generic :class:`~save_odd.domain.fleet.ManagedSimulatorFleet` with the driving
    prediction: each :meth:`step` predicts every episode's situation ``lookahead_s`` ahead
    (:func:`predicted_situations`) and, where that one is blocked, the ego carries out the
    mitigation for the step (the controller alone elsewhere).
    """

    domain = "driving"
    mitigations = MITIGATIONS
    actions = ACTIONS

    def __init__(
        self,
        sim: DrivingSim,
        designs: Mapping[str, Design],
        initial: str,
        *,
        odd: ODD,
        mitigation: str = DEFAULT_MITIGATION,
        lookahead_s: float = DRIVING_LOOKAHEAD_S,
    ) -> None:
        super().__init__(
            sim, designs, initial, mitigation=mitigation, odd=odd, lookahead_s=lookahead_s
        )
        self.sim: DrivingSim = sim
        self.sim.set_controller(self.designs[initial])

    def predicted_situations(self) -> NDArray[np.int64]:
        """Every episode's situation ``lookahead_s`` ahead, from the scene the next step starts."""
        self.sim.apply_perturbations()  # the scene the next step starts from
        assert self.odd is not None  # a driving fleet always has its ODD
        return predicted_situations(self.sim, self.odd, self.lookahead_s)

    def mitigating(self) -> NDArray[np.bool_]:
        """Per episode: whether its predicted situation is blocked (and it will mitigate)."""
        return self.heading_into_blocked()

    def extra_statistics(self) -> dict[str, Any]:
        """The controller running, the scenes started (the first and one per failure), efficiency.

        ``progress`` is the fleet's total distance along the road (metres) and ``ship_hours``
        its simulated vehicle-hours (the name is the campaigns'): efficiency is their ratio.
        """
        return {
            "controller": self.controller,
            "scenes": self.sim.scenes,
            "progress": float(self.sim.progress_m.sum()),
            "ship_hours": self.sim.n_episodes * self.sim.t * self.sim.dt / 3600.0,
        }
