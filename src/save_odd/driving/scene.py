"""One highway-env scene: the env, the IDM/MOBIL ego swapped in, traffic styled and recycled.

highway-env and gymnasium are imported here only inside functions (``import
save_odd.driving`` stays light); everything else in the package reaches the scene through
this module. highway-env objects are untyped (``Any``).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from save_odd.driving.controller import DrivingDesign
from save_odd.driving.observe import SceneState
from save_odd.driving.scenario import DrivingScenario
from save_odd.errors import DependencyNotInstalled

__all__ = [
    "ACTIONS",
    "AGGRESSIVE",
    "INSTALL_HINT",
    "TrafficStyle",
    "add_vehicles",
    "drive",
    "make_env",
    "new_scene",
    "recentre",
    "recycle",
    "require_highway_env",
    "scene_state",
    "set_road_speed",
    "style_vehicle",
]

INSTALL_HINT = (
    "the driving case study needs highway-env and gymnasium: pip install 'save-odd[driving]'"
)

ACTIONS: tuple[str, ...] = ("controller", "larger-gap", "slow-down", "keep-lane", "right-lane")
"""What a policy step can tell the ego (``ACTIONS[code]``; 0: the design's controller alone):
a larger desired time gap, a lower desired speed, no lane change, or one lane to the right
when MOBIL's safety criterion allows it (no lane change otherwise)."""

AGGRESSIVE: dict[str, float] = {
    "TIME_WANTED": 0.3,
    "COMFORT_ACC_MAX": 5.0,
    "POLITENESS": 0.0,
    "LANE_CHANGE_MIN_ACC_GAIN": 0.0,
    "LANE_CHANGE_MAX_BRAKING_IMPOSED": 9.0,
    "DISTANCE_WANTED": 6.0,
}
"""The IDM/MOBIL attributes of an aggressive driver (the ``aggressive`` perturbation)."""

ROAD_SPEED_LIMIT = 30.0
"""highway-env's straight road speed limit, m/s (IDM caps desired speeds at it)."""

RECENTRE_AT_M = 5000.0
"""The scene is shifted back along the 10 km road once the ego has passed this."""


def require_highway_env() -> tuple[Any, Any]:
    """``(gymnasium, highway_env.vehicle.behavior.IDMVehicle)``, registering highway-env's envs.

    Raises:
        DependencyNotInstalled: highway-env or gymnasium is missing.
    """
    try:
        gym = importlib.import_module("gymnasium")
        importlib.import_module("highway_env")
        behavior = importlib.import_module("highway_env.vehicle.behavior")
    except ImportError:
        raise DependencyNotInstalled(INSTALL_HINT) from None
    return gym, behavior.IDMVehicle


def make_env(scenario: DrivingScenario) -> Any:
    """A ``highway-v0`` environment configured by the scenario, rendering off (no window)."""
    gym, _ = require_highway_env()
    config = {
        "lanes_count": scenario.lanes,
        "vehicles_count": scenario.vehicles_count,
        "vehicles_density": scenario.vehicles_density,
        "simulation_frequency": scenario.simulation_frequency,
        "policy_frequency": max(1, round(1 / scenario.time_step_s)),
        "duration": scenario.horizon_s,
        "offscreen_rendering": True,
        "observation": {"type": "Kinematics", "vehicles_count": 1},
    }
    return gym.make("highway-v0", config=config, render_mode=None, disable_env_checker=True)


def style_vehicle(
    vehicle: Any,
    scenario: DrivingScenario,
    rng: np.random.Generator,
    *,
    speed_factor: float = 1.0,
    aggressive: bool = False,
) -> None:
    """Give another vehicle the scenario's IDM/MOBIL parameters and a drawn desired speed."""
    t = scenario.traffic
    speed = float(rng.uniform(*t.speed_ms)) * speed_factor
    vehicle.speed = vehicle.target_speed = speed
    vehicle.TIME_WANTED = t.time_gap_s
    vehicle.COMFORT_ACC_MAX = t.accel_ms2
    vehicle.COMFORT_ACC_MIN = -t.decel_ms2
    vehicle.POLITENESS = t.politeness
    vehicle.LANE_CHANGE_MIN_ACC_GAIN = t.lane_change_gain_ms2
    vehicle.check_collisions = False  # only the ego's collisions are checked (highway-fast-v0)
    if aggressive:
        for name, value in AGGRESSIVE.items():
            setattr(vehicle, name, value)


def set_road_speed(road: Any, factor: float) -> None:
    """Set every lane's speed limit to ``factor`` x highway-env's 30 m/s."""
    for lane in road.network.lanes_list():
        lane.speed_limit = ROAD_SPEED_LIMIT * factor


def new_scene(env: Any, scenario: DrivingScenario, seed: int, rng: np.random.Generator) -> Any:
    """Reset ``env`` to a new seeded scene with an IDM/MOBIL ego; returns the ego vehicle.

    highway-env places the ego behind the traffic; the ego becomes an ``IDMVehicle`` at the
    same state (driven by :func:`drive` each step), the others get :func:`style_vehicle`.
    """
    _, idm = require_highway_env()
    env.reset(seed=seed)
    u = env.unwrapped
    old = u.vehicle
    ego = idm.create_from(old)
    road = u.road
    road.vehicles[road.vehicles.index(old)] = ego
    u.vehicle = ego
    for v in road.vehicles:
        if v is not ego:
            style_vehicle(v, scenario, rng)
    return ego


def drive(ego: Any, design: DrivingDesign, action: int, scenario: DrivingScenario) -> None:
    """Set the ego's IDM/MOBIL parameters for one step: the design's, changed by ``action``."""
    ego.TIME_WANTED = design.time_gap_s
    ego.COMFORT_ACC_MAX = design.accel_ms2
    ego.COMFORT_ACC_MIN = -design.decel_ms2
    ego.ACC_MAX = design.decel_ms2
    ego.POLITENESS = design.politeness
    ego.LANE_CHANGE_MIN_ACC_GAIN = design.lane_change_gain_ms2
    ego.target_speed = design.speed_ms
    ego.enable_lane_change = True
    name = ACTIONS[action]
    if name == "larger-gap":
        ego.TIME_WANTED = design.time_gap_s + scenario.mitigation.larger_gap_s
    elif name == "slow-down":
        ego.target_speed = max(1.0, design.speed_ms - scenario.mitigation.slow_down_ms)
    elif name in ("keep-lane", "right-lane"):
        ego.enable_lane_change = False
        if ego.target_lane_index != ego.lane_index:
            ego.target_lane_index = ego.lane_index  # abort a lane change under way
        if name == "right-lane":
            _move_right(ego, scenario.lanes)


def _move_right(ego: Any, lanes: int) -> None:
    frm, to, lane = ego.lane_index
    if lane >= lanes - 1:
        return
    target = (frm, to, lane + 1)
    _, follower = ego.road.neighbour_vehicles(ego, target)
    imposed = ego.acceleration(ego_vehicle=follower, front_vehicle=ego)
    if imposed >= -ego.LANE_CHANGE_MAX_BRAKING_IMPOSED:  # MOBIL's safety criterion
        ego.target_lane_index = target


def scene_state(road: Any, ego: Any) -> SceneState:
    """The scene as arrays (longitudinal positions: the road is straight along x)."""
    others = [v for v in road.vehicles if v is not ego]
    return SceneState(
        float(ego.position[0]),
        int(ego.lane_index[2]),
        float(ego.speed),
        float(ego.LENGTH),
        np.array([v.position[0] for v in others], dtype=np.float64),
        np.array([v.lane_index[2] for v in others], dtype=np.int64),
        np.array([v.speed for v in others], dtype=np.float64),
        np.array([v.LENGTH for v in others], dtype=np.float64),
    )


def _place(road: Any, ego: Any, vehicle: Any, lane: int, x: float, min_gap_m: float) -> bool:
    for v in road.vehicles:
        if v is not vehicle and v.lane_index[2] == lane and abs(v.position[0] - x) < min_gap_m:
            return False
    index = (ego.lane_index[0], ego.lane_index[1], lane)
    vehicle.position = np.array([x, road.network.get_lane(index).position(x, 0)[1]])
    vehicle.heading = 0.0
    vehicle.lane_index = vehicle.target_lane_index = index
    vehicle.lane = road.network.get_lane(index)
    return True


@dataclass(frozen=True)
class TrafficStyle:
    """How an episode's perturbations style what :func:`add_vehicles` and :func:`recycle` place.

    Attributes:
        scenario: The scenario (its traffic's IDM/MOBIL parameters, lanes, perception range).
        rng: The episode's random stream.
        speed_factor: The ``faster`` factor on a vehicle's drawn desired speed.
        aggressive: The chance that a vehicle drives aggressively (:data:`AGGRESSIVE`).
    """

    scenario: DrivingScenario
    rng: np.random.Generator
    speed_factor: float = 1.0
    aggressive: float = 0.0

    def style(self, vehicle: Any) -> None:
        """:func:`style_vehicle` with the speed factor, aggressive by the share's chance."""
        aggressive = bool(self.rng.random() < self.aggressive)
        style_vehicle(
            vehicle, self.scenario, self.rng, speed_factor=self.speed_factor, aggressive=aggressive
        )


def add_vehicles(road: Any, ego: Any, n: int, traffic: TrafficStyle) -> int:
    """Put up to ``n`` more vehicles within the ego's perception range; returns how many.

    Each takes a random lane and position (20 tries), at least 12 m from any vehicle in its
    lane, and not within 30 m ahead of the ego in the ego's lane.
    """
    _, idm = require_highway_env()
    scenario, rng = traffic.scenario, traffic.rng
    r = scenario.thresholds.perception_m
    added = 0
    for _ in range(n):
        v = idm(road, np.array(ego.position, dtype=np.float64), 0.0, float(ego.speed))
        traffic.style(v)
        for _try in range(20):
            lane = int(rng.integers(scenario.lanes))
            dx = float(rng.uniform(-r, r))
            if lane == ego.lane_index[2] and -12.0 < dx < 30.0:
                continue
            if _place(road, ego, v, lane, float(ego.position[0]) + dx, 12.0):
                road.vehicles.append(v)
                added += 1
                break
    return added


def recycle(road: Any, ego: Any, traffic: TrafficStyle) -> int:
    """Move vehicles that fell far behind the ego to ahead of it, and far-ahead ones behind.

    The traffic around the ego keeps its density over long episodes (highway-env spawns it
    all ahead of the ego once). Behind: more than ``max(2 r, 100 m)``; ahead: more than
    ``max(6 r, 400 m)`` (``r`` the perception range). A moved vehicle is styled afresh.
    Returns how many moved.
    """
    scenario, rng = traffic.scenario, traffic.rng
    r = scenario.thresholds.perception_m
    behind, ahead = max(2 * r, 100.0), max(6 * r, 400.0)
    ex = float(ego.position[0])
    moved = 0
    for v in road.vehicles:
        if v is ego:
            continue
        dx = float(v.position[0]) - ex
        if -behind <= dx <= ahead:
            continue
        lo, hi = (0.5 * ahead, ahead) if dx < 0 else (-behind, -0.5 * behind)
        for _try in range(10):
            if _place(
                road, ego, v, int(rng.integers(scenario.lanes)), ex + rng.uniform(lo, hi), 15
            ):
                traffic.style(v)
                moved += 1
                break
    return moved


def recentre(road: Any, ego: Any) -> bool:
    """Shift the scene back along the road once the ego passes :data:`RECENTRE_AT_M`."""
    if float(ego.position[0]) < RECENTRE_AT_M:
        return False
    shift = float(ego.position[0]) - 1000.0
    for v in road.vehicles:
        v.position[0] -= shift
    return True
