from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from save_odd.domain.deploy import auto_designs, deploy_perturbations, load_portfolio, run_deploy
from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.deploy import FleetSystem
from save_odd.maritime.domain import MARITIME
from save_odd.maritime.perturbations import DEFAULT_PERTURBATIONS
from save_odd.maritime.scenario import read_scenario
from save_odd.runtime import Knowledge, RuntimeConfig

from .conftest import DEPLOYMENT

STRICT = RuntimeConfig(properties=('P<0.0001 [ F<50 "f1" ]',), max_sinks=4)


@pytest.fixture(scope="module")
def portfolio(tmp_path_factory, scenario):
    quick = scenario.model_copy(update={"horizon_s": 60.0})
    return auto_designs(
        MARITIME, quick, tmp_path_factory.mktemp("designs"), n_designs=2, episodes=2
    )


def test_missing_designs_folder(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        load_portfolio(MARITIME, tmp_path / "nope")


def test_the_portfolio_carries_each_design_s_efficiency(portfolio):
    """``rank: efficient`` reads the study's progress per hour from the portfolio."""
    report = json.loads((portfolio.folder / "report.json").read_text())
    expected = {f"design_{r['index']:02d}": r["efficiency"] for r in report["designs"]}
    assert set(portfolio.efficiency) == set(portfolio.designs)
    assert portfolio.efficiency == pytest.approx(expected)


def test_default_perturbation(scenario):
    specs = ["reckless:1@150", "speedup:2@150", "crowd:6@150"]
    assert [p.spec() for p in deploy_perturbations(MARITIME, scenario)] == specs
    assert list(DEFAULT_PERTURBATIONS) == specs
    assert len(deploy_perturbations(MARITIME, scenario, ["crowd:3@10"])) == 1
    dep = read_scenario(DEPLOYMENT)
    assert [
        p.spec() for p in deploy_perturbations(MARITIME, dep)
    ] == specs  # the same, from the file


def test_default_perturbation_raises_learned_f2(scenario):
    """The deployment perturbations raise the learned P(f2) of a cautious design-time design."""
    from save_odd.engine import check
    from save_odd.maritime.traces import simulate_traces
    from save_odd.odd import ODD
    from save_odd.scg import AugmentedSCG

    odd = ODD.from_yaml(scenario.odd_path())
    design = ControllerDesign(1.911, 0.8094, 0.1229)  # design_00 of the auto study: safe
    prop = ['P<=1 [ F<=120 "f2" ]']
    at_once = [dataclasses.replace(p, at_s=0.0) for p in deploy_perturbations(MARITIME, scenario)]
    mean_f2, seen_f2 = [], []
    for perturbations in ([], at_once):
        traces = simulate_traces(
            scenario, design, episodes=24, seed=11, steps=300, perturbations=perturbations
        )
        scg = AugmentedSCG.from_traces(odd, traces, alpha=0.1)
        values = np.array(check(scg, prop).values)[:, 0]
        visits = np.asarray(scg.counts)[: scg.n_situations].sum(axis=1)
        mean_f2.append(float((values * visits).sum() / visits.sum()))  # visit-weighted
        seen_f2.append(int((traces["failure"] == "f2").sum()))
    assert mean_f2[1] > 2 * mean_f2[0]
    assert seen_f2[1] > seen_f2[0]


def test_unknown_mitigation(tmp_path, scenario, portfolio):
    from save_odd.maritime.simulator import MaritimeSim

    sim = MaritimeSim(scenario, ControllerDesign(1, 1, 1), 2, 0)
    with pytest.raises(ScenarioError, match="unknown mitigation"):
        FleetSystem(sim, portfolio.designs, mitigation="anchor")
    with pytest.raises(ScenarioError, match="unknown mitigation"):
        run_deploy(MARITIME, scenario, portfolio, tmp_path, seeds=1, steps=2, mitigation="anchor")


@pytest.mark.parametrize(
    "mitigation", ["crash-stop", "starboard", "slow-down", "controller", "predictive"]
)
def test_deploy_writes_run_folder_and_adapts(tmp_path, scenario, portfolio, mitigation):
    perts = deploy_perturbations(MARITIME, scenario, ["speedup:1.5@10"])
    r = run_deploy(
        MARITIME,
        scenario,
        portfolio,
        tmp_path,
        seeds=3,
        steps=40,
        perturbations=perts,
        config=STRICT,
        mitigation=mitigation,
    )
    assert r.metrics["mitigation"] == mitigation
    assert r.metrics["save"]["first_adaptation_s"] is not None
    if mitigation == "controller":
        assert r.save.mitigations == 0
    if mitigation == "predictive":  # every step told to mitigate is one manoeuvre's step
        assert sum(r.metrics["save"]["manoeuvre_steps"].values()) == r.save.mitigations > 0
    else:
        assert r.metrics["save"]["manoeuvre_steps"] == {}
    for name in ("events.jsonl", "knowledge.sqlite", "timeline.json", "timeline.png"):
        assert (tmp_path / name).is_file()
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    for arm in ("baseline", "save"):
        assert {"f1", "f2", "violations"} <= set(metrics[arm])
    assert metrics["latency_ms"]["iterations"] == 3 * 40
    assert metrics["save"]["adaptations"] >= 1  # the strict property is violated at once
    assert metrics["baseline"]["adaptations"] == 0
    assert metrics["baseline"]["detections"] >= 1
    timeline = json.loads((tmp_path / "timeline.json").read_text())
    req = timeline["requirements"][0]
    assert req["detected_s"] is not None and req["adapted_s"] is not None
    assert len(timeline["seeds"]) == 3
    lines = [json.loads(x) for x in (tmp_path / "events.jsonl").read_text().splitlines()]
    assert sum(x["type"] == "event" for x in lines) >= 3 * 40
    assert any(x["type"] == "decision" and x["kind"] == "adapt" for x in lines)
    states = portfolio.scgs[portfolio.initial].states
    with Knowledge.open(
        tmp_path / "knowledge.sqlite",
        config=STRICT,
        states=states,
        n_situations=17,
        base_counts=[[0.0]],
    ) as kb:
        assert kb.state.last_seq == 3 * 40
        assert kb.state.blocked == r.save.decisions[-1].blocked != ()


def test_cli_missing_designs_is_one_line(tmp_path, capsys):
    from save_odd.cli.app import run_app

    from .conftest import SCENARIO

    argv = ["deploy", str(SCENARIO), "--designs", str(tmp_path / "x"), "--out", str(tmp_path)]
    assert run_app(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "does not exist" in err and len(err.splitlines()) == 1


def test_predictive_deploy_is_deterministic_per_seed(tmp_path, scenario, portfolio):
    perts = deploy_perturbations(MARITIME, scenario, ["speedup:1.5@10"])
    runs = [
        run_deploy(
            MARITIME,
            scenario,
            portfolio,
            tmp_path / name,
            seeds=3,
            steps=40,
            seed=seed,
            perturbations=perts,
            config=STRICT,
            mitigation="predictive",
        )
        for name, seed in (("a", 4), ("b", 4), ("c", 5))
    ]
    a, b, c = (r.save for r in runs)
    assert np.array_equal(a.failures, b.failures) and a.mitigations == b.mitigations
    assert a.statistics == b.statistics  # manoeuvre_steps and manoeuvre_changes
    assert np.array_equal(runs[0].baseline.failures, runs[1].baseline.failures)
    assert a.mitigations > 0 and c.mitigations > 0


def test_predictive_fleet_tells_only_blocked_episodes(scenario, portfolio):
    from save_odd.maritime.simulator import MaritimeSim
    from save_odd.odd import ODD

    odd = ODD.from_yaml(scenario.odd_path())
    sim = MaritimeSim(scenario, portfolio.designs[portfolio.initial], 4, 3)
    fleet = FleetSystem(sim, portfolio.designs, mitigation="predictive")
    assert not fleet.mitigating(odd, 10.0).any()  # nothing blocked: nothing to keep out of
    fleet.apply(None, tuple(s.id for s in odd.situations))  # everything blocked
    told = fleet.mitigating(odd, 10.0)
    assert told.all() and fleet.manoeuvre_steps == {"crash-stop": 4}
    fleet.step(told)
    assert sim.crashing.all()
    fleet.apply(None, ())
    assert not fleet.mitigating(odd, 10.0).any() and fleet.manoeuvre_changes == 8


def test_cli_unknown_mitigation_is_one_line(tmp_path, capsys):
    from save_odd.cli.app import run_app

    from .conftest import SCENARIO

    argv = ["deploy", str(SCENARIO), "--mitigation", "anchor", "--out", str(tmp_path)]
    assert run_app(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "predictive" in err and "anchor" in err and len(err.splitlines()) == 1
