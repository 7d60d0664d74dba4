from __future__ import annotations

import copy
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.manoeuvres import (
    CONTROLLER,
    CRASH_STOP,
    HOLD,
    MANOEUVRES,
    SLOW_DOWN,
    STARBOARD,
    manoeuvre_codes,
)
from save_odd.maritime.mitigation import (
    CANDIDATES,
    Hysteresis,
    PolicyState,
    Prediction,
    choose,
    predict,
)
from save_odd.maritime.perturbations import parse_perturbation
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.simulator import MaritimeSim
from save_odd.odd import ODD

W = ControllerDesign(1.9, 0.8, 0.12)
N_SIT = 17


@pytest.fixture(scope="module")
def odd(scenario: Scenario) -> ODD:
    return ODD.from_yaml(scenario.odd_path())


def _drifted(scenario: Scenario, episodes: int = 6, seed: int = 3) -> MaritimeSim:
    """Faster, denser traffic from the start, already applied: nothing pending to foresee."""
    perts = [parse_perturbation("speedup:2@0"), parse_perturbation("crowd:6@0")]
    sim = MaritimeSim(scenario, W, episodes, seed, perturbations=perts)
    sim.apply_perturbations()
    return sim


def _situations(sim: MaritimeSim, odd: ODD) -> np.ndarray:
    obs = sim.observe()
    cols = {"count_a": obs.count_a, "count_b": obs.count_b, "ttc_s": obs.ttc_s}
    return np.asarray(odd.classify_columns(cols).index)


def _prediction(paths: list[list[list[int]]], start: list[int]) -> Prediction:
    """A prediction of CANDIDATES from (candidate, step, episode) situation indices."""
    sit = np.array(paths, dtype=np.int64)
    zeros = np.zeros(sit.shape)
    return Prediction(CANDIDATES, np.array(start), sit, np.zeros(sit.shape, np.int8), zeros, zeros)


def _blocked(*indices: int) -> np.ndarray:
    out = np.zeros(N_SIT, dtype=bool)
    out[list(indices)] = True
    return out


# -- prediction against the simulator's own stepping -------------------------------------------


def _events(sim: MaritimeSim, codes: np.ndarray, steps: int) -> np.ndarray:
    """Step ``sim``; per episode, whether a random event happened (new scene, vessel, goal)."""
    event = np.zeros(sim.n_episodes, dtype=bool)
    for _ in range(steps):
        x, y, goal = sim.x.copy(), sim.y.copy(), sim.goal.copy()
        obs = sim.step(manoeuvre=codes)
        jump = np.hypot(sim.x - x, sim.y - y) > 50.0  # at most 24 m/s here
        event |= (obs.failure > 0) | jump.any(axis=1) | (sim.goal != goal).any(axis=1)
    return event


def test_fork_steps_exactly_like_the_simulator(scenario: Scenario) -> None:
    sim, same = _drifted(scenario, episodes=12), _drifted(scenario, episodes=12)
    for _ in range(5):
        sim.step()
        same.step()
    twin = sim.fork(3)
    codes = np.array([STARBOARD, CONTROLLER, CRASH_STOP, HOLD, SLOW_DOWN, CONTROLLER] * 2)
    for _ in range(30):
        twin.step(manoeuvre=np.tile(codes, 3))
    event = _events(sim, codes, 30)
    assert 0 < event.sum() < 12  # both kinds are checked
    for name in ("x", "y", "h", "s", "active"):
        mine, theirs = getattr(sim, name), getattr(twin, name)
        for k in range(3):
            block = theirs[k * 12 : (k + 1) * 12]
            assert np.array_equal(block[~event], mine[~event]), name
    assert not np.array_equal(twin.x[:12][event], sim.x[event])  # the twin drew nothing
    # forking drew nothing from the simulator's generator
    _events(same, codes, 30)
    assert np.array_equal(same.x, sim.x) and np.array_equal(same.s, sim.s)


def test_a_twin_of_one_copy_is_refused_below_one(scenario: Scenario) -> None:
    with pytest.raises(ScenarioError, match="copies"):
        _drifted(scenario).fork(0)


@pytest.mark.parametrize("steps", [1, 6])
def test_prediction_is_the_simulators_stepping(scenario: Scenario, odd: ODD, steps: int) -> None:
    sim = _drifted(scenario, seed=5)
    for _ in range(20):
        sim.step()
    names = ("controller", "slow-down", "starboard", "crash-stop")
    pred = predict(sim, odd, names, steps)
    assert pred.situations.shape == (len(names), steps, sim.n_episodes)
    assert np.array_equal(pred.start, _situations(sim, odd))
    checked = 0
    for k, code in enumerate(manoeuvre_codes(names)):
        real = _drifted(scenario, seed=5)
        for _ in range(20):
            real.step()
        event = np.zeros(sim.n_episodes, dtype=bool)
        for t in range(steps):
            event |= _events(real, np.full(sim.n_episodes, code), 1)
            ok = ~event
            assert np.array_equal(pred.situations[k, t][ok], _situations(real, odd)[ok])
            assert np.array_equal(pred.x[k, t][ok], real.x[ok, 0])
            assert np.array_equal(pred.y[k, t][ok], real.y[ok, 0])
            checked += int(ok.sum())
    assert checked > 0.5 * len(names) * steps * sim.n_episodes


