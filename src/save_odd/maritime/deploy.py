"""The maritime deployment: the MASS fleet the MAPE-K loop adapts, and its mitigations.

The deployment itself (both arms, metrics, timeline) runs on any domain
(:mod:`save_odd.domain.deploy`, given :data:`~save_odd.maritime.domain.MARITIME`); here is
what is maritime about it: the mitigations and the fleet that carries them out.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from save_odd.domain.defaults import MARITIME_LOOKAHEAD_S, MARITIME_MITIGATION
from save_odd.domain.fleet import NO_MITIGATION, ManagedSimulatorFleet
from save_odd.domain.protocol import Design
from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.geometry import odd_columns
from save_odd.maritime.manoeuvres import CONTROLLER, MANOEUVRES
from save_odd.maritime.mitigation import CANDIDATES, Hysteresis, PolicyState, choose, predict
from save_odd.maritime.simulator import MITIGATIONS, MaritimeSim, Mitigation
from save_odd.maritime.steps import MaritimeStep, fleet_step
from save_odd.odd import ODD

__all__ = [
    "DEFAULT_MITIGATION",
    "DEPLOY_MITIGATIONS",
    "PREDICTIVE",
    "FleetSystem",
    "predicted_situations",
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

DEFAULT_MITIGATION = MARITIME_MITIGATION
"""The default mitigation (:data:`~save_odd.domain.defaults.MARITIME_MITIGATION`)."""


class FleetSystem(ManagedSimulatorFleet):
    """The managed system: the MASS of every episode, told controller and blocked situations.

    The generic :class:`~save_odd.domain.fleet.ManagedSimulatorFleet` on a
    :class:`~save_odd.maritime.simulator.MaritimeSim`: :meth:`mitigating` says, per episode,
    whether the situation predicted ``lookahead_s`` ahead on straight courses is blocked, and
    the MASS then carries out ``mitigation`` (:data:`DEPLOY_MITIGATIONS`; with ``controller``
    the selected controller alone steers it, and no episode is told to mitigate). With
    :data:`PREDICTIVE` it says which episodes carry out a manoeuvre other than their
    controller's, chosen by :func:`~save_odd.maritime.mitigation.choose` from a prediction
    over ``lookahead_s``.

    Attributes:
        mitigation_steps: Steps (summed over episodes) the MASS carried out the mitigation.
        manoeuvre_steps: Steps (summed over episodes) spent in each manoeuvre other than the
            controller alone.
        manoeuvre_changes: Times (summed over episodes) the manoeuvre changed.
    """

    def __init__(
        self,
        sim: MaritimeSim,
        designs: Mapping[str, Design],
        initial: str | None = None,
        *,
        mitigation: str = DEFAULT_MITIGATION,
        odd: ODD | None = None,
        lookahead_s: float = MARITIME_LOOKAHEAD_S,
    ) -> None:
        for name, design in designs.items():
            if not isinstance(design, ControllerDesign):
                raise ScenarioError(f"{name}: {design.label!r} is not a maritime controller")
        super().__init__(
            sim, designs, initial, mitigation=mitigation, odd=odd, lookahead_s=lookahead_s
        )
        self.sim: MaritimeSim = sim
        self.evasion_steps = 0
        self.hysteresis = Hysteresis()
        self.policy = PolicyState.initial(sim.n_episodes)
        self.manoeuvre_steps: dict[str, int] = {}
        self.manoeuvre_changes = 0

    domain = "maritime"
    mitigations = DEPLOY_MITIGATIONS

    def predicted_situations(self) -> NDArray[np.int64]:
        """Each episode's situation index ``lookahead_s`` ahead on straight courses."""
        assert self.odd is not None  # only asked with an ODD
        return predicted_situations(self.sim, self.odd, self.lookahead_s)

    def mitigating(
        self, odd: ODD | None = None, lookahead_s: float | None = None
    ) -> NDArray[np.bool_] | None:
        """Episodes whose predicted situation is blocked (none with ``controller``).

        ``odd`` and ``lookahead_s`` default to the fleet's; without an ODD, None (no decision:
        the controller alone).
        """
        odd = self.odd if odd is None else odd
        ahead = self.lookahead_s if lookahead_s is None else lookahead_s
        if odd is None:
            return None
        if self.mitigation == PREDICTIVE:
            return self._predictive(odd, ahead)
        if not self.blocked or self.mitigation == NO_MITIGATION:
            return np.zeros(self.sim.n_episodes, dtype=bool)
        ids = np.array([s.id for s in odd.situations] + [""], dtype=object)
        told: NDArray[np.bool_] = np.isin(
            ids[predicted_situations(self.sim, odd, ahead)], list(self.blocked)
        )
        return told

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

    def extra_statistics(self) -> dict[str, Any]:
        """The predictive manoeuvres (steps in each, changes), evasion steps, efficiency.

        ``progress`` is the fleet's total progress to goal (metres, see ``MaritimeSim``) and
        ``ship_hours`` its simulated ship-hours: efficiency is their ratio.
        """
        return {
            "manoeuvre_steps": dict(sorted(self.manoeuvre_steps.items())),
            "manoeuvre_changes": self.manoeuvre_changes,
            "evasion_steps": self.evasion_steps,
            "progress": float(self.sim.progress_m.sum()),
            "ship_hours": self.sim.n_episodes * self.sim.t * self.sim.dt / 3600.0,
        }

    def step(self, mitigate: NDArray[np.bool_] | None = None) -> MaritimeStep:
        """Advance the simulation, the ``mitigate`` episodes carrying out the mitigation.

        Without ``mitigate`` the fleet decides it (:meth:`mitigating` over its ``odd`` and
        ``lookahead_s``; none without an ``odd``). Returns the observation the step made (a
        fleet step that also reads like a ``StepResult``: ``count_a``, ``ttc_s``, ...).
        """
        if mitigate is None:
            mitigate = self.mitigating()
        if mitigate is not None:
            self.mitigation_steps += int(mitigate.sum())
        return self.advance(mitigate)

    def advance(self, told: NDArray[np.bool_] | None) -> MaritimeStep:
        """One step of the ships, the ``told`` episodes mitigating (or manoeuvring)."""
        obs = fleet_step(self._advance(told))
        self.evasion_steps += int(self.sim.evading.sum())
        return obs

    def _advance(self, mitigate: NDArray[np.bool_] | None) -> Any:
        if self.mitigation == PREDICTIVE:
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
        if mitigate is None or self.mitigation == NO_MITIGATION:
            return self.sim.step(mitigate if mitigate is not None and mitigate.any() else None)
        return self.sim.step(mitigate, action=cast(Mitigation, self.mitigation))


def predicted_situations(sim: MaritimeSim, odd: ODD, lookahead_s: float) -> NDArray[np.int64]:
    """Each episode's situation index ``lookahead_s`` ahead on straight courses (-1: outside)."""
    obs = sim.observe(sim.ships.ahead(lookahead_s))
    return odd.classify_columns(odd_columns(obs, sim.giveway_ok)).index
