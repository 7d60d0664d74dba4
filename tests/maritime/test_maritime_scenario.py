from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign, parse_controller, sample_designs
from save_odd.maritime.perturbations import Perturbation, parse_perturbation
from save_odd.maritime.scenario import load_scenario_string, read_scenario

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "maritime"
DEPLOYMENT = EXAMPLES / "deployment.yaml"
SCENARIO = EXAMPLES / "scenario.yaml"


MINIMAL = """\
vessels:
  A: {count: 2, length_m: [100, 200], max_speed_ms: [4, 6], turn_rate_dps: [1, 2],
      perception_m: [2000, 3000]}
  B: {count: 3, length_m: [10, 20], max_speed_ms: [6, 10], turn_rate_dps: [3, 6],
      perception_m: [1000, 1500]}
"""


def test_examples_read() -> None:
    pre, dep = read_scenario(SCENARIO), read_scenario(DEPLOYMENT)
    assert pre.perturbations == () and pre.steps == 600
    assert [p.name for p in dep.perturbation_list()] == ["reckless", "speedup", "crowd"]
    assert pre.properties == dep.properties
    assert pre.properties == ('P<=0.15 [ F<=120 "f1" ]', 'P<=0.1 [ F<=120 "f2" ]')
    assert pre.odd_path() == SCENARIO.parent / "odd.yaml" and pre.odd_path().exists()
    assert dep.vessels["A"] == pre.vessels["A"]


def test_minimal_defaults() -> None:
    sc = load_scenario_string(MINIMAL)
    assert sc.time_step_s == 1.0 and sc.mass.perception_m == 1500.0
    assert sc.vessels["B"].count == 3


