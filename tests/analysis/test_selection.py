from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd import AugmentedSCG, SaveOddError
from save_odd.analysis import (
    EFFICIENCY_MARGIN,
    RISK_MARGIN,
    escape_property,
    risk,
    select,
    select_robust,
)
from save_odd.engine import normalise_properties


def model(p_escape: float, p_fail: float) -> AugmentedSCG:
    P = [[1 - p_escape - p_fail, p_escape, p_fail], [0.5, 0.5, 0.0], [0, 0, 1]]
    return AugmentedSCG.from_matrix(
        P, states=["s1", "s2", "f1"], failures=["f1"], labels={"out_of_odd": ["s2"]}
    )


PROPS = ['P<0.5 [ F<=10 "f1" ]']


def test_least_escape_among_admissible() -> None:
    cands = {"risky": model(0.01, 0.2), "wanders": model(0.3, 0.001), "good": model(0.05, 0.001)}
    s = select(cands, PROPS, current="s1", seed=0)
    assert s.choice == "good"
    figures = {c.name: c for c in s.candidates}
    assert not figures["risky"].admissible and figures["good"].admissible
    assert figures["good"].escape < figures["wanders"].escape
    assert s.escape_property == 'P=? [ F<=10 ("out_of_odd" | "sink") ]'


def test_sunk_situations_count_as_escape() -> None:
    a = model(0.05, 0.001)
    b = model(0.05, 0.001).with_sinks(["s2"])
    s = select({"a": a, "b": b}, PROPS, current="s1", seed=0)
    figures = {c.name: c for c in s.candidates}
    assert figures["a"].escape == pytest.approx(figures["b"].escape)  # s2 escapes in both


def test_ties_at_random_with_seed() -> None:
    cands = [model(0.05, 0.001) for _ in range(4)]
    picks = {select(cands, PROPS, current="s1", seed=seed).choice for seed in range(40)}
    assert picks == {"0", "1", "2", "3"}
    assert select(cands, PROPS, current="s1", seed=7) == select(cands, PROPS, current="s1", seed=7)


def test_none_admissible() -> None:
    s = select([model(0.0, 0.4)], PROPS, current="s1", seed=0)
    assert s.choice is None and s.tied == () and s.seed == 0


def test_given_seed_is_recorded() -> None:
    cands = [model(0.05, 0.001) for _ in range(3)]
    s = select(cands, PROPS, current="s1", seed=123)
    assert s.seed == 123 and s.to_dict()["seed"] == 123


def test_without_seed_the_drawn_seed_is_recorded_and_repeats_the_choice() -> None:
    cands = [model(0.05, 0.001) for _ in range(4)]
    runs = [select(cands, PROPS, current="s1") for _ in range(40)]
    seeds = [s.seed for s in runs]
    assert all(isinstance(x, int) and 0 <= x < 2**128 for x in seeds)
    assert len(set(seeds)) == len(seeds)  # drawn afresh every run, never a fixed default
    assert len({s.choice for s in runs}) > 1  # ties broken at random (4 tied, 40 runs)
    for s in runs:
        assert select(cands, PROPS, current="s1", seed=s.seed) == s
    recorded = json.loads(json.dumps(runs[0].to_dict()))["seed"]
    assert select(cands, PROPS, current="s1", seed=recorded).choice == runs[0].choice


def test_without_seed_none_admissible_still_records_one() -> None:
    s = select([model(0.0, 0.4)], PROPS, current="s1")
    assert s.choice is None and isinstance(s.seed, int)


def test_mismatched_states_rejected() -> None:
    other = AugmentedSCG.from_matrix(np.eye(2), states=["s1", "f1"], failures=["f1"])
    with pytest.raises(SaveOddError, match="other states"):
        select([model(0.1, 0.0), other], PROPS, current="s1")


