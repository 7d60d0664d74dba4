"""The independent COLREGs judge: TUM's commonocean-rules, on the same tracks as ours.

commonocean-rules (``pip install commonocean-rules``, GPL-3.0, module ``rules``) monitors
COLREGs rules written in metric temporal logic on CommonOcean trajectories. This adapter is the
one place that knows its types: it resamples :class:`~save_odd.maritime.judge.EncounterTracks`
to the monitor's 10 s step, turns each ship into a CommonOcean ``DynamicObstacle`` (position
east/north in metres, orientation counter-clockwise from east, speed, a 30 m x 10 m hull
unless the length is known), and evaluates own ship (column 0) against every target with the
rules that judge own ship's duties in an encounter:

=========  ===========  ====================================================
rules id   COLREGs      what it demands (its ``traffic_rules_ship.yaml``)
=========  ===========  ====================================================
``R_G3``   rule 15      crossing give-way: a starboard turn of >= 20 deg within 120 s
``R_G4``   rule 14      head-on: the same
``R_G5``   rule 13      overtaking: an alteration of >= 20 deg within 120 s
``R_G6``   rule 17      stand-on: course kept within 10 deg while it stands on
=========  ===========  ====================================================

(``R_G1`` safe distance and ``R_G2`` safe speed are not encounter duties and are not run.)
The judge reports, per target and rule, whether own ship broke it; the monitor gives no time.
"""

from __future__ import annotations

import importlib.util
import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from save_odd.errors import DependencyNotInstalled
from save_odd.maritime.judge import EncounterTracks

__all__ = [
    "COMMONOCEAN_JUDGE",
    "COMMONOCEAN_RULES",
    "CommonOceanVerdict",
    "commonocean_available",
    "judge_commonocean",
]

COMMONOCEAN_JUDGE = "commonocean-rules"
"""The ``colregs.judge`` of a verdict by this adapter."""
COMMONOCEAN_RULES = {"R_G3": "rule 15", "R_G4": "rule 14", "R_G5": "rule 13", "R_G6": "rule 17"}
"""commonocean-rules' encounter rules and the COLREGs rule each formalises."""
MONITOR_DT_S = 10.0
"""The time step the rules' temporal bounds were written for (their ``dt``)."""
_WIDTH_M = 10.0


def _shapely_shim() -> None:
    """Give shapely 2 the ``cascaded_union`` commonocean-rules imports.

    shapely 2.0 removed it (deprecated for ``unary_union``, which computes the same union).
    """
    import shapely.ops

    if not hasattr(shapely.ops, "cascaded_union"):
        shapely.ops.cascaded_union = shapely.ops.unary_union


def commonocean_available() -> bool:
    """Whether commonocean-rules (module ``rules``) and commonocean-io are importable."""
    return all(importlib.util.find_spec(m) is not None for m in ("rules", "commonocean"))


@dataclass(frozen=True)
class CommonOceanVerdict:
    """Per target, the encounter rules own ship broke (empty: it broke none).

    Attributes:
        judge: :data:`COMMONOCEAN_JUDGE`.
        broken: Target name -> COLREGs rules broken (``rule 15``...), sorted.
    """

    judge: str
    broken: dict[str, tuple[str, ...]]

    def to_dict(self) -> dict[str, object]:
        """JSON form, like :meth:`save_odd.maritime.judge.Verdict.to_dict` (no times)."""
        return {
            "judge": self.judge,
            "violations": [
                {"rule": r, "target": t, "time_s": None}
                for t, rules in self.broken.items()
                for r in rules
            ],
        }


def _obstacles(tracks: EncounterTracks, dt: float) -> list[Any]:
    from commonocean.prediction.prediction import TrajectoryPrediction
    from commonocean.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonocean.scenario.state import YPState
    from commonocean.scenario.trajectory import Trajectory
    from commonroad.geometry.shape import Rectangle

    t = tracks.t
    grid = np.arange(t[0], t[-1] + 1e-9, dt)
    idx = np.minimum(np.searchsorted(t, grid), t.size - 1)
    known = tracks.known()
    out = []
    for j in range(tracks.x.shape[1]):
        rows = [k for k in idx if known[k, j]]
        if len(rows) < 2:
            continue
        shape = Rectangle(float(max(tracks.length[j], 1.0)), _WIDTH_M)
        first = int(np.flatnonzero(idx == rows[0])[0])
        states = [
            YPState(
                position=np.array([tracks.x[k, j], tracks.y[k, j]]),
                orientation=float((math.pi / 2 - tracks.heading[k, j]) % (2 * math.pi)),
                velocity=float(tracks.speed[k, j]),
                time_step=first + n,
            )
            for n, k in enumerate(rows)
        ]
        prediction = TrajectoryPrediction(Trajectory(first + 1, states[1:]), shape)
        out.append(DynamicObstacle(j + 1, ObstacleType.MOTORVESSEL, shape, states[0], prediction))
    return out


def judge_commonocean(tracks: EncounterTracks, *, dt: float = MONITOR_DT_S) -> CommonOceanVerdict:
    """Judge own ship (column 0) against every target with commonocean-rules' R_G3-R_G6.

    Args:
        tracks: The tracks (own ship first); resampled to ``dt`` by nearest time.
        dt: The monitor's step, seconds (its rules count steps of 10 s).

    Raises:
        DependencyNotInstalled: commonocean-rules is not installed.
    """
    if not commonocean_available():
        raise DependencyNotInstalled(
            "the commonocean judge needs commonocean-rules: see docs/maritime.md "
            "(make judge-deps installs it without touching numpy)"
        )
    from pathlib import Path

    _shapely_shim()
    import rules
    from rules.common.helper import OperatingMode, load_yaml
    from rules.common.utils_ship import create_scenario_vehicles
    from rules.monitor.traffic_rule_dispatcher_ship import TrafficRuleDispatcher

    folder = Path(rules.__file__).parent
    config = load_yaml(str(folder / "config_ship.yaml"))
    spec = load_yaml(str(folder / "traffic_rules_ship.yaml"))
    sim = dict(config["simulation_param"], dt=dt, generate_viz=False)
    ego_param = dict(config["ego_vehicle_param"])
    sets = {"F_ENC": list(COMMONOCEAN_RULES)}
    obstacles = _obstacles(tracks, dt)
    broken: dict[str, tuple[str, ...]] = {name: () for name in tracks.names[1:]}
    if len(obstacles) < 2 or obstacles[0].obstacle_id != 1:
        return CommonOceanVerdict(COMMONOCEAN_JUDGE, broken)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dispatcher = TrafficRuleDispatcher(
            spec["traffic_rules_forward"], sets, sim, dict(spec["traffic_rules_param"], dt=dt),
            ["F_ENC"], list(COMMONOCEAN_RULES), OperatingMode.MONITOR, config["constraint_param"],
        )  # fmt: skip
        ego, others = create_scenario_vehicles(
            obstacles[0], ego_param, dict(config["other_vehicles_param"]), obstacles
        )
        result = dispatcher.evaluate_trajectory(ego, others, (0, 1), OperatingMode.MONITOR)
    for key, ok in result.items():
        rule_id, _, vehicle = key.partition("_veh_")
        if ok is False and vehicle and rule_id in COMMONOCEAN_RULES:
            name = tracks.names[int(vehicle) - 1]
            broken[name] = tuple(sorted({*broken[name], COMMONOCEAN_RULES[rule_id]}))
    return CommonOceanVerdict(COMMONOCEAN_JUDGE, broken)
