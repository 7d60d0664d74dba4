from __future__ import annotations

import json

import numpy as np
import pytest

from save_odd import AugmentedSCG, SaveOddError
from save_odd.analysis import escape_property, select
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
