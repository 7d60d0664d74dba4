"""The maritime case study behind the domain interface (save_odd.maritime.domain)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from save_odd.domain import (
    Design,
    Domain,
    DomainScenario,
    FleetStep,
    ManagedFleet,
    Perturbation,
    Simulator,
)
from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.domain import MARITIME, as_controller, as_perturbations, as_scenario
from save_odd.maritime.manoeuvres import CRASH_STOP
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.simulator import MaritimeSim
from save_odd.odd import ODD

DESIGN = ControllerDesign(1.0, 0.5, 2.0)


def test_maritime_implements_the_interface(scenario: Scenario) -> None:
    assert isinstance(MARITIME, Domain) and isinstance(scenario, DomainScenario)
    assert isinstance(DESIGN, Design) and isinstance(
        MARITIME.parse_perturbation("crowd:2@5"), Perturbation
    )
    assert isinstance(MARITIME.simulator(scenario, DESIGN, 2, 0), Simulator)
    assert MARITIME.failure_names == ("", "f1", "f2")
    assert MARITIME.observations == ("count_a", "count_b", "ttc_s", "closing_kn", "giveway_ok")
    assert MARITIME.parse_design(MARITIME.default_design).label == "1,1,1"
    assert pickle.loads(pickle.dumps(MARITIME)) is MARITIME  # by name, for workers


def test_design_params_and_label_read_back() -> None:
    crash = ControllerDesign(1.5, 0.25, 3.0, crash_stop=True)
    assert crash.params() == {"w_a": 1.5, "w_b": 0.25, "w_goal": 3.0, "crash_stop": True}
    assert MARITIME.parse_design(crash.label) == crash


def test_sampled_designs_are_the_papers(scenario: Scenario) -> None:
    from save_odd.maritime.controller import sample_designs

    ours = MARITIME.sample_designs(5, np.random.default_rng(7))
    assert ours == sample_designs(5, rng=np.random.default_rng(7), crash_stop=False)


def test_the_simulator_is_maritime_sim(short_scenario: Scenario) -> None:
    """reset/step give MaritimeSim's observations; an action code is a manoeuvre."""
    adapter = MARITIME.simulator(short_scenario, DESIGN, 3, 5)
    sim = MaritimeSim(short_scenario, DESIGN, 3, 5)
    first = adapter.reset(seed=5)
    assert first.step == 0 and set(first.values) == set(MARITIME.observations)
    assert adapter.n_episodes == 3 and adapter.dt == short_scenario.time_step_s
    for _ in range(20):
        a, b = adapter.step(), sim.step()
        assert np.array_equal(a.values["ttc_s"], b.ttc_s)
        assert np.array_equal(a.values["count_a"], b.count_a)
        assert np.array_equal(a.failure, b.failure)
    action = np.array([CRASH_STOP, 0, 0], dtype=np.int8)
    adapter.step(action)
    inner = adapter.sim
    assert inner.crashing.tolist() == [True, False, False]
    adapter.set_controller(ControllerDesign(0.0, 0.0, 1.0))
    assert inner.weights[:, 2].tolist() == [1.0, 1.0, 1.0]


def test_the_fleet_is_a_managed_fleet(scenario: Scenario) -> None:
    odd = ODD.from_yaml(scenario.odd_path())
    fleet = MARITIME.fleet(
        scenario,
        {"a": DESIGN, "b": ControllerDesign(0.1, 0.1, 0.1)},
        "a",
        episodes=4,
        seed=3,
        perturbations=[],
        mitigation="crash-stop",
        odd=odd,
        lookahead_s=10.0,
    )
    assert isinstance(fleet, ManagedFleet)
    step = fleet.step()
    assert isinstance(step, FleetStep) and step.failure.shape == (4,)
    assert step.count_a is step.values["count_a"] and step.min_gap_m.shape == (4,)  # as before
    assert fleet.statistics()["mitigation_steps"] == 0  # nothing blocked
    fleet.apply("b", tuple(s.id for s in odd.situations))  # everything blocked
    fleet.step()
    stats = fleet.statistics()
    assert stats["controller_switches"] == 1 and stats["mitigation_steps"] == 4


def test_scenario_without_perturbations() -> None:
    from save_odd.maritime.scenario import read_scenario

    from .conftest import DEPLOYMENT

    dep = read_scenario(DEPLOYMENT)
    assert [p.name for p in dep.perturbations] == ["reckless", "speedup", "crowd"]
    assert dep.without_perturbations().perturbations == ()
    kept = dep.without_perturbations({"speedup"})
    assert [p.name for p in kept.perturbations] == ["reckless", "crowd"]
    assert kept.domain == "maritime"


class _Foreign:
    label = "x"
    name = "elsewhere"

    def spec(self) -> str:
        return "push:1@2"


@pytest.mark.parametrize(
    ("convert", "words"),
    [
        (as_controller, "design 'x' is not a maritime controller design"),
        (as_scenario, "scenario 'elsewhere' is not a maritime scenario"),
        (lambda f: as_perturbations([f]), "perturbation 'push:1@2' is not a maritime"),
    ],
)
def test_another_domains_objects_are_one_line(convert: object, words: str) -> None:
    with pytest.raises(ScenarioError, match=words):
        convert(_Foreign())  # type: ignore[operator]