def test_prediction_leaves_the_simulation_alone(scenario: Scenario, odd: ODD) -> None:
    sim, same = _drifted(scenario), _drifted(scenario)
    predict(sim, odd, CANDIDATES, 5)
    for _ in range(10):
        sim.step()
        same.step()
    assert np.array_equal(sim.x, same.x) and np.array_equal(sim.h, same.h)


def test_prediction_does_not_foresee_perturbations(scenario: Scenario, odd: ODD) -> None:
    later = [parse_perturbation("crowd:6@3")]
    sim = MaritimeSim(scenario, W, 4, 1, perturbations=later)
    calm = MaritimeSim(scenario, W, 4, 1, perturbations=[])
    a, b = predict(sim, odd, ("controller",), 6), predict(calm, odd, ("controller",), 6)
    assert np.array_equal(a.situations, b.situations)


@pytest.mark.parametrize(
    ("names", "steps", "match"),
    [(("controller",), 0, "horizon"), (("controller", "anchor"), 3, "unknown manoeuvre")],
)
def test_prediction_refuses_bad_arguments(
    scenario: Scenario, odd: ODD, names: tuple[str, ...], steps: int, match: str
) -> None:
    with pytest.raises(ScenarioError, match=match):
        predict(_drifted(scenario), odd, names, steps)


# -- the choice ------------------------------------------------------------------------------


def test_clear_means_never_entering_and_ending_outside() -> None:
    blocked = _blocked(5)
    pred = _prediction(
        [
            [[1, 5], [5, 1]],  # ep 0 enters at step 2; ep 1 starts inside and gets out
            [[1, 5], [1, 5]],  # ep 0 stays out; ep 1 stays inside: not out at the end
            [[5, 1], [1, 5]],  # ep 0 enters; ep 1 gets out and enters again
            [[1, 1], [1, 1]],
            [[-1, 1], [-1, 1]],  # outside the ODD is not blocked
            [[5, 5], [5, 5]],
        ],
        start=[1, 5],
    )
    assert pred.clear(blocked).tolist() == [
        [False, True],
        [True, False],
        [False, False],
        [True, True],
        [True, True],
        [False, False],
    ]


def test_a_blocked_situation_ahead_is_avoided_when_an_alternative_exists() -> None:
    # the controller and slowing down lead into s6 (index 5); holding course and speed does not
    paths = [[[5]], [[5]], [[2]], [[2]], [[2]], [[2]]]
    state = choose(_prediction(paths, [1]), _blocked(5), PolicyState.initial(1), now_s=0.0, dt=1.0)
    assert state.action.tolist() == [HOLD]
    # nothing blocked ahead: the controller alone
    state = choose(_prediction(paths, [1]), _blocked(9), PolicyState.initial(1), now_s=0.0, dt=1.0)
    assert state.action.tolist() == [CONTROLLER]


def test_the_minimal_risk_manoeuvre_when_nothing_keeps_out() -> None:
    paths = [[[5]]] * len(CANDIDATES)
    state = choose(_prediction(paths, [1]), _blocked(5), PolicyState.initial(1), now_s=0.0, dt=1.0)
    assert state.action.tolist() == [CRASH_STOP]


@settings(deadline=None, max_examples=60)
@given(
    paths=st.lists(
        st.lists(st.integers(-1, 4), min_size=3, max_size=3),
        min_size=len(CANDIDATES),
        max_size=len(CANDIDATES),
    ),
    start=st.integers(-1, 4),
    blocked=st.sets(st.integers(0, 4)),
)
def test_the_choice_from_rest_is_the_first_clear_candidate(
    paths: list[list[int]], start: int, blocked: set[int]
) -> None:
    pred = _prediction([[[s] for s in path] for path in paths], [start])
    mask = _blocked(*blocked)
    clear = pred.clear(mask)[:, 0]
    action = int(choose(pred, mask, PolicyState.initial(1), now_s=0.0, dt=1.0).action[0])
    codes = manoeuvre_codes(CANDIDATES).tolist()
    if clear.any():
        assert action == codes[int(np.argmax(clear))]
        assert clear[codes.index(action)]  # never a candidate that enters
    else:
        assert action == CRASH_STOP


def test_the_first_candidate_must_be_the_controller() -> None:
    sit = np.zeros((1, 1, 1), dtype=np.int64)
    pred = Prediction(("hold",), np.zeros(1, np.int64), sit, np.zeros((1, 1, 1), np.int8), sit, sit)
    with pytest.raises(ScenarioError, match="controller"):
        choose(pred, _blocked(0), PolicyState.initial(1), now_s=0.0, dt=1.0)


# -- hysteresis ------------------------------------------------------------------------------

