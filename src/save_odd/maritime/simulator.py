"""Vectorised maritime traffic simulator: a MASS among COLREGs-following crewed vessels."""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from save_odd.engine.budget import require_memory
from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.evasion import EvasionParams, EvasionState, plan_evasion
from save_odd.maritime.geometry import (
    FAIL_F1,
    FAIL_F2,
    FAIL_NONE,
    FAILURE_NAMES,
    BoolArray,
    FloatArray,
    MassView,
    PairIndex,
    ShipStates,
    StepResult,
    colregs_actions,
    mass_encounters,
    mass_view,
)
from save_odd.maritime.manoeuvres import (
    CONTROLLER,
    EVASIVE,
    EVASIVE_CPA_M,
    SLOW_FRACTION,
    TURN_DEG,
    apply_manoeuvres,
    manoeuvre_codes,
)
from save_odd.maritime.perturbations import Perturbation
from save_odd.maritime.results import Recording, SimResult
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.slots import SlotTable, build_slots, draw_regimes, draw_vessels
from save_odd.maritime.world import giveway_ok, world_quantities

__all__ = [
    "FAILURE_NAMES",
    "FAIL_F1",
    "FAIL_F2",
    "FAIL_NONE",
    "MAX_EPISODES",
    "MITIGATIONS",
    "MaritimeSim",
    "Mitigation",
    "Recording",
    "SimResult",
    "StepResult",
]

_FAR = 1.0e7  # where inactive slots are parked (metres); they are masked out anyway
_TWO_PI = 2.0 * np.pi

MAX_EPISODES = 1_000_000
"""The most episodes one simulator runs in parallel (``--episodes``)."""
_STATE_BYTES = 16 * 8
"""Bytes of state per episode and vessel slot (about a dozen float arrays, rounded up)."""
_OBSERVATION_BYTES = 2 + 2 + 8 + 8 + 1 + 8 + 8
"""Bytes observed per step and episode (two type counts, TTC, gap, failure, closing speed,
give-way kept)."""
_RECORD_BYTES = 4 * 8 + 1 + 1
"""Bytes recorded per step, recorded episode and slot (x, y, heading, length, flags)."""

Mitigation = Literal["crash-stop", "slow-down", "starboard", "evasive"]
"""What a MASS told to mitigate does in :meth:`MaritimeSim.step`."""

MITIGATIONS: tuple[str, ...] = get_args(Mitigation)
"""``crash-stop``: full astern to a stop, holding the heading; ``slow-down``: at most half the
cruise speed at the ordinary deceleration, steering as its controller says; ``starboard``: alter
course to starboard (the controller's heading plus :data:`STARBOARD_DEG`), at the controller's
speed."""

STARBOARD_DEG = TURN_DEG
"""The course alteration of the ``starboard`` mitigation (a substantial, readily seen one)."""

_EPISODE_STATE = (
    *("x", "y", "h", "s", "base_length", "vmax", "cruise", "rate", "perception", "course"),
    *("slow", "hold", "active", "goal", "crashing", "mitigating", "manoeuvre"),
    *("last_encounter", "_w", "_crash_enabled", "giveway_ok"),
    *("_mass_speed", "_look", "_cpa", "_early", "_bold", "_ev_course", "_ev_since", "_ev_clear"),
)
"""The attributes holding one row per episode (what :meth:`MaritimeSim.fork` copies)."""


def _wrap(a: FloatArray) -> FloatArray:
    """Angles to [-pi, pi)."""
    out: FloatArray = (a + np.pi) % _TWO_PI - np.pi
    return out


