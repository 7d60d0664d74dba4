"""Predictive Execute: roll manoeuvres forward, keep the MASS out of blocked situations."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from save_odd.errors import ScenarioError
from save_odd.maritime.geometry import StepResult, odd_columns
from save_odd.maritime.manoeuvres import CONTROLLER, CRASH_STOP, MANOEUVRES, manoeuvre_codes
from save_odd.maritime.simulator import MaritimeSim
from save_odd.odd import ODD

__all__ = [
    "CANDIDATES",
    "Hysteresis",
    "PolicyState",
    "Prediction",
    "choose",
    "predict",
]

CANDIDATES: tuple[str, ...] = ("controller", "slow-down", "hold", "starboard", "port", "crash-stop")
"""The manoeuvres the predictive mitigation evaluates, in order of preference: the controller
alone (no intervention), slowing down, standing on (course and speed kept), turning away to
starboard, then to port; the last, ``crash-stop``, is the minimal-risk manoeuvre taken when no
other one stays out of the blocked situations."""


@dataclass(frozen=True)
class Prediction:
    """The predicted situations of each candidate manoeuvre over the horizon.

    Attributes:
        candidates: The manoeuvres rolled forward (names of
            :data:`~save_odd.maritime.manoeuvres.MANOEUVRES`).
        start: ``(episodes,)`` situation index now (-1: outside the ODD).
        situations: ``(candidates, steps, episodes)`` situation index after 1, 2, ... steps
            (-1: outside the ODD); after a predicted failure the trajectory stays in the
            situation it failed in (failures are absorbing).
        failure: ``(candidates, steps, episodes)`` predicted failure codes (0 none, 1 f1, 2 f2).
        x: ``(candidates, steps, episodes)`` predicted MASS position east, metres.
        y: ``(candidates, steps, episodes)`` predicted MASS position north, metres.
    """

    candidates: tuple[str, ...]
    start: NDArray[np.int64]
    situations: NDArray[np.int64]
    failure: NDArray[np.int8]
    x: NDArray[np.float64]
    y: NDArray[np.float64]

    def clear(self, blocked: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """``(candidates, episodes)``: whether the trajectory keeps out of the blocked situations.

        A trajectory keeps out when it never goes from an unblocked situation into a blocked
        one and is not in a blocked one at the end of the horizon: a MASS that is in a blocked
        situation already (the world moved, or it was just blocked) must get out of it.

        Args:
            blocked: Per situation index, whether it is blocked (a sink).
        """

        def inside(sit: NDArray[np.int64]) -> NDArray[np.bool_]:
            out: NDArray[np.bool_] = np.where(sit >= 0, blocked[np.maximum(sit, 0)], False)
            return out

        path = inside(self.situations)
        now = np.broadcast_to(inside(self.start), (path.shape[0], 1, path.shape[2]))
        before = np.concatenate([now, path[:, :-1]], axis=1)
        keeps: NDArray[np.bool_] = ~(path & ~before).any(axis=1) & ~path[:, -1]
        return keeps


def predict(
    sim: MaritimeSim, odd: ODD, candidates: Sequence[str] = CANDIDATES, steps: int = 10
) -> Prediction:
    """Roll every candidate manoeuvre ``steps`` steps forward with the simulator itself.

    Each candidate is held for the whole horizon, in a twin of ``sim``
    (:meth:`~save_odd.maritime.simulator.MaritimeSim.fork`): the MASS's potential field,
    turn-rate, acceleration and deceleration limits, and the crewed vessels' behaviour are the
    simulator's own. The twin foresees no random event (perturbations to come, vessels
    re-entering at the world's edge, the MASS's next goal). ``sim`` is not changed, except that
    the perturbations due now start (as its next step would start them).

    Args:
        sim: The simulation, in the state the MASS is about to act from.
        odd: The ODD whose situations are predicted.
        candidates: Manoeuvres to roll forward.
        steps: The horizon, in time steps (>= 1).

    Returns:
        The predicted situations of every candidate and episode.

    Raises:
        ScenarioError: ``steps`` < 1 or a candidate is not a manoeuvre.
    """
    if steps < 1:
        raise ScenarioError(f"prediction horizon must be >= 1 step, got {steps}")
    names = tuple(candidates)
    codes = manoeuvre_codes(names)
    k, e = len(names), sim.n_episodes

    def situation(obs: StepResult, ok: NDArray[np.float64]) -> NDArray[np.int64]:
        cols = odd_columns(obs, ok)
        index: NDArray[np.int64] = np.asarray(odd.classify_columns(cols).index, dtype=np.int64)
        return index

    sim.apply_perturbations()  # what the step about to come observes
    start = situation(sim.observe(), sim.giveway_ok)
    twin = sim.fork(k)
    command = np.repeat(codes, e)
    sit = np.full((k, steps, e), -1, dtype=np.int64)
    fail = np.zeros((k, steps, e), dtype=np.int8)
    xs, ys = np.zeros((k, steps, e)), np.zeros((k, steps, e))
    ended = np.zeros(k * e, dtype=bool)
    last = np.full(k * e, -1, dtype=np.int64)
    for t in range(steps):
        twin.step(manoeuvre=command)
        obs = twin.observe()
        last = np.where(ended, last, situation(obs, twin.giveway_ok))
        sit[:, t] = last.reshape(k, e)
        fail[:, t] = np.where(ended, 0, obs.failure).reshape(k, e)
        xs[:, t], ys[:, t] = twin.x[:, 0].reshape(k, e), twin.y[:, 0].reshape(k, e)
        ended |= obs.failure > 0
    return Prediction(names, start, sit, fail, xs, ys)


@dataclass(frozen=True)
class Hysteresis:
    """How long a mitigation is held, so that the MASS does not thrash between manoeuvres.

    Attributes:
        min_hold_s: A mitigation, once taken, is kept at least this long (a 30 deg turn takes
            6 s at 5 deg/s, slowing to half speed about 17 s at 0.15 m/s²).
        clear_s: It is released (back to the controller alone) only after the controller's
            own trajectory has been predicted clear this long without a break.
    """

    min_hold_s: float = 20.0
    clear_s: float = 10.0


@dataclass(frozen=True)
class PolicyState:
    """Per episode: the manoeuvre carried out, since when, and how long the way was clear.

    Attributes:
        action: Code of the manoeuvre (:data:`~save_odd.maritime.manoeuvres.MANOEUVRES`;
            0: the controller alone).
        since_s: When the manoeuvre was taken.
        clear_s: How long the controller's own trajectory has been predicted clear.
    """

    action: NDArray[np.int8]
    since_s: NDArray[np.float64]
    clear_s: NDArray[np.float64]

    @staticmethod
    def initial(episodes: int) -> PolicyState:
        """Every episode with the controller alone."""
        return PolicyState(
            np.zeros(episodes, dtype=np.int8), np.zeros(episodes), np.zeros(episodes)
        )


def choose(
    prediction: Prediction,
    blocked: NDArray[np.bool_],
    state: PolicyState,
    *,
    now_s: float,
    dt: float,
    hysteresis: Hysteresis | None = None,
) -> PolicyState:
    """Choose each episode's manoeuvre from the prediction, with hysteresis.

    A manoeuvre is *clear* when its predicted trajectory enters no blocked situation. With no
    mitigation under way, the MASS follows its controller while that is clear, else takes the
    first clear candidate (the order of ``prediction.candidates``), else the minimal-risk
    manoeuvre (``crash-stop``). A mitigation under way is kept while it is clear; when it is
    not, the first clear mitigation replaces it at once (safety before steadiness; the
    controller alone only when it is the one clear candidate, the minimal-risk manoeuvre when
    none is). It is released, back to the controller, only after
    :attr:`Hysteresis.min_hold_s` and once the controller's own trajectory has been predicted
    clear for :attr:`Hysteresis.clear_s` without a break.

    Args:
        prediction: The candidates' predicted situations (the first must be ``controller``).
        blocked: Per situation index, whether it is blocked.
        state: The policy's state from the previous step.
        now_s: The current time.
        dt: The time step (how much longer the way has been clear).
        hysteresis: Hold and release times (default :class:`Hysteresis`).

    Returns:
        The new state; its ``action`` is the manoeuvre to carry out this step.

    Raises:
        ScenarioError: The first candidate is not ``controller``.
    """
    hy = hysteresis or Hysteresis()
    names = prediction.candidates
    if not names or names[0] != "controller":
        raise ScenarioError(f"the first candidate must be 'controller', got {names[:1]}")
    codes = manoeuvre_codes(names)
    clear = prediction.clear(blocked)  # (candidates, episodes)
    episodes = clear.shape[1]
    rest = clear[1:]
    best = codes[1:][np.argmax(rest, axis=0)] if len(codes) > 1 else np.zeros(episodes)
    fallback = np.where(rest.any(axis=0), best, CRASH_STOP)
    idle = np.where(clear[0], CONTROLLER, fallback)  # no mitigation under way
    under_way = np.where(rest.any(axis=0) | ~clear[0], fallback, CONTROLLER)
    own_clear = np.where(clear[0], state.clear_s + dt, 0.0)
    held = state.action
    # is the manoeuvre under way still clear? (one that was not rolled forward counts as clear)
    lookup = np.full(len(MANOEUVRES), -1, dtype=np.int64)
    lookup[codes] = np.arange(len(codes))
    row = lookup[held]
    held_clear = np.where(row >= 0, clear[np.maximum(row, 0), np.arange(episodes)], True)
    release = clear[0] & (now_s - state.since_s >= hy.min_hold_s) & (own_clear >= hy.clear_s)
    action = np.select(
        [held == CONTROLLER, release, held_clear],
        [idle, np.full(episodes, CONTROLLER), held],
        under_way,
    ).astype(np.int8)
    since = np.where(action != held, now_s, state.since_s)
    return PolicyState(action, since, own_clear)
