from __future__ import annotations

from dataclasses import replace

import pytest

from save_odd.analysis import risk, select, synthesise
from save_odd.runtime import Analyser, LoopState, Plan, Planner, RuntimeConfig
from save_odd.scg import AugmentedSCG

from .conftest import PROPS, risky_counts


def analyse(scg, current, props=PROPS):
    return Analyser(props).analyse(scg, current)


def test_nothing_to_plan_without_a_violation(risky):
    planner = Planner(PROPS, max_sinks=2)
    assert planner.plan(risky, risky, analyse(risky, "s1"), LoopState()) is None


def test_a_trigger_is_planned_for_once(risky):
    planner = Planner(PROPS, max_sinks=2)
    a = analyse(risky, "s3")
    assert planner.plan(risky, risky, a, LoopState(tried=(a.trigger,))) is None
    assert planner.plan(risky, risky, a, LoopState(tried=("s1|x",))) is not None


def test_synthesis_sinks_the_critical_situation(risky):
    planner = Planner(PROPS, max_sinks=2)
    a = analyse(risky, "s3")
    plan = planner.plan(risky, risky, a, LoopState(tried=("s2|old",)))
    assert isinstance(plan, Plan)
    expected = synthesise(risky, list(PROPS), max_sinks=2, current="s3")
    assert plan.kind == "adapt"
    assert plan.blocked == expected.sinks and "s3" in plan.blocked
    assert plan.synthesis == expected.to_dict()
    assert plan.tried == (a.trigger,)  # an adaptation forgets the earlier triggers
    assert plan.controller is None and plan.selection is None  # no candidates


def test_already_blocked_situations_stay_blocked(risky):
    sunk = risky.with_sinks(["s1"])
    plan = Planner(PROPS, max_sinks=3).plan(
        sunk, risky, analyse(sunk, "s3"), LoopState(blocked=("s1",))
    )
    assert plan is not None and plan.kind == "adapt"
    assert plan.blocked[0] == "s1" and "s3" in plan.blocked[1:]


def test_nothing_left_to_change_is_unresolved(risky):
    planner = Planner(PROPS, max_sinks=0)
    a = analyse(risky, "s3")
    plan = planner.plan(risky, risky, a, LoopState(controller="x", tried=("s2|old",)))
    assert plan is not None and plan.kind == "unresolved"
    assert plan.blocked == () and plan.controller == "x"
    assert plan.tried == ("s2|old", a.trigger)
    assert plan.synthesis["sinks"] == []


def test_selection_judges_the_controller_in_force_by_the_online_model(model, risky):
    """The design-time SCG of "a" is safe; the online one (risky) is not: "b" is chosen."""
    candidates = {"a": model, "b": model}
    planner = Planner(PROPS, candidates, "a", max_sinks=0, seed=3)
    plan = planner.plan(risky, risky, analyse(risky, "s3"), LoopState())
    assert plan is not None and plan.selection is not None
    expected = select({"a": risky, "b": model}, list(PROPS), current="s3", seed=3)
    assert plan.selection == {**expected.to_dict(), "method": "point", "rank": "escape"}
    assert plan.selection["choice"] == "b" and plan.controller == "b"
    assert plan.kind == "adapt" and plan.blocked == ()  # a new controller is an adaptation
    figures = {c["name"]: c for c in plan.selection["candidates"]}
    assert not figures["a"]["admissible"] and figures["b"]["admissible"]


def test_the_state_controller_overrides_the_initial_one(model, risky):
    planner = Planner(PROPS, {"a": model, "b": model}, "a", max_sinks=0)
    plan = planner.plan(risky, risky, analyse(risky, "s3"), LoopState(controller="b"))
    assert plan is not None and plan.selection is not None
    assert plan.selection["choice"] == "a" and plan.controller == "a"


def test_candidates_are_judged_with_the_new_sinks(model, risky):
    planner = Planner(PROPS, {"a": model, "b": risky}, "a", max_sinks=2, seed=0)
    plan = planner.plan(risky, risky, analyse(risky, "s3"), LoopState())
    assert plan is not None and plan.selection is not None
    models = {"a": risky.with_sinks(plan.blocked), "b": risky.with_sinks(plan.blocked)}
    expected = select(models, list(PROPS), current="s3", seed=0, in_force="a").to_dict()
    assert plan.selection == {**expected, "method": "point", "rank": "escape"}
    assert plan.selection["choice"] == "a"  # tied with "b": the one in force stays


def test_risk_rank_takes_each_risk_on_the_model_without_the_sinks(model, risky):
    """s3 fails often under "b"; blocked, it hides that from the checked values, not the risk."""
    planner = Planner(PROPS, {"a": model, "b": risky}, "a", rank="risk")
    sel = planner.choose({"a": model, "b": risky}, ("s3",), "s1", "b")
    figures = {c["name"]: c for c in sel["candidates"]}
    assert figures["b"]["risk"] == pytest.approx(risk(risky, list(PROPS)))
    assert figures["b"]["risk"] > risk(risky.with_sinks(["s3"]), list(PROPS))
    assert sel["rank"] == "risk" and sel["choice"] == "a"  # the safer one where each goes