def test_escape_property_horizon() -> None:
    props = normalise_properties(['P<0.5 [ F<=10 "f1" ]', 'P<0.5 [ F<50 "f1" ]'])
    assert escape_property(props) == 'P=? [ F<=49 ("out_of_odd" | "sink") ]'
    props = normalise_properties(['P<0.5 [ F "f1" ]'])
    assert escape_property(props) == 'P=? [ F ("out_of_odd" | "sink") ]'


# -- robust selection and the most cautious design ---------------------------------------------

_ROBUST_PROPS = ['P<0.3 [ F<=5 "f1" ]']


def _counted(counts: np.ndarray) -> AugmentedSCG:
    return AugmentedSCG.from_counts(counts, situations=["s1", "s2", "s3"], failures=["f1"])


@settings(deadline=None, max_examples=40)
@given(
    st.lists(st.integers(0, 60), min_size=12, max_size=12),
    st.sets(st.integers(0, 2), min_size=1, max_size=3),
    st.sampled_from(["s1", "s2", "s3"]),
)
def test_robust_selection_never_prefers_a_candidate_on_unvisited_rows(
    cells: list[int], unvisited: set[int], current: str
) -> None:
    """B is A with rows never visited: its worst case is no better anywhere, so it is never
    chosen over A (in force or not)."""
    from save_odd.analysis import select_robust

    a = np.zeros((4, 4))
    a[:3] = np.array(cells, dtype=float).reshape(3, 4) + 1.0
    b = a.copy()
    for i in unvisited:
        b[i] = 0.0
    models = {"A": _counted(a), "B": _counted(b)}
    for in_force in ("A", "B"):
        sel = select_robust(models, _ROBUST_PROPS, current=current, seed=0, in_force=in_force)
        if in_force == "A":
            assert sel.choice == "A"
        figures = {c.name: c for c in sel.candidates}
        assert not figures["B"].admissible  # an unvisited row is never evidence of safety
        assert figures["B"].escape >= figures["A"].escape - 1e-9


def test_robust_selection_prefers_evidence_of_safety() -> None:
    from save_odd.analysis import select_robust

    safe = np.array([[300.0, 5, 5, 0], [5, 300, 5, 0], [5, 5, 300, 0], [0, 0, 0, 0]])
    risky = safe.copy()
    risky[1, 3] = 200.0
    sel = select_robust(
        {"risky": _counted(risky), "safe": _counted(safe)},
        _ROBUST_PROPS,
        current="s2",
        seed=0,
        in_force="risky",
    )
    assert sel.choice == "safe"


def test_robust_selection_keeps_the_controller_when_nothing_is_better() -> None:
    from save_odd.analysis import select_robust

    none = np.zeros((4, 4))
    sel = select_robust(
        {"a": _counted(none), "b": _counted(none)},
        _ROBUST_PROPS,
        current="s1",
        seed=0,
        in_force="b",
    )
    assert sel.choice == "b"


def test_the_most_cautious_design() -> None:
    from save_odd.analysis import most_cautious

    base = np.array([[300.0, 5, 5, 0], [5, 300, 5, 0], [5, 5, 300, 0], [0, 0, 0, 0]])
    bolder = base.copy()
    bolder[1, 3] = 2.0
    models = {"bold": _counted(bolder), "calm": _counted(base)}
    assert most_cautious(models, _ROBUST_PROPS) == "calm"
    assert most_cautious({"x": _counted(base), "y": _counted(base)}, _ROBUST_PROPS) == "x"
    assert (
        most_cautious(
            {"x": _counted(base), "y": _counted(base)}, _ROBUST_PROPS, efficiency={"x": 2, "y": 1}
        )
        == "y"
    )


def test_tied_admissible_candidates_keep_the_one_in_force() -> None:
    """Equal candidates: the one in force stays whatever the seed (no switch on no difference)."""
    from save_odd.analysis import select

    c = np.array([[300.0, 5, 5, 0], [5, 300, 5, 0], [5, 5, 300, 0], [0, 0, 0, 0]])
    models = {"a": _counted(c), "b": _counted(c), "c": _counted(c)}
    for seed in range(6):
        for in_force in models:
            sel = select(models, _ROBUST_PROPS, current="s1", seed=seed, in_force=in_force)
            assert sel.choice == in_force and set(sel.tied) == set(models)


