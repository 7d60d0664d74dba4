"""The managed fleet of a deployment on any domain: what Execute does to a simulator.

:class:`ManagedSimulatorFleet` is the :class:`~save_odd.domain.protocol.ManagedFleet` written
once: :meth:`~ManagedSimulatorFleet.apply` switches every episode's controller (counting the
switches; an unknown controller is one error) and sets the blocked situations; each
:meth:`~ManagedSimulatorFleet.step` asks the domain's prediction which episodes head into a
blocked situation and tells those to carry out the mitigation (``actions.index(mitigation)``
for :meth:`Simulator.step`); :meth:`~ManagedSimulatorFleet.statistics` reports what it did.

A domain supplies only its prediction, :meth:`~ManagedSimulatorFleet.predicted_situations`
(the situation index of every episode ``lookahead_s`` ahead, -1 outside the ODD); a domain
whose mitigation is more than an action code (the maritime predictive manoeuvres) overrides
:meth:`~ManagedSimulatorFleet.mitigating` and :meth:`~ManagedSimulatorFleet.advance`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from save_odd.domain import defaults
from save_odd.domain.defaults import DEFAULT_LOOKAHEAD_S, check_mitigation
from save_odd.domain.protocol import Design, FleetStep
from save_odd.errors import ScenarioError
from save_odd.odd import ODD

__all__ = ["BASE_STATISTICS", "NO_MITIGATION", "ManagedSimulatorFleet"]

NO_MITIGATION = "controller"
"""The mitigation that tells no episode anything: the selected controller alone steers."""

BASE_STATISTICS = ("mitigation_steps", "controller_switches")
"""What every fleet's :meth:`~ManagedSimulatorFleet.statistics` has."""


class ManagedSimulatorFleet:
    """A simulator's episodes under one controller, kept out of blocked situations.

    A domain's subclass names its :attr:`domain`, :attr:`mitigations` and :attr:`actions`.

    Args:
        sim: The simulator (a :class:`~save_odd.domain.protocol.Simulator`, or the domain's
            own with ``n_episodes``, ``set_controller`` and ``step``).
        designs: The controllers the loop may switch to, by name.
        initial: The one running at first (None: whatever the simulator was made with).
        mitigation: What an episode heading into a blocked situation does: one of
            :attr:`mitigations` (:data:`NO_MITIGATION`: nothing).
        odd: The ODD the blocked situations are of (None: nothing is ever blocked ahead).
        lookahead_s: How far ahead the prediction looks.

    Attributes:
        domain: The domain's name (for messages).
        mitigations: The domain's mitigations.
        actions: The simulator's action codes by name (``actions[0]`` the controller alone);
            a mitigation's code is its index here.

    Raises:
        ScenarioError: An unknown mitigation or initial controller, or a negative look-ahead.
    """

    domain: ClassVar[str] = "generic"
    mitigations: ClassVar[tuple[str, ...]] = (NO_MITIGATION,)
    actions: ClassVar[tuple[str, ...]] = (NO_MITIGATION,)

    def __init__(
        self,
        sim: Any,
        designs: Mapping[str, Design],
        initial: str | None,
        *,
        mitigation: str,
        odd: ODD | None = None,
        lookahead_s: float = DEFAULT_LOOKAHEAD_S,
    ) -> None:
        self.mitigation = check_mitigation(self.mitigations, mitigation, domain=self.domain)
        self.designs = dict(designs)
        if initial is not None and initial not in self.designs:
            raise ScenarioError(f"initial controller {initial!r} is not among the designs")
        self.sim = sim
        self.odd = odd
        self.lookahead_s = defaults.lookahead_s(None, lookahead_s)
        self.controller: str | None = initial
        self.blocked: tuple[str, ...] = ()
        self.switches = 0
        self.mitigation_steps = 0

    def apply(self, controller: str | None, blocked_situations: tuple[str, ...]) -> None:
        """Switch to ``controller`` (None: keep the one running) and block the situations.

        Raises:
            ScenarioError: ``controller`` is not one of the fleet's designs.
        """
        if controller is not None and controller != self.controller:
            if controller not in self.designs:
                known = ", ".join(self.designs)
                raise ScenarioError(f"unknown controller {controller!r} (known: {known})")
            self.sim.set_controller(self.designs[controller])
            self.controller = controller
            self.switches += 1
        self.blocked = tuple(blocked_situations)

    def predicted_situations(self) -> NDArray[np.int64]:
        """Each episode's situation index ``lookahead_s`` ahead (-1: outside); the domain's."""
        raise NotImplementedError(f"the {self.domain} fleet predicts no situations")

    def heading_into_blocked(self) -> NDArray[np.bool_]:
        """Per episode: whether its predicted situation is blocked (none when nothing is)."""
        if not self.blocked or self.odd is None or self.mitigation == NO_MITIGATION:
            return np.zeros(int(self.sim.n_episodes), dtype=bool)
        ids = np.array([*self.odd.situation_ids(), ""], dtype=object)
        told: NDArray[np.bool_] = np.isin(ids[self.predicted_situations()], list(self.blocked))
        return told

    def mitigating(self) -> NDArray[np.bool_] | None:
        """The episodes that mitigate this step (None: no decision, the controller alone)."""
        return self.heading_into_blocked()

    def advance(self, told: NDArray[np.bool_] | None) -> FleetStep:
        """One step of the simulator, the ``told`` episodes carrying out the mitigation."""
        if told is None or not told.any() or self.mitigation == NO_MITIGATION:
            return self.sim.step(None)  # type: ignore[no-any-return]
        code = self.actions.index(self.mitigation)
        return self.sim.step(np.where(told, code, 0).astype(np.int8))  # type: ignore[no-any-return]

    def step(self) -> FleetStep:
        """One step of every episode, mitigating where a blocked situation is ahead."""
        told = self.mitigating()
        if told is not None:
            self.mitigation_steps += int(told.sum())
        return self.advance(told)

    def extra_statistics(self) -> dict[str, Any]:
        """What else the domain's mitigation counted (none here)."""
        return {}

    def statistics(self) -> dict[str, Any]:
        """``mitigation_steps``, ``controller_switches`` and the domain's own figures."""
        return {
            "mitigation_steps": self.mitigation_steps,
            "controller_switches": self.switches,
            **self.extra_statistics(),
        }
