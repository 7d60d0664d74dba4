from __future__ import annotations

import numpy as np
import pytest

from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.perturbations import parse_perturbation
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.simulator import MaritimeSim

W = ControllerDesign(1.0, 1.0, 1.0)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _step_and_check(sim: MaritimeSim, steps: int) -> int:
    """Step, checking speed, acceleration and turn limits of every ship that did not jump."""
    checked = 0
    dt = sim.dt
    accel = sim.table.accel * dt
    mass = sim.scenario.mass
    for _ in range(steps):
        x0, y0, h0, s0 = sim.x.copy(), sim.y.copy(), sim.h.copy(), sim.s.copy()
        act0 = sim.active.copy()
        obs = sim.step()
        moved = np.hypot(sim.x - x0, sim.y - y0)
        same = act0 & sim.active & (moved <= s0 * dt + accel * dt * dt + 1e-6)
        same[obs.failure > 0] = False  # scene reset
        assert np.isfinite(sim.x[sim.active]).all() and np.isfinite(sim.h).all()
        assert not np.isnan(sim.s).any() and not np.isnan(obs.ttc_s).any()
        # speed limits (crewed vessels' maxima scale with the speedup factor)
        vmax = sim.vmax * sim.speed_factor
        vmax[:, 0] = mass.max_speed_ms
        assert (sim.s >= 0).all() and (sim.s <= vmax + 1e-9).all()
        # turn-rate limits
        rate = sim.rate * dt
        rate[:, 0] = np.radians(mass.turn_rate_dps) * dt
        dh = np.abs(_wrap(sim.h - h0))
        assert (dh[same] <= rate[same] + 1e-9).all()
        # acceleration limits (the MASS may brake harder in a crash stop)
        lim = np.broadcast_to(accel, sim.s.shape).copy()
        lim[:, 0] = np.maximum(accel[0], mass.max_decel_ms2 * dt)
        ds = np.abs(sim.s - s0)
        ok = same & (sim.slow == 1.0)
        assert (ds[ok] <= lim[ok] + 1e-9).all()
        checked += int(same.sum())
    return checked


def test_limits_hold_and_no_nan(short_scenario: Scenario) -> None:
    sim = MaritimeSim(short_scenario, W, n_episodes=32, seed=5)
    assert _step_and_check(sim, 120) > 32 * 19 * 100


def test_limits_hold_with_aggressive_and_crash_designs(short_scenario: Scenario) -> None:
    designs = [ControllerDesign(0.0, 0.0, 3.0), ControllerDesign(3.0, 3.0, 0.0, crash_stop=True)]
    sim = MaritimeSim(short_scenario, designs * 8, n_episodes=16, seed=2)
    _step_and_check(sim, 100)


def test_limits_hold_under_speedup(short_scenario: Scenario) -> None:
    sim = MaritimeSim(
        short_scenario, W, n_episodes=16, seed=3, perturbations=[parse_perturbation("speedup:2@10")]
    )
    _step_and_check(sim, 60)
    assert sim.speed_factor == 2.0
    fast = sim.s[:, 1:][sim.active[:, 1:]]
    assert fast.max() > short_scenario.vessels["B"].max_speed_ms[1]  # faster than pre-deployment