def test_efficient_rank_goes_to_the_most_efficient_of_the_near_safest(model, risky):
    """ "b" (in force) is risky; "a" and "c" are alike: the faster one is switched to."""
    cands = {"a": model, "b": risky, "c": model}
    speed = {"a": 1.0, "b": 50.0, "c": 2.0}
    cfg = RuntimeConfig(properties=PROPS, max_sinks=0, rank="efficient")
    planner = Planner.from_config(cfg, cands, "b", efficiency=speed)
    assert planner.efficiency == speed
    for seed in range(6):  # without efficiencies "a" and "c" tie: the seed would choose
        sel = replace(planner, seed=seed).choose(cands, (), "s3", "b")
        assert sel["rank"] == "efficient" and sel["choice"] == "c"
    by_risk = replace(planner, rank="risk")
    assert {replace(by_risk, seed=k).choose(cands, (), "s3", "b")["choice"] for k in range(12)} == {
        "a",
        "c",
    }


def test_with_risk_rank_the_least_risky_is_taken_when_none_is_admissible(risky, odd):
    """Both violate; "worse" fails more from s3: the one in force is left for the other."""
    c = risky_counts()
    c[2, 4] = 400.0
    ids = [s.id for s in odd.situations]
    worse = AugmentedSCG.from_counts(
        c, situations=ids, failures=["f1"], estimator="bayes", alpha=0.1, odd=odd
    )
    planner = Planner(PROPS, {"bad": risky, "worse": worse}, "worse", max_sinks=0, rank="risk")
    plan = planner.plan(worse, worse, analyse(worse, "s3"), LoopState(controller="worse"))
    assert plan is not None and plan.selection is not None
    assert not any(c["admissible"] for c in plan.selection["candidates"])
    assert (plan.kind, plan.controller) == ("adapt", "bad")


def test_no_admissible_candidate_keeps_the_controller(risky):
    planner = Planner(PROPS, {"a": risky, "b": risky}, "a", max_sinks=0)
    plan = planner.plan(risky, risky, analyse(risky, "s3"), LoopState(controller="a"))
    assert plan is not None and plan.selection is not None
    assert plan.selection["choice"] is None
    assert (plan.kind, plan.controller) == ("unresolved", "a")


def test_from_config(model):
    cfg = RuntimeConfig(properties=PROPS, max_sinks=3, seed=9, aggregation="sum")
    planner = Planner.from_config(cfg, {"a": model}, "a")
    assert planner == Planner(PROPS, {"a": model}, "a", 3, 9, "native", "sum")
    assert Planner.from_config(cfg).candidates == {}


@pytest.mark.parametrize("engine", ["native", "storm"])
def test_engines_plan_alike(risky, model, engine):
    if engine == "storm":
        pytest.importorskip("stormpy")
    planner = Planner(PROPS, {"a": model, "b": risky}, "b", max_sinks=2, engine=engine)
    plan = planner.plan(risky, risky, analyse(risky, "s3"), LoopState())
    native = Planner(PROPS, {"a": model, "b": risky}, "b", max_sinks=2)
    ref = native.plan(risky, risky, analyse(risky, "s3"), LoopState())
    assert plan is not None and ref is not None
    assert (plan.kind, plan.controller, plan.blocked) == (ref.kind, ref.controller, ref.blocked)


def test_the_dwell_holds_a_fresh_switch_but_not_an_old_one(model, risky):
    """A controller switched to less than ``dwell_s`` ago is kept; afterwards it may change."""
    planner = Planner(PROPS, {"a": model, "b": model}, "a", max_sinks=0, dwell_s=60.0)
    a = analyse(risky, "s3")
    fresh = LoopState(controller="b", switched_t=100.0)
    held = planner.plan(risky, risky, a, fresh, now=130.0)
    assert held is not None and held.selection is not None
    assert held.selection["choice"] == "a" and held.selection["held"] is True
    assert (held.kind, held.controller) == ("unresolved", "b")
    free = planner.plan(risky, risky, a, fresh, now=160.0)
    assert free is not None and (free.kind, free.controller) == ("adapt", "a")
    assert planner.dwelling(fresh, 159.9) and not planner.dwelling(fresh, 160.0)
    assert not Planner(PROPS).dwelling(fresh, 100.0)  # dwell 0: never


def test_from_config_passes_the_dwell(model):
    planner = Planner.from_config(RuntimeConfig(properties=PROPS, dwell_s=30.0), {"a": model})
    assert planner.dwell_s == 30.0