@settings(max_examples=25, deadline=None)
@given(st.sampled_from(["s1", "s2", "s3"]), st.sampled_from(["s1", "s2", "s3"]))
def test_robust_fallback_does_not_depend_on_the_trigger_situation(first: str, second: str) -> None:
    """With no candidate admissible, the choice judges the whole model: two triggers in
    different situations choose alike (a fleet's one controller is not pulled to and fro)."""
    from save_odd.analysis import select_robust

    bad = np.array([[300.0, 5, 5, 40], [5, 300, 5, 0], [5, 5, 300, 0], [0, 0, 0, 0]])
    worse = bad.copy()
    worse[1, 3] = worse[2, 3] = 40.0
    models = {"bad": _counted(bad), "worse": _counted(worse)}
    a = select_robust(models, _ROBUST_PROPS, current=first, seed=0, in_force="worse")
    b = select_robust(models, _ROBUST_PROPS, current=second, seed=0, in_force="worse")
    assert a.choice == b.choice == "bad"


def counted(p_escape: float, p_fail: float, visits: float = 1000.0) -> AugmentedSCG:
    """:func:`model` from counts (``visits`` transitions out of s1), so it has occupancy."""
    row = [visits * (1 - p_escape - p_fail), visits * p_escape, visits * p_fail]
    return AugmentedSCG.from_counts(
        [row, [visits / 2, visits / 2, 0.0], [0, 0, 0]],
        situations=["s1", "s2"],
        failures=["f1"],
        estimator="mle",
        labels={"out_of_odd": ["s2"]},
    )


@settings(deadline=None, max_examples=40)
@given(
    st.floats(0.0, 0.3),
    st.floats(0.0, 0.3),
    st.floats(0.05, 0.95),
)
def test_risk_is_the_visit_weighted_fraction_of_the_bound(
    p_escape: float, p_fail: float, bound: float
) -> None:
    """The one-step property makes the values exact: f1 is reached in one step from s1 only."""
    scg = counted(p_escape, p_fail)
    visits = np.array([1000.0, 1000.0])  # the counts' row sums
    expected = float(visits @ np.array([p_fail, 0.0]) / visits.sum()) / bound
    assert risk(scg, [f'P<={bound} [ X "f1" ]']) == pytest.approx(expected, abs=1e-12)
    lower = risk(scg, [f'P>={bound} [ X !"f1" ]'])  # the same requirement written from below
    assert lower == pytest.approx(p_fail / 2 / (1 - bound), abs=1e-12)


def test_risk_without_counts_weighs_situations_alike_and_ignores_queries() -> None:
    scg = model(0.0, 0.2)  # from probabilities: no counts
    assert risk(scg, ['P<=0.5 [ X "f1" ]']) == pytest.approx((0.2 + 0.0) / 2 / 0.5)
    assert risk(scg, ['P=? [ X "f1" ]']) == 0.0


def test_ranking_by_risk_prefers_the_safer_admissible_candidate() -> None:
    """Both admissible; the escape rule takes the one that fails more, the risk rule not."""
    cands = {"stays_fails": counted(0.01, 0.04), "leaves_safe": counted(0.05, 0.001)}
    props = ['P<=0.5 [ F<=10 "f1" ]']
    assert select(cands, props, current="s1", seed=0).choice == "stays_fails"
    risks = {n: risk(m, props) for n, m in cands.items()}
    chosen = select(cands, props, current="s1", seed=0, risks=risks)
    assert chosen.choice == "leaves_safe"
    figures = {c.name: c for c in chosen.candidates}
    assert figures["leaves_safe"].risk == pytest.approx(risks["leaves_safe"])