def test_same_seed_same_run(short_scenario: Scenario) -> None:
    a = MaritimeSim(short_scenario, W, n_episodes=8, seed=11).run(80)
    b = MaritimeSim(short_scenario, W, n_episodes=8, seed=11).run(80)
    c = MaritimeSim(short_scenario, W, n_episodes=8, seed=12).run(80)
    for name in ("count_a", "count_b", "ttc_s", "failure", "min_gap_m"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert not np.array_equal(a.min_gap_m, c.min_gap_m)


def test_reset_with_seed_replays(short_scenario: Scenario) -> None:
    sim = MaritimeSim(short_scenario, W, n_episodes=4, seed=1)
    first = sim.run(30)
    sim.reset(seed=1)
    again = sim.run(30)
    assert np.array_equal(first.min_gap_m, again.min_gap_m)
    assert sim.t == 30


def test_observation_counts_and_ttc(short_scenario: Scenario) -> None:
    sim = MaritimeSim(short_scenario, W, n_episodes=64, seed=0)
    r = sim.run(60)
    assert r.count_a.max() <= short_scenario.vessels["A"].count
    assert r.count_b.max() <= short_scenario.vessels["B"].count
    assert (r.ttc_s >= 0).all() and np.isinf(r.ttc_s).any() and np.isfinite(r.ttc_s).any()
    assert r.vessel_steps == 60 * 64 * sim.table.n_slots


def test_failures_reset_the_scene(scenario: Scenario) -> None:
    reckless = ControllerDesign(0.0, 0.0, 3.0)  # no repulsion at all
    sim = MaritimeSim(scenario, reckless, n_episodes=64, seed=0)
    r = sim.run(300)
    f1, f2 = int((r.failure == 1).sum()), int((r.failure == 2).sum())
    assert f1 > 0 and f2 > 0
    # right after a failure the new scene keeps every vessel clear of the MASS
    t, e = np.nonzero(r.failure[:-1] > 0)
    assert (r.min_gap_m[t + 1, e] > scenario.thresholds.near_collision_m).all()


def test_repulsion_weights_reduce_failures(scenario: Scenario) -> None:
    careful = MaritimeSim(scenario, ControllerDesign(3.0, 3.0, 0.5), n_episodes=32, seed=0)
    reckless = MaritimeSim(scenario, ControllerDesign(0.0, 0.0, 3.0), n_episodes=32, seed=0)
    assert (careful.run(300).failure > 0).sum() < (reckless.run(300).failure > 0).sum()


def test_mitigation_crash_stops_selected_episodes(short_scenario: Scenario) -> None:
    sim = MaritimeSim(short_scenario, W, n_episodes=4, seed=0)
    before = sim.s[:, 0].copy()
    mitigate = np.array([True, False, True, False])
    for _ in range(5):
        sim.step(mitigate)
    decel = short_scenario.mass.max_decel_ms2 * sim.dt
    assert sim.crashing.tolist() == mitigate.tolist()
    stopped = sim.s[mitigate, 0]
    assert np.allclose(stopped, np.maximum(before[mitigate] - 5 * decel, 0.0))
    assert (sim.s[~mitigate, 0] > stopped.max()).all()


def test_set_controller_per_episode(short_scenario: Scenario) -> None:
    sim = MaritimeSim(short_scenario, W, n_episodes=3, seed=0)
    sim.set_controller(ControllerDesign(0.0, 0.0, 2.0, crash_stop=True), episodes=[1])
    assert sim.weights.tolist() == [[1, 1, 1], [0, 0, 2], [1, 1, 1]]
    assert sim.crash_enabled.tolist() == [False, True, False]
    sim.set_controller([W, W, ControllerDesign(2.0, 2.0, 2.0)])
    assert sim.weights[2].tolist() == [2, 2, 2]
    with pytest.raises(ScenarioError, match="one design per episode"):
        sim.set_controller([W, W])


def test_crowd_puts_more_vessels_than_the_odd_counts(short_scenario: Scenario) -> None:
    crowd = parse_perturbation("crowd:14@20")
    sim = MaritimeSim(short_scenario, W, n_episodes=8, seed=0, perturbations=[crowd])
    r = sim.run(40)
    assert r.count_a[:20].max() <= short_scenario.vessels["A"].count
    assert r.count_a[20].min() == 14 and r.count_b[20].min() == 14  # out of the ODD (> 10)


def test_oversize_and_decelerate(short_scenario: Scenario) -> None:
    perts = [parse_perturbation("oversize:2@5"), parse_perturbation("decelerate:0.2@5")]
    sim = MaritimeSim(short_scenario, W, n_episodes=8, seed=0, perturbations=perts)
    sim.run(5)
    base = sim.length.copy()
    s0 = sim.s.copy()
    sim.step()
    assert np.allclose(sim.length[:, 1:], 2 * base[:, 1:])
    slowed = sim.slow < 1.0
    assert slowed.sum() == 8 and (slowed.sum(axis=1) == 1).all()
    assert (sim.s[slowed] <= 0.2 * s0[slowed] + 1e-9).all()


def test_rejects_bad_arguments(short_scenario: Scenario) -> None:
    with pytest.raises(ScenarioError, match="n_episodes"):
        MaritimeSim(short_scenario, W, n_episodes=0)


def test_reckless_vessels_never_give_way(short_scenario: Scenario) -> None:
    sim = MaritimeSim(
        short_scenario, W, n_episodes=8, seed=2, perturbations=[parse_perturbation("reckless:1@5")]
    )
    for _ in range(5):
        sim.step()
    assert not sim.reckless.any()
    sim.step()
    assert sim.reckless[1:].all() and not sim.reckless[0]
    before = sim.hold.copy()
    assert before.max() > 0  # some were giving way before the perturbation
    for _ in range(40):
        sim.step()
        assert (sim.hold <= before).all()  # no new give-way manoeuvre starts
        before = sim.hold.copy()
    assert (sim.hold == 0).all()  # the old ones have run out (avoid_hold_s = 30 s)
    half = MaritimeSim(
        short_scenario, W, 2, 2, perturbations=[parse_perturbation("reckless:0.5@0")]
    )
    half.step()
    assert 0 < half.reckless.sum() < half.table.n_slots - 1


@pytest.mark.parametrize("action", ["crash-stop", "slow-down", "starboard"])
def test_mitigation_actions(short_scenario: Scenario, action: str) -> None:
    free = MaritimeSim(short_scenario, W, n_episodes=4, seed=5)
    told = MaritimeSim(short_scenario, W, n_episodes=4, seed=5)
    mask = np.array([True, False, True, False])
    for _ in range(20):
        free.step()
        told.step(mask, action=action)  # type: ignore[arg-type]
    assert (told.mitigating == mask).all()
    if action == "crash-stop":
        assert (told.s[mask, 0] < 0.5).all()
    elif action == "slow-down":
        assert (told.s[mask, 0] <= 0.5 * short_scenario.mass.cruise_speed_ms + 1e-9).all()
    else:
        assert not np.allclose(told.h[mask, 0], free.h[mask, 0])
    with pytest.raises(ScenarioError, match="unknown mitigation"):
        told.step(mask, action="anchor")  # type: ignore[arg-type]


def test_crowd_respects_the_spawn_clearance(short_scenario: Scenario) -> None:
    crowd = parse_perturbation("crowd:6@3")
    sim = MaritimeSim(short_scenario, W, n_episodes=16, seed=4, perturbations=[crowd])
    sim.run(3)
    sim.apply_perturbations()
    d = np.hypot(sim.x[:, 1:] - sim.x[:, :1], sim.y[:, 1:] - sim.y[:, :1])[sim.active[:, 1:]]
    assert d.min() >= short_scenario.spawn_clearance_m - 3 * 20.0  # less 3 s of closing


def test_episode_counts_and_lengths_past_their_limits_are_refused(
    short_scenario: Scenario, monkeypatch: pytest.MonkeyPatch
) -> None:
    from save_odd.errors import LimitError
    from save_odd.io import memory
    from save_odd.maritime.simulator import MAX_EPISODES
    from save_odd.maritime.traces import simulate_traces

    design = ControllerDesign(1.0, 1.0, 1.0)
    for make in (
        lambda: MaritimeSim(short_scenario, design, n_episodes=10**12),
        lambda: simulate_traces(short_scenario, design, episodes=10**12, seed=0),
    ):
        with pytest.raises(ScenarioError, match=r"1000000000000 episodes are more than the limit"):
            make()
    sim = MaritimeSim(short_scenario, design, n_episodes=2, seed=1)
    with pytest.raises(ScenarioError, match=r"steps must be >= 0, got -1"):
        sim.run(-1)
    assert sim.run(3).n_steps == 3
    monkeypatch.setattr(memory, "available_memory", lambda: 10_000)
    with pytest.raises(LimitError, match=r"observations of 1000 steps x 2 episodes .* needs"):
        sim.run(1000)
    with pytest.raises(LimitError, match=r"observations of 1000000000000 steps x 2 episodes"):
        sim.run(10**12)
    with pytest.raises(LimitError, match=rf"{MAX_EPISODES} episodes of \d+ vessel slots needs"):
        MaritimeSim(short_scenario, design, n_episodes=MAX_EPISODES)
    with pytest.raises(LimitError, match=r"traces of 1000 episodes x 120 steps needs 9\.2 MiB"):
        simulate_traces(short_scenario, design, episodes=1000, seed=0)


def test_regimes_make_counts_in_range_overdispersed(short_scenario: Scenario) -> None:
    """A crowded regime in 30 % of episodes: episodes differ in their counts, as AIS rows do."""
    data = short_scenario.model_dump()
    data["vessels"]["B"]["count"] = 40
    data["regimes"] = [{"share": 0.7, "counts": {"B": 0.5}}, {"share": 0.3}]
    sim = MaritimeSim(Scenario.model_validate(data), W, n_episodes=400, seed=5)
    n_b = sim.active[:, sim.table.is_b].sum(axis=1)
    crowded = n_b == 40
    assert 0.25 < crowded.mean() < 0.35 and set(n_b[~crowded].tolist()) <= {0, 1}
    seen = np.mean([sim.step().count_b for _ in range(5)], axis=0)
    assert seen[crowded].mean() > 10 * max(seen[~crowded].mean(), 0.01)
    assert seen.var() > seen.mean()  # a Poisson count would have variance = mean


def test_a_scenario_without_regimes_draws_nothing_for_them(short_scenario: Scenario) -> None:
    from save_odd.maritime.slots import build_slots, draw_regimes

    table = build_slots(short_scenario, 4, 4)
    rng = np.random.default_rng(9)
    before = rng.bit_generator.state
    active = draw_regimes(table, short_scenario, 7, rng)
    assert rng.bit_generator.state == before  # old scenarios' runs are unchanged
    assert (active == table.base_count).all()
