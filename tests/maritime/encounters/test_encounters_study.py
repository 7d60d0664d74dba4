"""Encounter sets as a scenario: the cases played in turn, traces, the design study, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from save_odd.domain.study import run_designs
from save_odd.domain.traces import record_traces
from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.domain import MARITIME
from save_odd.maritime.encounters import read_encounter, run_case
from save_odd.maritime.encounters.study import EncounterScenario, EncounterSimulator
from save_odd.maritime.perturbations import parse_perturbation
from save_odd.odd import ODD

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples" / "maritime"
DESIGN = ControllerDesign(1.0, 1.0, 1.0)


def _scenario(tmp_path: Path, body: str) -> EncounterScenario:
    (tmp_path / "odd.yaml").write_text((EXAMPLES / "odd.yaml").read_text())
    for name in ("imazu01.yaml", "imazu02.yaml", "imazu19.yaml"):
        (tmp_path / name).write_text((EXAMPLES / "encounters" / name).read_text())
    path = tmp_path / "study.yaml"
    path.write_text("domain: maritime\nname: study\n" + body)
    scenario = MARITIME.read_scenario(path)
    assert isinstance(scenario, EncounterScenario)
    return scenario


def test_the_shipped_study_reads_every_imazu_case() -> None:
    scenario = MARITIME.read_scenario(EXAMPLES / "imazu-study.yaml")
    assert isinstance(scenario, EncounterScenario)
    cases = scenario.cases()
    assert [c.name for c in cases] == [f"imazu{i:02d}" for i in range(1, 23)]
    assert scenario.odd_path().exists() and scenario.steps == 2000


def test_episodes_play_the_cases_in_turn_and_observe_their_runs(tmp_path: Path) -> None:
    sc = _scenario(tmp_path, "horizon_s: 3000\nencounters: [imazu01.yaml, imazu02.yaml]\n")
    sim = EncounterSimulator(sc, DESIGN, episodes=3, seed=7)
    runs = [
        run_case(read_encounter(tmp_path / f), DESIGN) for f in ("imazu01.yaml", "imazu02.yaml")
    ]
    first = len(runs[0].t)
    seen = [sim.step() for _ in range(first + 5)]
    for k in (0, 100, first - 1):
        for name in ("count_a", "count_b", "ttc_s", "closing_kn"):
            assert seen[k].values[name][0] == runs[0].observed[name][k]
            assert seen[k].values[name][1] == runs[1].observed[name][k]
            assert seen[k].values[name][2] == runs[0].observed[name][k]  # episode 2: case 0
    assert seen[first].values["ttc_s"][0] == runs[1].observed["ttc_s"][0]  # the next case
    assert seen[first].step == first
    assert sim.reset().step == 0


def test_a_failure_ends_the_case_and_the_traces_split_there(tmp_path: Path) -> None:
    sc = _scenario(tmp_path, "horizon_s: 2500\nencounters: ['imazu19.yaml']\n")
    run = run_case(read_encounter(tmp_path / "imazu19.yaml"), DESIGN)
    first_fail = int(np.flatnonzero(run.failure)[0])
    traces = record_traces(MARITIME, sc, DESIGN, episodes=2, seed=0)
    assert len(traces) == 2 * 2500
    ep0 = traces[traces["episode"] == 0]
    assert len(ep0) == first_fail + 1 and ep0["failure"].iloc[-1] == "f1"
    assert traces["episode"].nunique() >= 4  # each episode failed at least once


def test_a_design_study_runs_on_an_encounter_set(tmp_path: Path) -> None:
    sc = _scenario(tmp_path, "horizon_s: 2000\nencounters: ['imazu0*.yaml']\n")
    designs = [ControllerDesign(1.0, 1.0, 1.0), ControllerDesign(0.0, 0.0, 1.0)]
    report = run_designs(MARITIME, sc, n_designs=2, seed=0, episodes=2,
                         out_dir=tmp_path / "designs", designs=designs)  # fmt: skip
    assert [o.label for o in report.outcomes] == [d.label for d in designs]
    assert (tmp_path / "designs" / report.outcomes[0].scg_file).exists()
    assert report.outcomes[0].rows == 2 * 2000


@pytest.mark.parametrize(
    ("body", "expected"),
    [
        ("encounters: ['nothing*.yaml']\n", "matches no file"),
        ("encounters: ['missing.yaml']\n", "missing.yaml"),
        ("encounters: ['**/imazu01.yaml']\n", "'**' is not allowed"),
        ("encounters: []\n", "at least one"),
        ("encounters: [imazu01.yaml]\nperturbations: [{name: speedup, factor: 2}]\n", "takes none"),
        ("encounters: [imazu01.yaml]\nvessels: {}\n", "vessels"),
    ],
)
def test_a_wrong_encounter_set_is_one_line(tmp_path: Path, body: str, expected: str) -> None:
    (tmp_path / "imazu01.yaml").write_text((EXAMPLES / "encounters" / "imazu01.yaml").read_text())
    path = tmp_path / "bad.yaml"
    path.write_text("domain: maritime\n" + body)
    with pytest.raises(ScenarioError) as info:
        MARITIME.read_scenario(path).cases()  # type: ignore[attr-defined]
    message = str(info.value)
    assert expected in message and "\n" not in message


def test_an_encounter_set_takes_no_perturbation_and_no_deployment(tmp_path: Path) -> None:
    sc = _scenario(tmp_path, "encounters: [imazu01.yaml]\n")
    with pytest.raises(ScenarioError, match="no perturbations"):
        MARITIME.simulator(sc, DESIGN, 1, 0, [parse_perturbation("speedup:2@10")])
    with pytest.raises(ScenarioError, match="replays scripted cases") as info:
        odd = ODD.from_yaml(sc.odd_path())
        MARITIME.fleet(sc, {"d": DESIGN}, "d", episodes=1, seed=0, perturbations=(),
                       mitigation="slow-down", odd=odd, lookahead_s=10)  # fmt: skip
    assert "\n" not in str(info.value)
