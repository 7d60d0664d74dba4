"""The generic twin on the toy domain: world means, candidates re-estimated, deploy, campaign."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.domain import registry
from save_odd.domain.deploy import DEPLOY_RANK, auto_designs, deploy_config, run_deploy
from save_odd.domain.twin import Twin, WorldMeans, WorldModel, twin_counts
from save_odd.odd import ODD
from save_odd.runtime import RuntimeConfig, runtime_estimator

HERE = Path(__file__).resolve().parent
SCENARIO = HERE / "toy" / "scenario.yaml"


@pytest.fixture
def toy(monkeypatch: pytest.MonkeyPatch) -> Any:
    """The toy domain, registered as ``toy``."""
    monkeypatch.syspath_prepend(str(HERE))
    monkeypatch.setitem(registry.BUILTIN_DOMAINS, "toy", "toy_domain:TOY")
    domain = registry.get_domain("toy")
    yield domain
    sys.modules.pop("toy_domain", None)


@settings(deadline=None, max_examples=50)
@given(
    st.lists(
        st.lists(st.one_of(st.floats(-5, 5), st.just(math.nan)), min_size=1, max_size=6),
        min_size=1,
        max_size=8,
    )
)
def test_world_means_ignore_nans(rows: list[list[float]]) -> None:
    means = WorldMeans()
    for t, row in enumerate(rows):
        means.observe(float(t), {"q": np.array(row)})
    flat = np.array([v for row in rows for v in row])
    got = means.means()
    if np.isnan(flat).all():
        assert "q" not in got
    else:
        assert got["q"] == pytest.approx(float(np.nanmean(flat)), abs=1e-9)


def test_world_means_with_a_half_life_follow_the_drift() -> None:
    means = WorldMeans(half_life_s=1.0)
    means.observe(0.0, {"q": np.array([0.0])})
    means.observe(10.0, {"q": np.array([1.0])})
    assert means.means()["q"] == pytest.approx(1.0 / (1.0 + 2.0**-10))


def test_the_toy_has_a_world(toy: Any) -> None:
    scenario = toy.read_scenario(SCENARIO)
    assert isinstance(toy, WorldModel)
    assert toy.world_perturbations(scenario, {}) == ()
    (push,) = toy.world_perturbations(scenario, {"up": 0.8})
    assert push.spec() == "push:0.8@0"
    step = toy.simulator(scenario, toy.parse_design("0.5"), 3, 0).step()
    assert set(step.world) == {"up"}


def test_twin_counts_count_as_the_loop_does(toy: Any) -> None:
    scenario = toy.read_scenario(SCENARIO)
    odd = ODD.from_yaml(scenario.odd_path())
    n = len(odd.situations) + len(odd.failures)
    design = toy.parse_design("0.5")
    kw: dict[str, Any] = {"episodes": 4, "steps": 30, "seed": 1, "n_states": n}
    calm = twin_counts(toy, scenario, design, odd, perturbations=[], **kw)
    again = twin_counts(toy, scenario, design, odd, perturbations=[], **kw)
    assert np.array_equal(calm, again)  # seeded
    # every step of every episode but the first and those after a failure is a transition
    fails = calm[:, len(odd.situations) :].sum()
    assert calm[: len(odd.situations)].sum() <= 4 * 30
    assert calm.sum() >= 4 * 29 - fails
    up = twin_counts(
        toy,
        scenario,
        design,
        odd,
        perturbations=toy.world_perturbations(scenario, {"up": 0.95}),
        **kw,
    )
    f2 = len(odd.situations) + odd.failures.index("f2")
    assert up[:, f2].sum() > calm[:, f2].sum()  # the pushed world reaches the top more often


def test_the_twin_re_estimates_each_candidate_once_per_world(toy: Any, tmp_path: Path) -> None:
    scenario = toy.read_scenario(SCENARIO)
    portfolio = auto_designs(toy, scenario, tmp_path / "d", n_designs=2, episodes=4)
    odd = ODD.from_yaml(scenario.odd_path())
    model = portfolio.scgs[portfolio.initial]
    twin = small_twin(toy, scenario, portfolio)
    assert twin.candidates() is None  # no world seen yet
    assert twin.steps == 20
    longer = Twin(
        toy,
        scenario,
        portfolio.designs,
        odd,
        runtime_estimator(model, RuntimeConfig()),
        n_states=model.n_states,
        steps=10 * scenario.steps,
    )
    assert longer.steps == scenario.steps  # never past the scenario's horizon
    sim = toy.simulator(scenario, toy.parse_design("0.9"), 8, 0)
    for t in range(10):
        twin.observe(float(t), sim.step())
    first = twin.candidates()
    assert first is not None and set(first) == set(portfolio.designs)
    assert all(m.states == model.states for m in first.values())
    assert twin.simulated == len(portfolio.designs)
    assert twin.candidates() == first and twin.simulated == len(portfolio.designs)  # cached
    name = next(iter(portfolio.designs))
    assert twin.candidate(name) is first[name] and twin.simulated == len(portfolio.designs)
    world = twin.world()
    assert world is not None and set(world) == {"up"}


def small_twin(domain: Any, scenario: Any, portfolio: Any) -> Twin:
    """A twin of ``portfolio`` on ``domain``: 4 episodes of 20 steps per candidate."""
    model = portfolio.scgs[portfolio.initial]
    return Twin(
        domain,
        scenario,
        portfolio.designs,
        ODD.from_yaml(scenario.odd_path()),
        runtime_estimator(model, RuntimeConfig()),
        n_states=model.n_states,
        episodes=4,
        steps=20,
    )


def test_worlds_with_the_same_perturbations_share_a_simulation(toy: Any, tmp_path: Path) -> None:
    scenario = toy.read_scenario(SCENARIO)
    portfolio = auto_designs(toy, scenario, tmp_path / "d", n_designs=2, episodes=4)
    pushes: list[dict[str, float]] = []

    class Coarse(type(toy)):  # type: ignore[misc]
        def world_perturbations(self, scenario: Any, world: Any) -> Any:
            pushes.append(dict(world))
            return super().world_perturbations(scenario, {"up": round(world["up"], 1)})

    twin = small_twin(Coarse(), scenario, portfolio)
    name = next(iter(portfolio.designs))
    twin.world_means.observe(0.0, {"up": np.array([0.31])})
    first = twin.candidate(name)
    twin.world_means.observe(1.0, {"up": np.array([0.33])})  # another world, the same push
    assert twin.world() != {"up": 0.31} and twin.candidate(name) is first
    assert twin.simulated == 1 and len(pushes) == 2


def test_the_world_key_is_the_perturbations_the_twin_simulates(toy: Any, tmp_path: Path) -> None:
    scenario = toy.read_scenario(SCENARIO)
    portfolio = auto_designs(toy, scenario, tmp_path / "d", n_designs=2, episodes=4)
    twin = small_twin(toy, scenario, portfolio)
    assert twin.world_key() is None  # nothing seen
    keys = []
    for t, up in ((0.0, 0.0), (100.0, 0.8)):
        twin.world_means.observe(t, {"up": np.array([up] * 1000)})
        means = twin.world()
        assert means is not None
        perts = toy.world_perturbations(scenario, {"up": float(f"{means['up']:.2g}")})
        keys.append(twin.world_key())
        assert keys[-1] == tuple(p.spec() for p in perts)  # the rounded world's, as candidates
    assert keys[0] != keys[1]
    assert twin.simulated == 0  # reading the key simulates no candidate
    name = next(iter(portfolio.designs))
    twin.candidate(name)
    assert twin.simulated == 1 and twin.world_key() == keys[1]


def test_a_deployment_sets_the_twin_episodes(toy: Any) -> None:
    scenario = toy.read_scenario(SCENARIO)
    assert deploy_config(toy, scenario).twin_episodes == RuntimeConfig().twin_episodes
    assert deploy_config(toy, scenario, twin_episodes=512).twin_episodes == 512


@pytest.mark.parametrize("selection", ["point", "robust", "twin"])
def test_deployment_with_each_selection(toy: Any, tmp_path: Path, selection: str) -> None:
    scenario = toy.read_scenario(SCENARIO)
    portfolio = auto_designs(toy, scenario, tmp_path / "d", n_designs=3, episodes=8)
    config = deploy_config(toy, scenario, selection=selection).model_copy(
        update={"twin_episodes": 4, "twin_steps": 20}
    )
    result = run_deploy(toy, scenario, portfolio, tmp_path / "run", seeds=4, config=config)
    save = result.metrics["save"]
    assert result.metrics["config"]["selection"] == selection
    assert result.metrics["config"]["rank"] == DEPLOY_RANK == "risk"
    ranked = [d.selection for d in result.save.decisions if d.selection is not None]
    assert all(sel["rank"] == "risk" for sel in ranked)
    assert all(c["risk"] is not None for sel in ranked for c in sel["candidates"])
    assert save["progress"] > 0 and "sinks" in save
    assert set(save["sinks"]) >= {"blocked_s", "blocked_failures", "unkeepable"}
    methods = {d.selection["method"] for d in result.save.decisions if d.selection is not None}
    assert methods <= ({"twin", "robust"} if selection == "twin" else {selection})
    if selection == "twin" and "twin" in methods:
        assert save["twin_simulations"] >= len(portfolio.designs)
    if save["first_adaptation_s"] is not None:
        assert save["failures_after_adaptation"] <= save["f1"] + save["f2"]


def test_a_campaign_on_the_toy_has_three_arms(toy: Any, tmp_path: Path) -> None:
    from save_odd.experiments.campaign import CampaignSpec
    from save_odd.experiments.rq2 import run_rq2

    scenario = toy.read_scenario(SCENARIO)
    auto_designs(toy, scenario, tmp_path / "d", n_designs=3, episodes=8)
    spec = CampaignSpec(str(SCENARIO), str(tmp_path / "d"), ships=3, seed=4, mitigations=("stay",))
    summary = run_rq2(spec, tmp_path / "run", 3)
    assert list(summary["arms"]) == ["baseline", "cautious", "save"]
    for arm in summary["arms"].values():
        assert arm["efficiency"] is not None and arm["efficiency"] > 0
    save = summary["arms"]["save"]
    first = save["first_adaptation_s"]
    assert set(first) >= {"median", "replicates_adapted"}
    assert 0 <= first["replicates_adapted"] <= 3
    assert isinstance(save["failures_after_adaptation"], int)
    assert summary["difference"]["value"] == summary["differences"]["save"]["value"]
    assert "cautious" in summary["differences"] and summary["cautious_controller"]
    assert (
        json.loads((tmp_path / "run" / "rq2.json").read_text())["arms"].keys()
        == summary["arms"].keys()
    )
    only = CampaignSpec(
        str(SCENARIO),
        str(tmp_path / "d"),
        ships=3,
        seed=4,
        mitigations=("stay",),
        arms=("cautious",),
    )
    alone = run_rq2(only, tmp_path / "only", 2)
    assert list(alone["arms"]) == ["cautious"] and alone["p_value"] is None
