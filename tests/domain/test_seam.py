"""The generic trace recorder and managed fleet, driven on the toy domain."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from save_odd.domain import registry
from save_odd.domain.fleet import ManagedSimulatorFleet
from save_odd.domain.traces import check_episodes, record_traces, trace_frame
from save_odd.errors import LimitError, ScenarioError
from save_odd.odd import ODD

HERE = Path(__file__).resolve().parent
SCENARIO = HERE / "toy" / "scenario.yaml"


@pytest.fixture
def toy(monkeypatch: pytest.MonkeyPatch) -> Any:
    """The toy domain, registered as ``toy``."""
    monkeypatch.syspath_prepend(str(HERE))
    monkeypatch.setitem(registry.BUILTIN_DOMAINS, "toy", "toy_domain:TOY")
    yield registry.get_domain("toy")
    sys.modules.pop("toy_domain", None)


def test_traces_follow_the_simulator_step_by_step(toy: Any) -> None:
    scenario = toy.read_scenario(SCENARIO)
    design = toy.parse_design("0.5")
    traces = toy.simulate_traces(scenario, design, episodes=3, seed=7)
    sim = toy.simulator(scenario, design, 3, 7)
    steps = [sim.step() for _ in range(scenario.steps)]
    xs = np.stack([s.values["x"] for s in steps])
    fails = np.stack([s.failure for s in steps])
    assert list(traces.columns) == ["episode", "step", "x", "failure"]
    assert traces["x"].dtype == np.int64 and len(traces) == 3 * scenario.steps
    assert traces["x"].tolist() == xs.T.ravel().tolist()  # episode-major
    names = np.array(toy.failure_names, dtype=object)
    assert traces["failure"].tolist() == names[fails.T.ravel()].tolist()
    # a failure ends a trace episode: every episode has at most one failure, on its last row
    for _, rows in traces.groupby("episode"):
        failed = rows["failure"] != ""
        assert failed.sum() <= 1 and (not failed.any() or failed.iloc[-1])
        assert rows["step"].tolist() == list(range(len(rows)))


def test_batches_are_seeded_streams(toy: Any) -> None:
    scenario = toy.read_scenario(SCENARIO)
    design = toy.parse_design("0.5")
    a = record_traces(toy, scenario, design, episodes=5, seed=3, batch=2)
    b = record_traces(toy, scenario, design, episodes=5, seed=3, batch=2)
    assert a.equals(b) and a["episode"].is_monotonic_increasing
    one = record_traces(toy, scenario, design, episodes=2, seed=3, batch=2)
    assert a.iloc[: len(one)].equals(one)  # the first batch runs on the seed itself


def test_one_rule_for_steps_and_episodes(toy: Any) -> None:
    scenario = toy.read_scenario(SCENARIO)
    design = toy.parse_design("0.5")
    with pytest.raises(ScenarioError, match="steps must be 1 to 100,000, got 0"):
        record_traces(toy, scenario, design, episodes=1, seed=0, steps=0)
    with pytest.raises(ScenarioError, match="episodes must be >= 1, got 0"):
        record_traces(toy, scenario, design, episodes=0, seed=0)
    with pytest.raises(ScenarioError, match="11 episodes are more than the limit of 10"):
        check_episodes(11, 10)


def test_the_memory_is_checked_before_simulating(toy: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    from save_odd.io import memory

    scenario = toy.read_scenario(SCENARIO)
    monkeypatch.setattr(memory, "available_memory", lambda: 10_000)
    with pytest.raises(LimitError, match="traces of 1000 episodes x 60 steps"):
        record_traces(toy, scenario, toy.parse_design("0.5"), episodes=1000, seed=0, steps=60)


def test_trace_frame_of_no_rows() -> None:
    frame = trace_frame({"x": np.zeros((0, 2))}, np.zeros((0, 2), np.int8), ("", "f1"))
    assert list(frame.columns) == ["episode", "step", "x", "failure"] and len(frame) == 0


class _Sim:
    n_episodes = 3

    def __init__(self) -> None:
        self.controllers: list[Any] = []
        self.actions: list[Any] = []

    def set_controller(self, design: Any) -> None:
        self.controllers.append(design)

    def step(self, action: Any = None) -> Any:
        self.actions.append(None if action is None else action.tolist())
        return "observed"


class _Ahead(ManagedSimulatorFleet):
    domain = "toy"
    mitigations = ("controller", "stay")
    actions = ("controller", "stay")
    ahead = np.array([0, 1, -1])

    def predicted_situations(self) -> Any:
        return self.ahead


def _fleet(mitigation: str = "stay", odd: ODD | None = None) -> _Ahead:
    return _Ahead(
        _Sim(),
        {"a": "A", "b": "B"},
        "a",
        mitigation=mitigation,
        odd=odd,
        lookahead_s=1.0,
    )


def test_the_fleet_switches_and_counts(toy: Any) -> None:
    fleet = _fleet()
    fleet.apply("a", ())  # already running: no switch
    fleet.apply("b", ())
    fleet.apply(None, ())  # keep
    assert fleet.sim.controllers == ["B"] and fleet.switches == 1 and fleet.controller == "b"
    with pytest.raises(ScenarioError, match=r"unknown controller 'c' \(known: a, b\)"):
        fleet.apply("c", ())
    with pytest.raises(ScenarioError, match="unknown mitigation 'brake' of the toy domain"):
        _fleet("brake")
    with pytest.raises(ScenarioError, match="initial controller 'z'"):
        _Ahead(_Sim(), {"a": 1}, "z", mitigation="stay")
    with pytest.raises(ScenarioError, match="lookahead_s must be >= 0"):
        _Ahead(_Sim(), {}, None, mitigation="stay", lookahead_s=-1.0)


def test_the_fleet_mitigates_only_where_blocked_ahead() -> None:
    odd = ODD.from_yaml(SCENARIO.parent / "odd.yaml")
    first, second = odd.situation_ids()[:2]
    fleet = _fleet(odd=odd)
    assert fleet.step() == "observed" and fleet.sim.actions == [None]  # nothing blocked
    fleet.apply(None, (second,))
    fleet.step()
    assert fleet.sim.actions[-1] == [0, 1, 0]  # only the episode heading into it stays
    fleet.apply(None, (first, second))
    fleet.step()
    assert fleet.sim.actions[-1] == [1, 1, 0]  # -1 (outside the ODD) is never blocked
    assert fleet.statistics() == {"mitigation_steps": 3, "controller_switches": 0}
    quiet = _fleet("controller", odd=odd)
    quiet.apply(None, (first, second))
    quiet.step()
    assert quiet.sim.actions == [None] and quiet.statistics()["mitigation_steps"] == 0