class _Recorder:
    """The positions of the recorded episodes at every step of :meth:`MaritimeSim.run`."""

    def __init__(self, episodes: NDArray[np.intp], n: int, m: int) -> None:
        k = episodes.size
        self.episodes = episodes
        self.x, self.y, self.h, self.length = (np.zeros((n, k, m)) for _ in range(4))
        self.active = np.zeros((n, k, m), bool)
        self.encounter = np.zeros((n, k, m), np.int8)
        self.goal = np.zeros((n, k, 2))

    def before(self, t: int, sim: MaritimeSim) -> None:
        """Record the state step ``t`` observes."""
        rec = self.episodes
        self.x[t], self.y[t], self.h[t] = sim.x[rec], sim.y[rec], sim.h[rec]
        self.length[t], self.active[t], self.goal[t] = (
            sim.length[rec],
            sim.active[rec],
            sim.goal[rec],
        )

    def after(self, t: int, sim: MaritimeSim) -> None:
        """Record the encounters step ``t`` classified."""
        self.encounter[t] = sim.last_encounter[self.episodes]

    def recording(self, kind: NDArray[np.int8], fail: NDArray[np.int8]) -> Recording:
        """The recording, with the recorded episodes' failures."""
        return Recording(
            episodes=tuple(int(i) for i in self.episodes),
            kind=kind,
            x=self.x,
            y=self.y,
            heading=self.h,
            length=self.length,
            active=self.active,
            encounter=self.encounter,
            goal=self.goal,
            failure=fail[:, self.episodes],
        )


