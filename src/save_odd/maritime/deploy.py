"""The maritime deployment: the MASS fleet the MAPE-K loop adapts, and its mitigations.

The deployment itself (both arms, metrics, timeline) runs on any domain
(:mod:`save_odd.domain.deploy`); the functions here bind it to the maritime domain
(:data:`~save_odd.maritime.domain.MARITIME`) under the names the case study has always used.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import NDArray

from save_odd.domain.deploy import ArmResult, DeployResult, Portfolio, deploy_config
from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.geometry import mass_view, odd_columns
from save_odd.maritime.manoeuvres import CONTROLLER, MANOEUVRES
from save_odd.maritime.mitigation import CANDIDATES, Hysteresis, PolicyState, choose, predict
from save_odd.maritime.perturbations import Perturbation
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.simulator import MITIGATIONS, MaritimeSim, Mitigation
from save_odd.odd import ODD

if TYPE_CHECKING:
    from save_odd.maritime.domain import MaritimeStep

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


class FleetSystem:
    """The managed system: the MASS of every episode, told controller and blocked situations.

    A blocked situation must not be entered: :meth:`mitigation` says, per episode, whether
    the situation predicted ``lookahead_s`` ahead is blocked, and the MASS then carries out
    ``action`` (:data:`DEPLOY_MITIGATIONS`; with ``controller`` the selected controller alone
    steers it, and no episode is told to mitigate). With :data:`PREDICTIVE` it says which
    episodes carry out a manoeuvre other than their controller's, chosen by
    :func:`~save_odd.maritime.mitigation.choose` from a prediction over ``lookahead_s``.

    It is the maritime :class:`~save_odd.domain.protocol.ManagedFleet`: given the ``odd``,
    :meth:`step` without arguments decides the mitigation itself (over ``lookahead_s``).

    Attributes:
        mitigation_steps: Steps (summed over episodes) the MASS carried out the mitigation.
        manoeuvre_steps: Steps (summed over episodes) spent in each manoeuvre other than the
            controller alone.
        manoeuvre_changes: Times (summed over episodes) the manoeuvre changed.
    """

    def __init__(
        self,
        sim: MaritimeSim,
        designs: Mapping[str, ControllerDesign],
        action: str = DEFAULT_MITIGATION,
        *,
        odd: ODD | None = None,
        lookahead_s: float = 10.0,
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
        self.evasion_steps = 0
        self.hysteresis = Hysteresis()
        self.policy = PolicyState.initial(sim.n_episodes)
        self.manoeuvre_steps: dict[str, int] = {}
        self.manoeuvre_changes = 0
        self.mitigation_steps = 0
        self.odd = odd
        self.lookahead_s = lookahead_s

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

    def statistics(self) -> dict[str, Any]:
        """What the mitigation did (steps, switches, manoeuvres), progress and ship-hours.

        ``progress`` is the fleet's total progress to goal (metres, see ``MaritimeSim``) and
        ``ship_hours`` its simulated ship-hours: efficiency is their ratio.
        """
        return {
            "mitigation_steps": self.mitigation_steps,
            "controller_switches": self.switches,
            "manoeuvre_steps": dict(sorted(self.manoeuvre_steps.items())),
            "manoeuvre_changes": self.manoeuvre_changes,
            "evasion_steps": self.evasion_steps,
            "progress": float(self.sim.progress_m.sum()),
            "ship_hours": self.sim.n_episodes * self.sim.t * self.sim.dt / 3600.0,
        }

    def step(self, mitigate: NDArray[np.bool_] | None = None) -> MaritimeStep:
        """Advance the simulation, the ``mitigate`` episodes carrying out the mitigation.

        Without ``mitigate`` the fleet decides it (:meth:`mitigation` over its ``odd`` and
        ``lookahead_s``; none without an ``odd``). Returns the observation the step made (a
        fleet step that also reads like a ``StepResult``: ``count_a``, ``ttc_s``, ...).
        """
        from save_odd.maritime.domain import fleet_step

        if mitigate is None and self.odd is not None:
            mitigate = self.mitigation(self.odd, self.lookahead_s)
        if mitigate is not None:
            self.mitigation_steps += int(mitigate.sum())
        obs = fleet_step(self._advance(mitigate))
        self.evasion_steps += int(self.sim.evading.sum())
        return obs

    def _advance(self, mitigate: NDArray[np.bool_] | None) -> Any:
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
    return odd.classify_columns(odd_columns(view.obs, sim.giveway_ok)).index


def load_portfolio(folder: str | Path) -> Portfolio:
    """Read a maritime ``save-odd design`` folder (``domain.deploy.load_portfolio``)."""
    from save_odd.domain.deploy import load_portfolio as load
    from save_odd.maritime.domain import MARITIME

    return load(MARITIME, folder)


def auto_designs(
    scenario: Scenario,
    out_dir: str | Path,
    *,
    n_designs: int = 4,
    episodes: int = 16,
    seed: int = 0,
    properties: Sequence[str] | None = None,
) -> Portfolio:
    """A small maritime design study (:func:`save_odd.domain.deploy.auto_designs`)."""
    from save_odd.domain.deploy import auto_designs as auto
    from save_odd.maritime.domain import MARITIME

    return auto(
        MARITIME,
        scenario,
        out_dir,
        n_designs=n_designs,
        episodes=episodes,
        seed=seed,
        properties=properties,
    )


def deploy_perturbations(scenario: Scenario, specs: Sequence[str] = ()) -> list[Perturbation]:
    """The scenario's perturbations plus ``specs``; the default ones when none."""
    from save_odd.domain.deploy import deploy_perturbations as perturbations
    from save_odd.maritime.domain import MARITIME, as_perturbations

    return as_perturbations(perturbations(MARITIME, scenario, specs)) or []


def run_deploy(
    scenario: Scenario, portfolio: Portfolio, out_dir: str | Path, **options: Any
) -> DeployResult:
    """A maritime deployment (:func:`save_odd.domain.deploy.run_deploy`, same options)."""
    from save_odd.domain.deploy import run_deploy as deploy
    from save_odd.maritime.domain import MARITIME

    return deploy(MARITIME, scenario, portfolio, out_dir, **options)
