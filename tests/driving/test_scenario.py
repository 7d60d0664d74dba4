from __future__ import annotations

from pathlib import Path

import pytest

from save_odd.driving.perturbations import DrivingPerturbation
from save_odd.driving.scenario import DrivingScenario, load_scenario_string, read_scenario
from save_odd.errors import ScenarioError
from save_odd.odd import ODD

from .conftest import DEPLOYMENT, SCENARIO


def test_examples_read() -> None:
    pre, dep = read_scenario(SCENARIO), read_scenario(DEPLOYMENT)
    assert pre.domain == dep.domain == "driving"
    assert pre.perturbation_list() == []
    assert all(isinstance(p, DrivingPerturbation) for p in dep.perturbation_list())
    assert dep.perturbation_list()
    assert pre.properties and dep.properties
    assert ODD.from_yaml(pre.odd_path()).n_situations == 36
    assert pre.steps == 40 and pre.frames == 5


def test_without_perturbations() -> None:
    dep = read_scenario(DEPLOYMENT)
    assert dep.without_perturbations().perturbations == ()
    first = dep.perturbations[0].name
    kept = dep.without_perturbations([first]).perturbations
    assert kept and all(p.name != first for p in kept)


@pytest.mark.parametrize(
    ("text", "where"),
    [
        ("lanes: 9", "line 1, lanes: Input should be less than or equal to 6"),
        ("seed: -1", "line 1, seed:"),
        ("wheels: 4", "line 1, wheels: Extra inputs are not permitted"),
        ("domain: maritime", "line 1, domain:"),
        ("time_step_s: 0.3", "simulation_frequency x time_step_s must be a whole number"),
        ("horizon_s: 0.5", "horizon_s must be at least one time step"),
        ("traffic:\n  speed_ms: [30, 20]", "line 2, traffic.speed_ms:"),
        ("thresholds:\n  headway_s: 0", "line 2, thresholds.headway_s:"),
        ("perturbations:\n  - {name: faster, factor: 9}", "line 2, perturbations[0]: faster:"),
        ("properties: ['P<=0.1 [ F<=10 \"f1\"']", "line 1, properties[0]: not a PCTL property"),
        ("- 1", "expected a mapping"),
        ("a: [", "t.yaml"),
    ],
)
def test_bad_scenarios_name_line_and_field(text: str, where: str, tmp_path: Path) -> None:
    path = tmp_path / "t.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ScenarioError) as err:
        read_scenario(path)
    message = str(err.value)
    assert message.startswith(str(path))
    assert where in message
    assert "\n" not in message


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"no\.yaml"):
        read_scenario(tmp_path / "no.yaml")


def test_defaults_and_string() -> None:
    sc = load_scenario_string("name: x")
    assert sc == DrivingScenario(name="x")
    assert sc.odd_path() == Path("odd.yaml")


def test_the_domain_default_drift_is_the_deployment_file_s() -> None:
    from save_odd.driving.perturbations import DEFAULT_PERTURBATIONS

    specs = tuple(p.spec() for p in read_scenario(DEPLOYMENT).perturbation_list())
    assert specs == DEFAULT_PERTURBATIONS