class MaritimeSim:
    """Many episodes of one scenario simulated at once, Gymnasium-style (``reset``/``step``).

    Slot 0 of every episode is the MASS, steered by a potential field (repulsion from type A
    and type B vessels, attraction to its goal) and optionally a crash stop. The other slots are
    crewed vessels that follow COLREGs rules 13-17. All randomness comes from one
    ``numpy.random.Generator`` seeded by ``seed``, so the same seed gives the same run.

    State arrays are (episodes, slots): ``x``, ``y`` (metres east/north), ``h`` (heading,
    radians clockwise from north), ``s`` (speed, m/s), ``active`` (slot in the scene). Each
    :meth:`step` first observes the current state (the :class:`StepResult` it returns), then
    every ship acts and moves; an episode whose observation is a failure restarts its scene.
    ``progress_m`` adds up, per episode, how much each step brought the MASS closer to its goal
    of the time (metres; negative when it moved away), the efficiency of issue 23.
    A runtime monitor reads :meth:`observe`, then passes ``mitigate`` (and an ``action``, one of
    :data:`MITIGATIONS`) to :meth:`step` or calls
    :meth:`set_controller` for the episodes it wants to change. Speed, acceleration and turn
    limits always hold, except that the ``decelerate`` perturbation drops a speed at once.

    Examples:
        >>> from save_odd.maritime.scenario import load_scenario_string
        >>> sc = load_scenario_string('''
        ... vessels:
        ...   A: {count: 2, length_m: [100, 200], max_speed_ms: [4, 6],
        ...       turn_rate_dps: [1, 2], perception_m: [2000, 3000]}
        ...   B: {count: 3, length_m: [10, 20], max_speed_ms: [6, 10],
        ...       turn_rate_dps: [3, 6], perception_m: [1000, 1500]}
        ... ''')
        >>> sim = MaritimeSim(sc, ControllerDesign(1.0, 1.0, 1.0), n_episodes=4, seed=1)
        >>> sim.run(10).failure.shape
        (10, 4)
    """

    def __init__(
        self,
        scenario: Scenario,
        controller: ControllerDesign | Sequence[ControllerDesign],
        n_episodes: int = 1,
        seed: int | None = None,
        *,
        perturbations: Sequence[Perturbation] | None = None,
    ) -> None:
        if n_episodes < 1:
            raise ScenarioError(f"n_episodes must be >= 1, got {n_episodes}")
        if n_episodes > MAX_EPISODES:
            raise ScenarioError(
                f"{n_episodes} episodes are more than the limit of {MAX_EPISODES} (MAX_EPISODES)"
            )
        self.scenario = scenario
        self.n_episodes = n_episodes
        self.dt = float(scenario.time_step_s)
        perts = scenario.perturbation_list() if perturbations is None else list(perturbations)
        self.perturbations: tuple[Perturbation, ...] = tuple(sorted(perts, key=lambda p: p.at_s))
        crowd = max((int(p.factor) for p in perts if p.name == "crowd"), default=0)
        self.table: SlotTable = build_slots(
            scenario,
            max(scenario.vessels["A"].count, crowd),
            max(scenario.vessels["B"].count, crowd),
        )
        self.seed = scenario.seed if seed is None else int(seed)
        require_memory(
            f"{n_episodes} episodes of {self.table.n_slots} vessel slots",
            _STATE_BYTES * n_episodes * self.table.n_slots,
        )
        self._w = np.zeros((n_episodes, 3))
        self._crash_enabled = np.zeros(n_episodes, dtype=bool)
        self._mass_speed = np.ones(n_episodes)
        self._look = np.zeros(n_episodes)
        self._cpa = np.zeros(n_episodes)
        self._early = np.zeros(n_episodes)
        self._bold = np.zeros(n_episodes)
        self.set_controller(controller)
        self._pairs = PairIndex.build(n_episodes, self.table.n_slots)
        self._twin_pairs: dict[int, PairIndex] = {}
        self._frozen = False
        self.reset()

    @property
    def weights(self) -> FloatArray:
        """``(w_a, w_b, w_goal)`` of each episode's controller, (episodes, 3); a copy."""
        return self._w.copy()

    @property
    def crash_enabled(self) -> BoolArray:
        """Whether each episode's controller has the crash stop; a copy."""
        return self._crash_enabled.copy()

    @property
    def speed_factor(self) -> float:
        """The crewed vessels' speed multiplier (``speedup`` perturbations applied so far)."""
        return self._speed_factor

    def fork(self, copies: int = 1) -> MaritimeSim:
        """A twin for prediction: ``copies`` copies of every episode, in blocks of episodes.

        Episode ``k * n_episodes + e`` of the twin is episode ``e`` of this one, with the same
        state and controllers. The twin foresees no random event: it has no pending
        perturbations, and its steps draw nothing (no new scene after a failure, no vessel
        re-entering at the world's edge, no new goal). Stepping it with the same manoeuvres
        is stepping this simulator, up to its next random event.
        """
        if copies < 1:
            raise ScenarioError(f"copies must be >= 1, got {copies}")
        twin = copy.copy(self)
        for name in _EPISODE_STATE:
            value = getattr(self, name)
            setattr(twin, name, np.concatenate([value] * copies))
        twin.n_episodes = self.n_episodes * copies
        twin.rng = copy.deepcopy(self.rng)
        twin.want_encounters, twin._frozen = False, True
        twin.perturbations, twin._applied = (), []
        twin._reckless = self._reckless.copy()
        if twin.n_episodes not in self._twin_pairs:
            self._twin_pairs[twin.n_episodes] = PairIndex.build(twin.n_episodes, self.table.n_slots)
        twin._pairs = self._twin_pairs[twin.n_episodes]
        twin._twin_pairs = {}
        return twin

    # -- controller -----------------------------------------------------------------------------
    def set_controller(
        self,
        controller: ControllerDesign | Sequence[ControllerDesign],
        *,
        episodes: ArrayLike | None = None,
    ) -> None:
        """Switch the MASS controller, for all episodes or the selected ones, effective next step.

        Args:
            controller: One design, or one design per episode (then ``episodes`` must be None).
            episodes: Boolean mask or indices of the episodes to switch (None: all).
        """
        if isinstance(controller, ControllerDesign):
            sel = np.arange(self.n_episodes) if episodes is None else np.asarray(episodes)
            self._w[sel] = controller.weights()
            self._crash_enabled[sel] = controller.crash_stop
            self._set_seaman(sel, [controller])
            return
        designs = list(controller)
        if episodes is not None or len(designs) != self.n_episodes:
            raise ScenarioError(
                f"give one design per episode ({self.n_episodes}), got {len(designs)}"
            )
        self._w[:] = [d.weights() for d in designs]
        self._crash_enabled[:] = [d.crash_stop for d in designs]
        self._set_seaman(np.arange(self.n_episodes), designs)

    def _set_seaman(self, sel: NDArray[Any], designs: Sequence[ControllerDesign]) -> None:
        """The seaman's parameters (speed, look-ahead, evasion) of one design or one each."""
        self._mass_speed[sel] = [d.speed_factor for d in designs]
        self._look[sel] = [d.lookahead_s for d in designs]
        self._cpa[sel] = [d.cpa_margin_m for d in designs]
        self._early[sel] = [d.early_s for d in designs]
        self._bold[sel] = [d.bold_deg for d in designs]

    # -- reset ------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None) -> StepResult:
        """Start every episode afresh (re-seeded when ``seed`` is given); return the observation."""
        if seed is not None:
            self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.t = 0
        self._applied = [False] * len(self.perturbations)
        self._speed_factor = 1.0
        self._size_factor = 1.0
        self._crowd = 0
        self._reckless = np.zeros(self.table.n_slots, dtype=bool)
        e, m = self.n_episodes, self.table.n_slots
        self.x = np.full((e, m), _FAR)
        self.y = np.full((e, m), _FAR)
        self.h = np.zeros((e, m))
        self.s = np.zeros((e, m))
        self.base_length = np.ones((e, m))
        self.vmax = np.ones((e, m))
        self.cruise = np.zeros((e, m))
        self.rate = np.ones((e, m))
        self.perception = np.ones((e, m))
        self.course = np.zeros((e, m))
        self.slow = np.ones((e, m))
        self.hold = np.zeros((e, m))
        self.active = np.zeros((e, m), dtype=bool)
        self.goal = np.zeros((e, 2))
        self.crashing = np.zeros(e, dtype=bool)
        self.mitigating = np.zeros(e, dtype=bool)
        self.manoeuvre = np.zeros(e, dtype=np.int8)
        self.evading = np.zeros(e, dtype=bool)
        self.giveway_ok = np.ones(e)
        self.want_encounters = False
        self.last_encounter = np.zeros((e, m), dtype=np.int8)
        self.progress_m = np.zeros(e)
        fresh = EvasionState.initial(e)
        self._ev_course, self._ev_since, self._ev_clear = fresh.course, fresh.since_s, fresh.clear_s
        self._reset_scene(np.ones(e, dtype=bool))
        return self.observe()

    def _reset_scene(self, mask: BoolArray) -> None:
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            return
        k, m, half = idx.size, self.table.n_slots, 0.5 * self.scenario.world_m
        rng, mass = self.rng, self.scenario.mass
        start = rng.uniform(-0.6 * half, 0.6 * half, size=(k, 2))
        slots = np.broadcast_to(np.arange(m), (k, m))
        d = draw_vessels(self.table, slots, rng)
        x = rng.uniform(-half, half, size=(k, m))
        y = rng.uniform(-half, half, size=(k, m))
        h = rng.uniform(0.0, _TWO_PI, size=(k, m))
        rx, ry = x - start[:, :1], y - start[:, 1:]
        dist = np.hypot(rx, ry)
        clear = self.scenario.spawn_clearance_m
        push = np.where(dist < clear, (clear + dist) / np.maximum(dist, 1e-9), 1.0)
        x, y = start[:, :1] + rx * push, start[:, 1:] + ry * push
        x[:, 0], y[:, 0] = start[:, 0], start[:, 1]
        self.x[idx], self.y[idx], self.h[idx], self.course[idx] = x, y, h, h
        self.base_length[idx], self.vmax[idx], self.rate[idx] = d.length, d.vmax, d.rate
        self.cruise[idx], self.perception[idx] = d.cruise, d.perception
        self.s[idx] = d.cruise
        self.slow[idx], self.hold[idx] = 1.0, 0.0
        self.active[idx] = draw_regimes(self.table, self.scenario, k, rng)
        self.cruise[idx, 0], self.vmax[idx, 0] = mass.cruise_speed_ms, mass.max_speed_ms
        self.crashing[idx] = False
        self._ev_course[idx], self._ev_since[idx], self._ev_clear[idx] = np.nan, 0.0, 0.0
        self._new_goal(idx)
        gx, gy = self.goal[idx, 0] - self.x[idx, 0], self.goal[idx, 1] - self.y[idx, 0]
        self.h[idx, 0] = np.arctan2(gx, gy)
        self.s[idx, 0] = mass.cruise_speed_ms
        self.x[~self.active], self.y[~self.active] = _FAR, _FAR
        if self._crowd:
            self._place_crowd(idx)

    def _new_goal(self, idx: NDArray[np.intp]) -> None:
        """Pick goals at least a third of the world away from the MASS."""
        half = 0.5 * self.scenario.world_m
        g = self.rng.uniform(-0.8 * half, 0.8 * half, size=(idx.size, 2))
        px, py = self.x[idx, 0], self.y[idx, 0]
        near = np.hypot(g[:, 0] - px, g[:, 1] - py) < 2.0 * half / 3.0
        g[near] = -g[near]  # reflect through the centre: the MASS cannot be near both
        self.goal[idx] = g

    def _place_crowd(self, idx: NDArray[np.intp]) -> None:
        """Put ``crowd`` vessels of each type inside the perception range, beyond the clearance."""
        kind = self.table.kind
        cols = np.concatenate(
            [np.flatnonzero(kind == t)[: self._crowd] for t in (0, 1)]  # TYPE_A, TYPE_B
        )
        k, n, rng = idx.size, cols.size, self.rng
        d = draw_vessels(self.table, np.broadcast_to(cols, (k, n)), rng)
        r_max = 0.9 * self.scenario.mass.perception_m
        r = rng.uniform(min(self.scenario.spawn_clearance_m, 0.9 * r_max), r_max, (k, n))
        a = rng.uniform(0.0, _TWO_PI, size=(k, n))
        h = rng.uniform(0.0, _TWO_PI, size=(k, n))
        ii = idx[:, None]
        self.x[ii, cols] = self.x[idx, :1] + r * np.sin(a)
        self.y[ii, cols] = self.y[idx, :1] + r * np.cos(a)
        self.h[ii, cols], self.course[ii, cols] = h, h
        self.base_length[ii, cols], self.vmax[ii, cols] = d.length, d.vmax
        self.rate[ii, cols], self.perception[ii, cols] = d.rate, d.perception
        self.cruise[ii, cols], self.s[ii, cols] = d.cruise, d.cruise
        self.slow[ii, cols], self.hold[ii, cols] = 1.0, 0.0
        self.active[ii, cols] = True

    def _respawn(self, mask: BoolArray) -> None:
        """Vessels that left the world re-enter at a random point of its edge, heading inward."""
        ei, ci = np.nonzero(mask)
        if ei.size == 0:
            return
        rng, half = self.rng, 0.5 * self.scenario.world_m
        d = draw_vessels(self.table, ci, rng)
        side = rng.integers(0, 4, size=ei.size)
        u = rng.uniform(-half, half, size=ei.size)
        target = rng.uniform(-0.5 * half, 0.5 * half, size=(ei.size, 2))
        x = np.select([side == 0, side == 1], [np.full_like(u, -half), np.full_like(u, half)], u)
        y = np.select([side == 2, side == 3], [np.full_like(u, -half), np.full_like(u, half)], u)
        near = np.hypot(x - self.x[ei, 0], y - self.y[ei, 0]) < self.scenario.spawn_clearance_m
        x, y = np.where(near, -x, x), np.where(near, -y, y)
        h = np.arctan2(target[:, 0] - x, target[:, 1] - y)
        self.x[ei, ci], self.y[ei, ci], self.h[ei, ci], self.course[ei, ci] = x, y, h, h
        self.base_length[ei, ci], self.vmax[ei, ci], self.rate[ei, ci] = d.length, d.vmax, d.rate
        self.cruise[ei, ci], self.s[ei, ci], self.perception[ei, ci] = (
            d.cruise,
            d.cruise,
            d.perception,
        )
        self.slow[ei, ci], self.hold[ei, ci] = 1.0, 0.0

    # -- perturbations ---------------------------------------------------------------------------
    def apply_perturbations(self) -> None:
        """Start every perturbation whose time has come (idempotent; :meth:`step` calls it)."""
        now = self.t * self.dt
        for i, p in enumerate(self.perturbations):
            if self._applied[i] or now < p.at_s:
                continue
            self._applied[i] = True
            if p.name == "speedup":
                self._speed_factor *= p.factor
            elif p.name == "oversize":
                self._size_factor *= p.factor
            elif p.name == "reckless":
                self._reckless = self._reckless | self._reckless_slots(p.factor)
            elif p.name == "crowd":
                self._crowd = int(p.factor)
                self._place_crowd(np.arange(self.n_episodes))
            else:
                self._decelerate(p.factor)

    def _reckless_slots(self, fraction: float) -> BoolArray:
        """The first ``fraction`` of each type's slots (vessels are redrawn at every respawn)."""
        kind = self.table.kind
        out = np.zeros(kind.shape, dtype=bool)
        for t in (0, 1):  # TYPE_A, TYPE_B
            cols = np.flatnonzero(kind == t)
            out[cols[: round(fraction * cols.size)]] = True
        return out

    @property
    def reckless(self) -> BoolArray:
        """Per slot, whether the vessel ignores COLREGs (the ``reckless`` perturbation); a copy."""
        return self._reckless.copy()

    def _decelerate(self, factor: float) -> None:
        """The crewed vessel nearest ahead of the MASS (else the nearest) slows down at once."""
        dx, dy = self.x[:, 1:] - self.x[:, :1], self.y[:, 1:] - self.y[:, :1]
        dist = np.where(self.active[:, 1:], np.hypot(dx, dy), np.inf)
        ahead = dx * np.sin(self.h[:, :1]) + dy * np.cos(self.h[:, :1]) > 0
        in_range = dist <= self.scenario.mass.perception_m
        pick = np.where(ahead & in_range, dist, np.inf)
        j = np.where(np.isfinite(pick.min(axis=1)), pick.argmin(axis=1), dist.argmin(axis=1)) + 1
        e = np.arange(self.n_episodes)
        self.s[e, j] *= factor
        self.slow[e, j] *= factor

    # -- one step -------------------------------------------------------------------------------
    @property
    def length(self) -> FloatArray:
        """Current vessel lengths (the ``oversize`` factor applied to crewed vessels)."""
        out: FloatArray = self.base_length * self._size_factor
        out[:, 0] = self.scenario.mass.length_m
        return out

    @property
    def ships(self) -> ShipStates:
        """The ships' current state: the simulator's own arrays (not copies), :attr:`length`'s."""
        return ShipStates(self.x, self.y, self.h, self.s, self.length, self.active)

    def observe(self, ships: ShipStates | None = None) -> StepResult:
        """The MASS's observation (counts, TTC, separation, failure) of the current state.

        Args:
            ships: Another state to observe, a prediction (e.g. ``sim.ships.ahead(60.0)``), at
                this step; None: the current one.
        """
        return self._mass_view(ships).obs

    def _mass_view(self, ships: ShipStates | None = None) -> MassView:
        return mass_view(
            self.ships if ships is None else ships,
            is_a=self.table.is_a,
            goal=self.goal,
            weights=self._w,
            mass=self.scenario.mass,
            thresholds=self.scenario.thresholds,
            step=self.t,
            lookahead=self._lookahead(),
        )

    def step(
        self,
        mitigate: ArrayLike | None = None,
        *,
        action: Mitigation = "crash-stop",
        manoeuvre: ArrayLike | None = None,
    ) -> StepResult:
        """Observe, then act and advance one time step; failed episodes restart their scene.

        Args:
            mitigate: Per-episode booleans: where True the MASS carries out ``action`` this step
                whatever its controller (for a runtime monitor).
            action: The mitigation (:data:`MITIGATIONS`), ``crash-stop`` by default.
            manoeuvre: Per-episode codes of :data:`~save_odd.maritime.manoeuvres.MANOEUVRES`
                (0: the controller alone); given, it replaces ``mitigate`` and ``action``.

        Returns:
            The observation of the state the step started from (with its failure, if any).
        """
        self.apply_perturbations()
        ships = self.ships
        view = self._mass_view(ships)
        obs = view.obs
        give_way, emergency = colregs_actions(ships, self.perception, self.table, pairs=self._pairs)
        if not self._frozen:  # what the MASS measures of its world (a twin's prediction: nothing)
            obs = replace(obs, world=self._world(give_way, emergency))
            self.giveway_ok = giveway_ok(obs.world, self.n_episodes)
        if self.want_encounters:
            self.last_encounter = mass_encounters(ships, self.scenario.mass.perception_m)
        if action not in MITIGATIONS:
            raise ScenarioError(f"unknown mitigation {action!r} (known: {', '.join(MITIGATIONS)})")
        if manoeuvre is None:
            told = np.zeros(self.n_episodes, dtype=bool)
            if mitigate is not None:
                told = np.broadcast_to(np.asarray(mitigate, dtype=bool), told.shape)
            manoeuvre = np.where(told, manoeuvre_codes([action])[0], CONTROLLER)
        before = self._goal_distance()
        self._act(ships, view, give_way, emergency, manoeuvre)
        self.t += 1
        if self._frozen:  # a twin for prediction draws nothing
            return obs
        self.progress_m = self.progress_m + (before - self._goal_distance())
        self._reset_scene(obs.failure > 0)
        world = 0.5 * self.scenario.world_m
        out = self.active & ((np.abs(self.x) > world) | (np.abs(self.y) > world))
        out[:, 0] = False
        self._respawn(out)
        at_goal = np.hypot(self.goal[:, 0] - self.x[:, 0], self.goal[:, 1] - self.y[:, 0])
        self._new_goal(np.flatnonzero(at_goal < self.scenario.mass.goal_tolerance_m))
        return obs

    def _lookahead(self) -> FloatArray | None:
        """Per episode, the field's look-ahead (None: every design uses the scenario's)."""
        if not (self._look > 0).any():
            return None
        out: FloatArray = np.where(self._look > 0, self._look, self.scenario.mass.lookahead_s)
        return out

    def _evade(
        self,
        ships: ShipStates,
        code: NDArray[np.int8],
        h_des: FloatArray,
        v_des: FloatArray,
        crash: BoolArray,
    ) -> BoolArray:
        """The COLREGs evasion where a design has it or the MASS is told ``evasive``.

        ``ships`` is the state the step observed. Changes the MASS's column of ``h_des`` /
        ``v_des`` in place; returns the crash stop.
        """
        on = (self._cpa > 0) | (code == EVASIVE)
        if not on.any():
            if self.evading.any():
                self.evading = np.zeros(self.n_episodes, dtype=bool)
            return crash
        mass = self.scenario.mass
        params = EvasionParams(
            cpa_margin_m=np.where(on, np.where(self._cpa > 0, self._cpa, EVASIVE_CPA_M), 0.0),
            horizon_s=np.where(self._cpa > 0, self._early, 300.0),
            bold_deg=np.where(self._cpa > 0, self._bold, 30.0),
            stand_on_s=np.full(self.n_episodes, 2.0 * self.scenario.thresholds.reaction_time_s),
        )
        state = EvasionState(self._ev_course, self._ev_since, self._ev_clear)
        cmd = plan_evasion(
            *ships,
            heading_cmd=h_des[:, 0].copy(),
            perception_m=mass.perception_m,
            max_decel_ms2=mass.max_decel_ms2,
            params=params,
            state=state,
            dt=self.dt,
        )
        self._ev_course, self._ev_since, self._ev_clear = (
            np.where(on, cmd.state.course, np.nan),
            np.where(on, cmd.state.since_s, 0.0),
            np.where(on, cmd.state.clear_s, 0.0),
        )
        steer = on & np.isfinite(cmd.heading)
        h_des[steer, 0] = cmd.heading[steer]
        slow = on & cmd.slow
        v_des[slow, 0] = np.minimum(v_des[slow, 0], SLOW_FRACTION * mass.cruise_speed_ms)
        self.evading = on & cmd.active
        out: BoolArray = crash | (on & cmd.crash)
        return out

    def _goal_distance(self) -> FloatArray:
        out: FloatArray = np.hypot(self.goal[:, 0] - self.x[:, 0], self.goal[:, 1] - self.y[:, 0])
        return out

    def _world(self, give_way: BoolArray, emergency: BoolArray) -> dict[str, FloatArray]:
        manoeuvring = (give_way | emergency) & ~self._reckless | (self.hold > 0.0)
        return dict(
            world_quantities(
                self.x,
                self.y,
                self.h,
                self.s,
                self.active,
                self.table.is_a,
                give_way,
                manoeuvring,
                self._reckless,
                self.scenario.mass.perception_m,
            )
        )

    def _act(
        self,
        ships: ShipStates,
        view: MassView,
        give_way: BoolArray,
        emergency: BoolArray,
        manoeuvre: ArrayLike,
    ) -> None:
        tab, dt, mass = self.table, self.dt, self.scenario.mass
        # crewed vessels: COLREGs give-way / stand-on behaviour
        give_way, emergency = give_way & ~self._reckless, emergency & ~self._reckless
        avoid = give_way | emergency
        self.hold = np.where(avoid, tab.hold, np.maximum(self.hold - dt, 0.0))
        holding = self.hold > 0.0
        turn = tab.give_way_turn * (holding.astype(np.float64) + emergency)
        h_des = self.course + turn
        v_des = self.cruise * self._speed_factor * self.slow
        v_des = v_des * np.where(holding, tab.slowdown, 1.0) * np.where(emergency, 0.5, 1.0)
        vmax = self.vmax * self._speed_factor
        # the MASS: potential field, or crash stop
        h_des[:, 0], v_des[:, 0] = view.heading, view.speed * self._mass_speed
        vmax[:, 0] = mass.max_speed_ms
        crash = self._crash_enabled & (view.obs.ttc_s < self.scenario.thresholds.crash_stop_ttc_s)
        code = np.broadcast_to(np.asarray(manoeuvre, dtype=np.int8), crash.shape)
        crash = self._evade(ships, code, h_des, v_des, crash)
        h_des[:, 0], v_des[:, 0], crash = apply_manoeuvres(
            code,
            h_des[:, 0],
            v_des[:, 0],
            crash,
            heading=self.h[:, 0],
            speed=self.s[:, 0],
            cruise_ms=mass.cruise_speed_ms,
        )
        self.crashing = crash
        self.manoeuvre = code.copy()
        self.mitigating = code != CONTROLLER
        h_des[crash, 0] = self.h[crash, 0]
        v_des[crash, 0] = 0.0
        decel = np.broadcast_to(tab.accel * dt, self.s.shape).copy()
        decel[crash, 0] = mass.max_decel_ms2 * dt
        step_rate = self.rate * dt
        step_rate[:, 0] = np.radians(mass.turn_rate_dps) * dt
        self.h = (self.h + np.clip(_wrap(h_des - self.h), -step_rate, step_rate)) % _TWO_PI
        self.s = np.clip(self.s + np.clip(v_des - self.s, -decel, tab.accel * dt), 0.0, vmax)
        move = self.active
        self.x = np.where(move, self.x + self.s * np.sin(self.h) * dt, self.x)
        self.y = np.where(move, self.y + self.s * np.cos(self.h) * dt, self.y)

    # -- many steps -----------------------------------------------------------------------------
    def run(
        self,
        steps: int | None = None,
        *,
        record: Sequence[int] = (),
        progress: Callable[[int], None] | None = None,
    ) -> SimResult:
        """Step ``steps`` times (default: the scenario's horizon) and collect the observations.

        Args:
            steps: Number of steps.
            record: Episodes whose positions to keep for pictures.
            progress: Called with the number of steps done after each step.

        Returns:
            The observations, shape (steps, episodes), and the recording if asked for.
        """
        n = self.scenario.steps if steps is None else int(steps)
        if n < 0:
            raise ScenarioError(f"steps must be >= 0, got {n}")
        e, m = self.n_episodes, self.table.n_slots
        k = len(record)
        require_memory(
            f"observations of {n} steps x {e} episodes (recording {k})",
            n * e * _OBSERVATION_BYTES + n * k * (m * _RECORD_BYTES + 16),
        )
        ca, cb = np.zeros((n, e), np.int16), np.zeros((n, e), np.int16)
        ttc, gap = np.zeros((n, e)), np.zeros((n, e))
        fail = np.zeros((n, e), np.int8)
        closing, gok = np.zeros((n, e)), np.ones((n, e))
        rec = _Recorder(np.asarray(record, dtype=np.intp), n, m)
        k = rec.episodes.size
        self.want_encounters = k > 0
        for t in range(n):
            if k:
                self.apply_perturbations()  # idempotent: record the state the step observes
                rec.before(t, self)
            obs = self.step()
            if k:
                rec.after(t, self)
            ca[t], cb[t], ttc[t], gap[t], fail[t] = (
                obs.count_a,
                obs.count_b,
                obs.ttc_s,
                obs.min_gap_m,
                obs.failure,
            )
            if obs.closing_kn is not None:
                closing[t] = obs.closing_kn
            gok[t] = self.giveway_ok
            if progress is not None:
                progress(t + 1)
        recording = rec.recording(self.table.kind, fail) if k else None
        return SimResult(
            self.dt,
            ca,
            cb,
            ttc,
            gap,
            fail,
            n * e * m,
            recording,
            closing_kn=closing,
            giveway_ok=gok,
        )
