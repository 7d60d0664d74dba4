from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from save_odd.domain import (
    Design,
    Domain,
    DomainScenario,
    ManagedFleet,
    Perturbation,
    Simulator,
)
from save_odd.driving import scene
from save_odd.driving.domain import DRIVING
from save_odd.driving.scenario import DrivingScenario
from save_odd.errors import DependencyNotInstalled
from save_odd.odd import ODD
from save_odd.runtime.managed import ManagedSystem


def test_domain_objects_satisfy_the_protocols(small: DrivingScenario, odd: ODD) -> None:
    pytest.importorskip("highway_env", reason="the driving extra is not installed")
    assert isinstance(DRIVING, Domain)
    assert isinstance(small, DomainScenario)
    design = DRIVING.sample_designs(1, np.random.default_rng(0))[0]
    assert isinstance(design, Design)
    assert isinstance(DRIVING.parse_perturbation("faster:1.2@5"), Perturbation)
    sim = DRIVING.simulator(small, design, 1, 0)
    assert isinstance(sim, Simulator)
    fleet = DRIVING.fleet(
        small,
        {"a": design},
        "a",
        episodes=1,
        seed=0,
        perturbations=[],
        mitigation=DRIVING.default_mitigation,
        odd=odd,
        lookahead_s=2.0,
    )
    assert isinstance(fleet, ManagedFleet) and isinstance(fleet, ManagedSystem)


def test_domain_attributes_agree(odd: ODD) -> None:
    assert DRIVING.name == "driving"
    assert DRIVING.failure_names[0] == "" and set(DRIVING.failure_names[1:]) == set(odd.failures)
    assert DRIVING.actions[0] == "controller"
    assert DRIVING.default_mitigation in DRIVING.mitigations
    for text in DRIVING.default_perturbations:
        assert DRIVING.parse_perturbation(text).spec() == text
    observed = {a.bins.observe for a in odd.attributes if a.bins is not None}
    assert observed | set(odd.spec.out_of_odd) <= set(DRIVING.observations)


def test_designs_round_trip_through_the_domain() -> None:
    for d in DRIVING.sample_designs(3, np.random.default_rng(1)):
        assert DRIVING.parse_design(d.label) == d


def test_import_is_light() -> None:
    code = (
        "import sys, save_odd.driving, save_odd.driving.traces; "
        "print(any(m.split('.')[0] in ('highway_env', 'gymnasium', 'pygame', 'pandas') "
        "for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_missing_highway_env_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    real = scene.importlib.import_module

    def fake(name: str, package: str | None = None) -> object:
        if name.split(".")[0] == "highway_env":
            raise ImportError(name)
        return real(name, package)

    monkeypatch.setattr(scene.importlib, "import_module", fake)
    with pytest.raises(DependencyNotInstalled, match=r"pip install 'save-odd\[driving\]'"):
        scene.require_highway_env()


def test_defaults_are_the_example_requirements(scenario: DrivingScenario) -> None:
    from save_odd.driving.domain import DEFAULT_PROPERTIES

    assert scenario.properties == DEFAULT_PROPERTIES
    assert DRIVING.parse_design(DRIVING.default_design).label == DRIVING.default_design