@pytest.mark.parametrize(
    ("text", "line", "field", "message"),
    [
        (MINIMAL + "time_step_s: -1\n", 6, "time_step_s", "greater than 0"),
        (MINIMAL.replace("[100, 200]", "[300, 200]"), 2, "vessels.A.length_m", "low <= high"),
        (MINIMAL + "thresholds:\n  reaction_tme_s: 3\n", 7, "thresholds.reaction_tme_s", "Extra"),
        (MINIMAL + "perturbations:\n  - {name: warp, factor: 2}\n", 7, "perturbations[0].name", ""),
        (MINIMAL.replace("count: 3", "count: many"), 4, "vessels.B.count", "integer"),
        (
            MINIMAL + 'properties:\n  - P<=0.2 [ F<=120 "f1" ]\n  - P<=0.2 [ F<=12O "f2" ]\n',
            8,
            "properties[1]",
            "not a PCTL property",
        ),
        (MINIMAL + "properties: P<=0.2\n", 6, "properties", "valid tuple"),
    ],
)
def test_errors_name_line_and_field(text: str, line: int, field: str, message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario_string(text, source="s.yaml")
    assert f"s.yaml, line {line}, {field}" in str(err.value)
    assert message in str(err.value)


def test_missing_type_and_bad_yaml(tmp_path: Path) -> None:
    only_a = MINIMAL.split("  B:")[0]
    with pytest.raises(ScenarioError, match="both types A and B"):
        load_scenario_string(only_a)
    bad = tmp_path / "bad.yaml"
    bad.write_text("vessels: [\n", encoding="utf-8")
    with pytest.raises(ScenarioError, match=r"bad\.yaml, line \d+: not valid YAML"):
        read_scenario(bad)
    with pytest.raises(ScenarioError, match="cannot read"):
        read_scenario(tmp_path / "missing.yaml")


def test_properties_default_empty() -> None:
    assert load_scenario_string(MINIMAL).properties == ()
    sc = load_scenario_string(MINIMAL + 'properties: ["P<=0.2 [ F<=120 \\"f1\\" ]"]\n')
    assert sc.properties == ('P<=0.2 [ F<=120 "f1" ]',)


def test_reckless_perturbation() -> None:
    assert parse_perturbation("reckless:0.5@150") == Perturbation("reckless", 0.5, 150.0)
    with pytest.raises(ScenarioError, match="fraction"):
        parse_perturbation("reckless:2@0")


def test_parse_perturbations() -> None:
    assert parse_perturbation("speedup:1.5@300") == Perturbation("speedup", 1.5, 300.0)
    assert parse_perturbation(" decelerate : 0.2 @ 300s ") == Perturbation("decelerate", 0.2, 300.0)
    assert parse_perturbation("crowd:14@300").factor == 14
    assert parse_perturbation("oversize:2@0").spec() == "oversize:2@0"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("speedup", "NAME:FACTOR@TIME"),
        ("speedup:1.5", "NAME:FACTOR@TIME"),
        ("warp:2@3", "unknown name 'warp'"),
        ("speedup:0@3", "factor must be > 0"),
        ("crowd:2.5@3", "vessel count"),
        ("decelerate:1.5@3", "must be < 1"),
        ("speedup:1.e.5@3", "numbers"),
    ],
)
def test_bad_perturbations(text: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        parse_perturbation(text)


def test_controller_parse_and_sample() -> None:
    d = parse_controller("0.5, 1, 2.5")
    assert d == ControllerDesign(0.5, 1.0, 2.5) and d.label == "0.5,1,2.5"
    assert parse_controller(d.label + ",crash").crash_stop
    for bad in ("1,2", "1,2,x", "1,2,3,4", "-1,1,1"):
        with pytest.raises(ScenarioError):
            parse_controller(bad)
    a = sample_designs(20, rng=np.random.default_rng(0))
    b = sample_designs(20, rng=np.random.default_rng(0))
    assert a == b and len({x.w_a for x in a}) == 20
    w = np.array([x.weights() for x in a])
    assert (w >= 0).all() and (w <= 3).all()
    mixed = sample_designs(40, rng=np.random.default_rng(1), crash_stop=None)
    assert {x.crash_stop for x in mixed} == {True, False}


@pytest.mark.parametrize(
    ("extra", "where", "message"),
    [
        ("seed: -1\n", "line 6, seed", "must be a whole number in [0, "),
        ("horizon_s: .inf\n", "line 6, horizon_s", "finite number greater than 0, got inf"),
        ("world_m: .nan\n", "line 6, world_m", "got nan"),
        ("mass: {length_m: .inf}\n", "line 6, mass.length_m", "got inf"),
        ("thresholds: {collision_margin_m: -.inf}\n", "thresholds.collision_margin_m", "-inf"),
        ("time_step_s: 1e-6\n", "s.yaml", "at most 100,000 steps, got 600 / 1e-06"),
        (
            "perturbations:\n  - {name: speedup, factor: .inf}\n",
            "line 7, perturbations[0]",
            "speedup: factor must be > 0 (and at most 100), got inf",
        ),
        (
            "perturbations:\n  - {name: crowd, factor: 1000000000}\n",
            "line 7, perturbations[0]",
            "crowd: factor must be a vessel count, a whole number 1 to 64, got 1000000000",
        ),
        (
            "perturbations:\n  - {name: reckless, factor: 0.5, at_s: .inf}\n",
            "line 7, perturbations[0]",
            "reckless: time must be a finite number at least 0, got inf",
        ),
    ],
)
def test_numbers_in_the_file_must_be_finite_and_bounded(
    extra: str, where: str, message: str
) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario_string(MINIMAL + extra, source="s.yaml")
    assert where in str(err.value) and message in str(err.value)


def test_vessel_ranges_must_be_finite() -> None:
    with pytest.raises(ScenarioError, match=r"vessels\.A\.length_m: .*0 < low <= high"):
        load_scenario_string(MINIMAL.replace("[100, 200]", "[100, .inf]"))


@pytest.mark.parametrize(
    ("spec", "name", "factor", "at_s"),
    [
        ("speedup:1e999@0", "speedup", math.inf, 0.0),
        ("crowd:1000000000@0", "crowd", 1e9, 0.0),
        ("oversize:101@0", "oversize", 101.0, 0.0),
        ("speedup:2@1e999", "speedup", 2.0, math.inf),
        ("decelerate:0@5", "decelerate", 0.0, 5.0),
    ],
)
def test_cli_and_file_perturbations_share_one_rule(
    spec: str, name: str, factor: float, at_s: float
) -> None:
    """``--perturb`` text and a scenario file's perturbation fail with the same message."""
    with pytest.raises(ScenarioError) as cli:
        parse_perturbation(spec)
    yaml_at = "inf" if math.isinf(at_s) else f"{at_s}"
    yaml_factor = ".inf" if math.isinf(factor) else f"{factor}"
    text = f"perturbations:\n  - {{name: {name}, factor: {yaml_factor}, at_s: {yaml_at}}}\n"
    text = text.replace("at_s: inf", "at_s: .inf")
    with pytest.raises(ScenarioError) as file:
        load_scenario_string(MINIMAL + text, source="s.yaml")
    problem = str(file.value).split("perturbations[0]: ", 1)[1]
    assert str(cli.value).endswith(problem)
    with pytest.raises(ScenarioError) as direct:
        Perturbation(name, factor, at_s)  # type: ignore[arg-type]
    assert str(direct.value).endswith(problem)


def test_regimes_read_and_default_to_the_counts() -> None:
    sc = load_scenario_string(
        MINIMAL + "regimes:\n  - {share: 0.75, counts: {A: 0.5, B: 1}}\n  - {share: 0.25}\n"
    )
    assert sc.regime_counts() == ((0.75, 0.25), ((0.5, 1.0), (2.0, 3.0)))
    assert load_scenario_string(MINIMAL).regime_counts() == ((1.0,), ((2.0, 3.0),))


@pytest.mark.parametrize(
    ("regimes", "message"),
    [
        ("[{share: 0.5}, {share: 0.4}]", "the shares must sum to 1, got 0.9"),
        ("[{share: 1, counts: {B: 4}}]", "regimes[0].counts.B: 4 vessels, more than vessels.B"),
        (
            "[{share: 1, counts: {B: -1}}]",
            "regimes[0].counts.B: must be a finite number in [0, 64]",
        ),
        ("[{share: 0}, {share: 1}]", "regimes[0].share: must be a finite number in (0, 1]"),
        ("[{share: 1, counts: {C: 1}}]", "regimes[0].counts.C"),
        ("[{share: 1, crowd: 2}]", "Extra"),
    ],
)
def test_bad_regimes_are_one_line(regimes: str, message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario_string(MINIMAL + f"regimes: {regimes}\n", source="s.yaml")
    text = str(err.value)
    assert "s.yaml" in text and message in text and "\n" not in text
