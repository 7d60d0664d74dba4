"""Every default once: the paper's properties, the fallback rule, look-ahead, seeds, names."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from save_odd.domain import defaults
from save_odd.domain.defaults import (
    PAPER_PROPERTIES,
    batch_seed,
    check_mitigation,
    check_steps,
    design_name,
    design_scg_file,
    design_seed,
    lookahead_s,
    resolve_properties,
    step_limit,
    stream_seed,
)
from save_odd.errors import ScenarioError

ROOT = Path(__file__).resolve().parents[2]


def test_the_paper_properties_are_the_authors() -> None:
    """Φ1/Φ2 as the authors' artefacts write them (``F<50``, bounds <0.99 and <0.95)."""
    from save_odd.engine import normalise_properties
    from save_odd.experiments.rq1 import authors_properties

    ours = [str(p) for p in normalise_properties(list(PAPER_PROPERTIES))]
    assert ours == [str(p) for p in authors_properties()]
    assert "F<50" in (ROOT / "src/save_odd/data/paper/README.md").read_text()


def test_every_module_uses_the_one_definition() -> None:
    from save_odd.maritime.designs import PAPER_PROPERTIES as maritime
    from save_odd.maritime.domain import MARITIME
    from save_odd.report.run import DEFAULT_PROPERTIES as report
    from save_odd.runtime import DEFAULT_PROPERTIES as runtime
    from save_odd.runtime import RuntimeConfig

    assert maritime is report is runtime is PAPER_PROPERTIES is MARITIME.default_properties
    assert RuntimeConfig().properties is PAPER_PROPERTIES


class _Domain:
    name = "other"
    mitigations = ("controller", "brake")
    default_properties = ('P<=0.5 [ F<=10 "f2" ]',)


class _Scenario:
    def __init__(self, properties: tuple[str, ...] = ()) -> None:
        self.properties = properties


def test_the_fallback_rule() -> None:
    given, own = ('P<=0.1 [ F<=3 "f1" ]',), ('P<=0.2 [ F<=3 "f1" ]',)
    assert resolve_properties(_Domain(), _Scenario(own), given) == given
    assert resolve_properties(_Domain(), _Scenario(own)) == own
    assert resolve_properties(_Domain(), _Scenario(), ()) == _Domain.default_properties


def test_a_driving_scenario_never_falls_back_to_maritime_properties() -> None:
    pytest.importorskip("highway_env")
    from save_odd.domain.deploy import deploy_config
    from save_odd.driving.domain import DRIVING
    from save_odd.driving.scenario import load_scenario_string

    sc = load_scenario_string("name: x\nhorizon_s: 10\n")
    assert sc.properties == ()
    for props in (
        resolve_properties(DRIVING, sc),
        deploy_config(DRIVING, sc).properties,
    ):
        assert props == DRIVING.default_properties == defaults.DRIVING_PROPERTIES
        assert not set(props) & set(PAPER_PROPERTIES)


def test_selection_per_domain() -> None:
    """Driving judges with robust selection (its twin is too slow), maritime with the twin."""
    pytest.importorskip("highway_env")
    from save_odd.domain.deploy import DEPLOY_SELECTION, deploy_config, deploy_selection
    from save_odd.driving.domain import DRIVING
    from save_odd.driving.scenario import load_scenario_string
    from save_odd.maritime.domain import MARITIME

    assert deploy_selection(MARITIME) == DEPLOY_SELECTION == "twin"
    assert deploy_selection(DRIVING) == defaults.DRIVING_SELECTION == "robust"
    assert deploy_selection(object()) == DEPLOY_SELECTION
    assert deploy_selection(DRIVING, "point") == "point"
    sc = load_scenario_string("name: x\nhorizon_s: 10\n")
    assert deploy_config(DRIVING, sc).selection == "robust"
    assert deploy_config(DRIVING, sc, selection="twin").selection == "twin"

    class Odd:
        default_selection = "oracle"

    with pytest.raises(ScenarioError, match="selection must be one of point, robust, twin"):
        deploy_selection(Odd())