def test_risks_within_the_margin_keep_the_one_in_force_else_the_escape_rule() -> None:
    cands = {"a": counted(0.01, 0.001), "b": counted(0.05, 0.001)}
    near = {"a": 0.100, "b": 0.100 * (1 + RISK_MARGIN / 2)}
    assert select(cands, PROPS, current="s1", seed=0, risks=near).choice == "a"  # least escape
    kept = select(cands, PROPS, current="s1", seed=0, risks=near, in_force="b")
    assert kept.choice == "b"  # within the margin: no switch
    far = {"a": 0.100, "b": 0.100 * (1 + 2 * RISK_MARGIN)}
    assert select(cands, PROPS, current="s1", seed=0, risks=far, in_force="b").choice == "a"


def test_efficient_rank_switches_to_the_most_efficient_within_the_wide_margin() -> None:
    """Out of the 5 % margin the one in force must go; it goes to the fastest near-safest."""
    cands = {
        "baseline": counted(0.01, 0.001),
        "safest_slow": counted(0.05, 0.001),
        "near_fast": counted(0.05, 0.001),
        "risky_fastest": counted(0.05, 0.001),
    }
    risks = {
        "baseline": 0.30,
        "safest_slow": 0.10,
        "near_fast": 0.10 * (1 + EFFICIENCY_MARGIN / 2),
        "risky_fastest": 0.10 * (1 + 2 * EFFICIENCY_MARGIN),
    }
    speed = {"baseline": 9.0, "safest_slow": 5.0, "near_fast": 12.0, "risky_fastest": 17.0}
    args = {"current": "s1", "seed": 0, "risks": risks, "in_force": "baseline"}
    assert select(cands, PROPS, **args).choice == "safest_slow"  # risk alone: the least risky
    chosen = select(cands, PROPS, **args, efficiency=speed)
    assert chosen.choice == "near_fast"  # the fastest within the margin, not the fastest
    assert select_robust(cands, PROPS, **args, efficiency=speed).choice == "near_fast"


def test_efficient_rank_keeps_the_one_in_force_within_the_narrow_margin() -> None:
    cands = {"a": counted(0.01, 0.001), "b": counted(0.05, 0.001)}
    risks = {"a": 0.100, "b": 0.100 * (1 + RISK_MARGIN / 2)}
    speed = {"a": 20.0, "b": 1.0}
    kept = select(cands, PROPS, current="s1", seed=0, risks=risks, in_force="b", efficiency=speed)
    assert kept.choice == "b"  # no switch for efficiency alone


def test_efficient_rank_never_prefers_a_candidate_without_an_efficiency() -> None:
    cands = {
        "known": counted(0.05, 0.001),
        "unknown": counted(0.01, 0.001),
        "old": counted(0.0, 0.001),
    }
    risks = {"known": 0.10, "unknown": 0.10, "old": 0.5}
    args = {"current": "s1", "seed": 0, "risks": risks, "in_force": "old"}
    assert select(cands, PROPS, **args).choice == "unknown"  # the escape rule alone
    assert select(cands, PROPS, **args, efficiency={"known": 1.0}).choice == "known"
    assert select(cands, PROPS, **args, efficiency={}).choice == "unknown"  # none known: as risk


def test_with_risks_the_least_risky_is_chosen_when_none_is_admissible() -> None:
    cands = {"bad": counted(0.0, 0.55), "worse": counted(0.0, 0.9)}
    props = ['P<0.5 [ X "f1" ]']
    assert select(cands, props, current="s1", seed=0).choice is None
    risks = {n: risk(m, props) for n, m in cands.items()}
    assert risks["bad"] == pytest.approx(0.55) and risks["worse"] == pytest.approx(0.9)
    chosen = select(cands, props, current="s1", seed=0, risks=risks, in_force="worse")
    assert chosen.choice == "bad"
    assert not any(c.admissible for c in chosen.candidates)
