from __future__ import annotations

import numpy as np
import pytest

from save_odd.driving.controller import DrivingDesign
from save_odd.driving.fleet import MITIGATIONS, DrivingFleet, predicted_situations
from save_odd.driving.scenario import DrivingScenario
from save_odd.driving.simulator import DrivingSim
from save_odd.errors import ScenarioError
from save_odd.odd import ODD

pytest.importorskip("highway_env", reason="the driving extra is not installed")

DESIGNS = {"calm": DrivingDesign(), "eager": DrivingDesign(time_gap_s=0.6, speed_ms=30.0)}


def fleet(small: DrivingScenario, odd: ODD, mitigation: str = "slow-down") -> DrivingFleet:
    sim = DrivingSim(small, DESIGNS["eager"], 2, seed=1)
    return DrivingFleet(sim, DESIGNS, "eager", odd=odd, mitigation=mitigation, lookahead_s=2.0)


def test_nothing_blocked_nothing_mitigated(small: DrivingScenario, odd: ODD) -> None:
    f = fleet(small, odd)
    f.apply(None, ())
    for _ in range(3):
        f.step()
    assert f.statistics()["mitigation_steps"] == 0


def test_blocked_situation_ahead_is_mitigated(small: DrivingScenario, odd: ODD) -> None:
    f = fleet(small, odd)
    f.apply(None, tuple(odd.situation_ids()))  # every situation blocked: always one ahead
    ahead = predicted_situations(f.sim, odd, f.lookahead_s)
    assert f.mitigating().tolist() == (ahead >= 0).tolist()
    for _ in range(4):
        f.step()
    assert f.statistics()["mitigation_steps"] > 0


def test_mitigation_changes_the_run(small: DrivingScenario, odd: ODD) -> None:
    plain, slowed = fleet(small, odd), fleet(small, odd)
    slowed.apply(None, tuple(odd.situation_ids()))
    a = [plain.step() for _ in range(6)]
    b = [slowed.step() for _ in range(6)]
    assert any(
        not np.array_equal(x.values["headway_s"], y.values["headway_s"])
        for x, y in zip(a, b, strict=True)
    )


def test_only_the_blocked_one_triggers(small: DrivingScenario, odd: ODD) -> None:
    f = fleet(small, odd)
    ahead = predicted_situations(f.sim, odd, f.lookahead_s)
    ids = odd.situation_ids()
    target = ids[int(ahead[0])] if ahead[0] >= 0 else ids[0]
    f.apply(None, (target,))
    expected = [a >= 0 and ids[int(a)] == target for a in ahead]
    assert f.mitigating().tolist() == expected


def test_controller_switch(small: DrivingScenario, odd: ODD) -> None:
    f = fleet(small, odd)
    f.apply("calm", ())
    f.apply("calm", ())  # idempotent
    assert f.statistics()["controller_switches"] == 1 and f.sim.design == DESIGNS["calm"]
    with pytest.raises(ScenarioError, match="unknown controller"):
        f.apply("wild", ())


def test_controller_mitigation_never_intervenes(small: DrivingScenario, odd: ODD) -> None:
    f = fleet(small, odd, "controller")
    f.apply(None, tuple(odd.situation_ids()))
    f.step()
    assert f.statistics()["mitigation_steps"] == 0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"mitigation": "brake-hard"}, "unknown mitigation"),
        ({"initial": "none"}, "initial controller"),
        ({"lookahead_s": -1.0}, "lookahead_s"),
    ],
)
def test_bad_fleet(
    small: DrivingScenario, odd: ODD, kwargs: dict[str, object], message: str
) -> None:
    args: dict[str, object] = {"initial": "calm", "odd": odd, **kwargs}
    sim = DrivingSim(small, DrivingDesign(), 1, seed=0)
    with pytest.raises(ScenarioError, match=message):
        DrivingFleet(sim, DESIGNS, **args)  # type: ignore[arg-type]


def test_every_mitigation_runs(small: DrivingScenario, odd: ODD) -> None:
    """Each mitigation steps the fleet, and all but ``controller`` intervene when blocked."""
    assert "controller" in MITIGATIONS and len(MITIGATIONS) > 1
    for m in MITIGATIONS:
        f = fleet(small, odd, m)
        f.apply(None, tuple(odd.situation_ids()))  # every situation blocked
        steps = [f.step() for _ in range(4)]
        assert all(np.isfinite(s.values["headway_s"]).all() for s in steps), m
        intervened = f.statistics()["mitigation_steps"] > 0
        assert intervened == (m != "controller"), m