ENTERS = [[[5]], [[2]], [[2]], [[2]], [[2]], [[2]]]  # only the controller's path is blocked
CLEAR = [[[2]]] * len(CANDIDATES)


def _run(schedule: list[list[list[list[int]]]], hysteresis: Hysteresis) -> list[int]:
    state, actions = PolicyState.initial(1), []
    for t, paths in enumerate(schedule):
        state = choose(
            _prediction(paths, [1]), _blocked(5), state, now_s=float(t), dt=1.0,
            hysteresis=hysteresis,
        )  # fmt: skip
        actions.append(int(state.action[0]))
    return actions


def test_a_mitigation_is_held_and_released_only_when_clear_for_a_while() -> None:
    hy = Hysteresis(min_hold_s=5.0, clear_s=3.0)
    actions = _run([ENTERS] + [CLEAR] * 9, hy)
    # taken at 0 s; the way is clear from 1 s; held 5 s; released once clear 3 s (at 5 s)
    assert actions == [SLOW_DOWN] * 5 + [CONTROLLER] * 5
    # a long clear spell is needed after the minimum hold: each break restarts it
    # (a break at 3 s: the clear spell restarts and is 3 s long only at 6 s)
    actions = _run([ENTERS] + [CLEAR] * 2 + [ENTERS] + [CLEAR] * 6, hy)
    assert actions == [SLOW_DOWN] * 6 + [CONTROLLER] * 4


def test_hysteresis_does_not_thrash_where_the_prediction_flickers() -> None:
    flicker = [ENTERS, CLEAR] * 10
    held = _run(flicker, Hysteresis(min_hold_s=5.0, clear_s=3.0))
    bare = _run(flicker, Hysteresis(min_hold_s=0.0, clear_s=0.0))
    changes = [sum(a != b for a, b in itertools.pairwise(x)) for x in (held, bare)]
    assert changes[0] == 0 and held == [SLOW_DOWN] * 20
    assert changes[1] == 19  # without hysteresis it changes every step


def test_a_held_mitigation_that_would_enter_is_replaced_at_once() -> None:
    hy = Hysteresis(min_hold_s=50.0, clear_s=10.0)
    slow_enters = [[[5]], [[5]], [[2]], [[2]], [[2]], [[2]]]
    actions = _run([ENTERS, ENTERS, slow_enters, slow_enters], hy)
    assert actions == [SLOW_DOWN, SLOW_DOWN, HOLD, HOLD]


def test_the_policy_state_starts_with_the_controller() -> None:
    state = PolicyState.initial(3)
    assert state.action.tolist() == [CONTROLLER] * 3 and MANOEUVRES[CONTROLLER] == "controller"


# -- on the simulator ------------------------------------------------------------------------


def test_on_the_simulator_the_chosen_manoeuvre_keeps_out_of_the_blocked_situation(
    scenario: Scenario, odd: ODD
) -> None:
    """Block the situation the controller would enter next; the MASS keeps out of it."""
    sim = _drifted(scenario, episodes=8, seed=2)
    steps, found = 10, 0
    for _ in range(120):
        pred = predict(sim, odd, CANDIDATES, steps)
        ahead = pred.situations[0, -1]
        for e in np.flatnonzero((ahead >= 0) & (ahead != pred.start)):
            blocked = _blocked(int(ahead[e]))
            clear = pred.clear(blocked)[:, e]
            if clear[0] or not clear[1:-1].any():
                continue  # the controller keeps out, or only the minimal-risk manoeuvre does
            state = choose(pred, blocked, PolicyState.initial(sim.n_episodes), now_s=0, dt=1)
            code = int(state.action[e])
            assert code not in (CONTROLLER, CRASH_STOP)
            assert clear[list(manoeuvre_codes(CANDIDATES)).index(code)]
            real = copy.deepcopy(sim)  # carry it out: the real trajectory stays out
            command = np.where(np.arange(sim.n_episodes) == e, code, CONTROLLER)
            for _ in range(steps):
                if _events(real, command, 1)[e]:
                    break  # a random event the prediction could not foresee
                assert not blocked[_situations(real, odd)[e]]
            else:
                found += 1
        sim.step()
    assert found >= 3


def test_on_the_simulator_nothing_keeps_out_so_the_mass_crash_stops(
    scenario: Scenario, odd: ODD
) -> None:
    sim = _drifted(scenario, episodes=4, seed=2)
    for _ in range(10):
        sim.step()
    every = np.ones(N_SIT, dtype=bool)
    pred = predict(sim, odd, CANDIDATES, 5)
    state = choose(pred, every, PolicyState.initial(4), now_s=10.0, dt=1.0)
    assert state.action.tolist() == [CRASH_STOP] * 4
    speed = sim.s[:, 0].copy()
    sim.step(manoeuvre=state.action)
    decel = sim.scenario.mass.max_decel_ms2 * sim.dt
    assert np.allclose(sim.s[:, 0], np.maximum(speed - decel, 0.0))
