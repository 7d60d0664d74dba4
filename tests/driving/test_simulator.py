from __future__ import annotations

import numpy as np
import pytest

from save_odd.domain.protocol import FleetStep
from save_odd.driving.controller import DrivingDesign
from save_odd.driving.observe import OBSERVATIONS
from save_odd.driving.perturbations import parse_perturbation
from save_odd.driving.scenario import DrivingScenario
from save_odd.driving.simulator import FAIL_COLLISION, FAIL_HEADWAY, FAILURE_NAMES, DrivingSim
from save_odd.errors import ScenarioError

pytest.importorskip("highway_env", reason="the driving extra is not installed")


def run(sim: DrivingSim, steps: int, action: np.ndarray | None = None) -> list[FleetStep]:
    return [sim.step(action) for _ in range(steps)]


def same(a: list[FleetStep], b: list[FleetStep]) -> bool:
    return all(
        x.step == y.step
        and np.array_equal(x.failure, y.failure)
        and all(np.array_equal(x.values[k], y.values[k]) for k in OBSERVATIONS)
        for x, y in zip(a, b, strict=True)
    )


def test_same_seed_same_steps(small: DrivingScenario) -> None:
    a = run(DrivingSim(small, DrivingDesign(), 2, seed=3), 6)
    b = run(DrivingSim(small, DrivingDesign(), 2, seed=3), 6)
    assert same(a, b)
    c = run(DrivingSim(small, DrivingDesign(), 2, seed=4), 6)
    assert not same(a, c)


def test_reset_replays(small: DrivingScenario) -> None:
    sim = DrivingSim(small, DrivingDesign(), 2, seed=5)
    a = run(sim, 4)
    first = sim.reset(seed=5)
    assert first.step == 0
    assert same(a, run(sim, 4))


def test_fleet_step_shape(small: DrivingScenario) -> None:
    sim = DrivingSim(small, DrivingDesign(), 3, seed=0)
    obs = sim.step()
    assert obs.step == 0 and sim.step().step == 1
    assert set(obs.values) == set(OBSERVATIONS)
    assert all(v.shape == (3,) for v in obs.values.values())
    assert obs.failure.dtype == np.int8 and obs.failure.shape == (3,)
    assert np.all((obs.values["lane_index"] >= 0) & (obs.values["lane_index"] < small.lanes))
    assert sim.dt == small.time_step_s and sim.n_episodes == 3
    assert FAILURE_NAMES[FAIL_HEADWAY] == "f1" and FAILURE_NAMES[FAIL_COLLISION] == "f2"


def test_failure_restarts_the_scene(small: DrivingScenario) -> None:
    # a headway threshold no leader in range can meet: every episode with a leader fails
    strict = small.model_copy(
        update={"thresholds": small.thresholds.model_copy(update={"headway_s": 50.0})}
    )
    sim = DrivingSim(strict, DrivingDesign(), 2, seed=0)
    scenes = sim.scenes
    steps = run(sim, 6)
    failed = sum(int((s.failure == FAIL_HEADWAY).sum()) for s in steps)
    assert failed > 0
    assert sim.scenes == scenes + failed


def test_actions_change_the_run(small: DrivingScenario) -> None:
    design = DrivingDesign(speed_ms=30.0)
    plain = run(DrivingSim(small, design, 2, seed=1), 8)
    slow = run(DrivingSim(small, design, 2, seed=1), 8, np.full(2, 2, dtype=np.int8))
    assert not same(plain, slow)


@pytest.mark.parametrize(
    ("action", "message"),
    [(np.zeros(3, np.int8), "action needs 2 codes"), (np.array([0, 9], np.int8), "codes must")],
)
def test_bad_actions(small: DrivingScenario, action: np.ndarray, message: str) -> None:
    sim = DrivingSim(small, DrivingDesign(), 2, seed=0)
    with pytest.raises(ScenarioError, match=message):
        sim.step(action)


def test_episode_count_is_checked(small: DrivingScenario) -> None:
    with pytest.raises(ScenarioError, match="n_episodes"):
        DrivingSim(small, DrivingDesign(), 0)


def test_traffic_perturbation_crowds_the_ego(small: DrivingScenario) -> None:
    base = DrivingSim(small, DrivingDesign(), 2, seed=2).step()
    crowd = DrivingSim(
        small, DrivingDesign(), 2, seed=2, perturbations=[parse_perturbation("traffic:8@0")]
    ).step()
    assert crowd.values["vehicles"].sum() > base.values["vehicles"].sum()


def test_faster_perturbation_speeds_traffic_up(small: DrivingScenario) -> None:
    p = [parse_perturbation("faster:1.5@0")]
    base = run(DrivingSim(small, DrivingDesign(), 2, seed=2), 6)[-1]
    fast = run(DrivingSim(small, DrivingDesign(), 2, seed=2, perturbations=p), 6)[-1]
    assert fast.values["traffic_speed_ms"].mean() > base.values["traffic_speed_ms"].mean()


def test_noise_changes_only_the_perception(small: DrivingScenario) -> None:
    p = [parse_perturbation("noise:0.5@0")]
    base = DrivingSim(small, DrivingDesign(), 2, seed=2).step()
    noisy = DrivingSim(small, DrivingDesign(), 2, seed=2, perturbations=p).step()
    assert np.array_equal(base.values["lane_index"], noisy.values["lane_index"])
    finite = np.isfinite(base.values["headway_s"])
    assert finite.any()
    assert not np.allclose(base.values["headway_s"][finite], noisy.values["headway_s"][finite])