def test_look_ahead_per_domain() -> None:
    from save_odd.maritime.domain import MARITIME

    assert lookahead_s(MARITIME) == defaults.MARITIME_LOOKAHEAD_S == 10.0
    assert lookahead_s(object()) == defaults.DEFAULT_LOOKAHEAD_S
    assert lookahead_s(MARITIME, 2.5) == 2.5
    with pytest.raises(ScenarioError, match="lookahead_s must be >= 0"):
        lookahead_s(MARITIME, -1.0)
    pytest.importorskip("highway_env")
    from save_odd.driving.domain import DRIVING

    assert lookahead_s(DRIVING) == defaults.DRIVING_LOOKAHEAD_S == 3.0


def test_mitigation_names_are_checked_in_one_place() -> None:
    known = _Domain.mitigations
    assert check_mitigation(known, "brake", domain="other") == "brake"
    with pytest.raises(ScenarioError, match=r"unknown mitigation 'pray' of the other domain"):
        check_mitigation(known, "pray", domain="other")
    with pytest.raises(ScenarioError, match=r"^--mitigation must be one of controller, brake"):
        check_mitigation(known, "pray", domain="other", option="--mitigation")


def test_step_limits_per_scenario_class() -> None:
    from save_odd.maritime.scenario import Scenario

    class Short:
        max_steps = 7

    assert step_limit(Short()) == 7 and step_limit(object()) == defaults.MAX_STEPS
    assert Scenario.max_steps == defaults.MAX_STEPS
    assert check_steps(Short(), 7) == 7
    with pytest.raises(ScenarioError, match="steps must be 1 to 7, got 8"):
        check_steps(Short(), 8)


def test_batch_streams_never_meet_other_designs() -> None:
    """``seed + b`` batches ran into the next design's seed past 1,000 batches; spawned do not."""
    seeds = {design_seed(0, i): i for i in range(20)}
    for i in range(20):
        for b in (1, 999, 1000, 1001, 5000):
            assert batch_seed(design_seed(0, i), b) not in seeds
    assert batch_seed(1000, 0) == 1000  # one batch keeps its numbers
    assert design_seed(4, 0) == 1004  # the recorded study's seeds
    assert stream_seed(3, 1) == int(np.random.SeedSequence(3, spawn_key=(1,)).generate_state(1)[0])


def test_replicates_use_the_same_scheme() -> None:
    from save_odd.experiments.campaign import replicate_seed

    assert [replicate_seed(5, r) for r in range(3)] == [stream_seed(5, r) for r in range(3)]


def test_output_names() -> None:
    assert design_name(3) == "design_03" and design_scg_file(12) == "design_12.scg.json"
    assert (defaults.REPORT_FILE, defaults.DESIGNS_FOLDER) == ("report.json", "designs")


def test_no_other_module_spells_a_default(tmp_path: Path) -> None:
    """The spelled-out defaults stand only in defaults.py (and the authors' reproduction)."""
    src = ROOT / "src" / "save_odd"
    found: dict[str, list[str]] = {}
    needles = ('F<50 "f', 'F<=50 "f', '"design_{', "seed + b", "lookahead_s: float = 10")
    for path in src.rglob("*.py"):
        if path.name == "defaults.py" and path.parent.name == "domain":
            continue
        text = path.read_text(encoding="utf-8")
        hits = [n for n in needles if n in text]
        if path.name == "config.py" and path.parent.name == "runtime":
            hits = [n for n in hits if n != 'F<50 "f']  # the one definition, below the seam
        if hits:
            found[str(path.relative_to(src))] = hits
    # docstring examples of properties in the parser and the engine are not defaults
    for name in ("pctl/parser.py", "engine/check.py", "engine/prism.py"):
        found.pop(name, None)
    assert found == {}, found
