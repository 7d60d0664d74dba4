from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from save_odd.engine import check
from save_odd.pctl.parser import parse_property
from save_odd.runtime import (
    Analyser,
    MonitorEvent,
    RuntimeConfig,
    Transition,
    count_transitions,
    learn,
)
from save_odd.runtime.analyse import Cadence

from .conftest import PROPS

SITUATIONS = ("s1", "s2", "s3", "s4")


def reading(seq, stream, situation, failure=None, t=None):
    """The Monitor events of one reading (situation None: out of the ODD)."""
    t = float(seq) if t is None else t
    first = (
        MonitorEvent(seq, t, stream, "situation", situation)
        if situation is not None
        else MonitorEvent(seq, t, stream, "out_of_odd", None, "outside the ODD")
    )
    if failure is None:
        return [first]
    return [first, MonitorEvent(seq, t, stream, "failure", failure)]


# -- count_transitions ------------------------------------------------------------------------


def test_first_reading_of_a_stream_counts_nothing():
    c = count_transitions(reading(1, 0, "s1"), {})
    assert c.current == "s1" and c.transitions == () and c.prev == {0: "s1"}


def test_consecutive_readings_count_one_transition():
    c = count_transitions(reading(7, 1, "s2", t=3.5), {0: "s4", 1: "s1"})
    assert c.transitions == (Transition(7, 3.5, 1, "s1", "s2"),)
    assert c.prev == {0: "s4", 1: "s2"}  # the other stream is untouched


def test_failure_counts_into_the_failure_and_ends_the_chain():
    c = count_transitions(reading(3, 0, "s3", "f1"), {0: "s1"})
    assert c.transitions == (
        Transition(3, 3.0, 0, "s1", "s3"),
        Transition(3, 3.0, 0, "s3", "f1"),
    )
    assert c.prev == {0: None}
    after = count_transitions(reading(4, 0, "s1"), c.prev)
    assert after.transitions == ()  # no transition out of a failure


@pytest.mark.parametrize("failure", [None, "f1"])
def test_out_of_odd_counts_nothing_and_breaks_the_chain(failure):
    c = count_transitions(reading(2, 0, None, failure), {0: "s1"})
    assert c.current is None and c.transitions == () and c.prev == {0: None}


def test_input_is_not_changed():
    prev = {0: "s1"}
    count_transitions(reading(2, 0, "s2", "f1"), prev)
    assert prev == {0: "s1"}


READINGS = st.lists(
    st.tuples(
        st.integers(0, 2),
        st.one_of(st.none(), st.sampled_from(SITUATIONS)),
        st.one_of(st.none(), st.just("f1")),
    ),
    max_size=40,
)


@settings(deadline=None, max_examples=200)
@given(READINGS)
def test_counting_a_stream_of_readings(readings):
    """Per stream: a transition for each in-ODD pair with no failure or out-of-ODD between."""
    prev: dict[int, str | None] = {}
    got: list[Transition] = []
    for seq, (stream, situation, failure) in enumerate(readings, start=1):
        c = count_transitions(reading(seq, stream, situation, failure), prev)
        got.extend(c.transitions)
        prev = c.prev
    expected: list[Transition] = []
    for s in {r[0] for r in readings}:
        last = None
        for seq, (stream, situation, failure) in enumerate(readings, start=1):
            if stream != s:
                continue
            if situation is not None and last is not None:
                expected.append(Transition(seq, float(seq), s, last, situation))
            if situation is not None and failure is not None:
                expected.append(Transition(seq, float(seq), s, situation, failure))
            last = situation if failure is None else None
        assert prev[s] == last
    assert got == sorted(expected, key=lambda x: x.seq)  # stable: within a reading, in order


# -- learn ------------------------------------------------------------------------------------


def test_learn_is_observe_in_order(model):
    xs = [Transition(1, 0.0, 0, "s1", "s3"), Transition(2, 1.0, 0, "s3", "f1")]
    xs += [Transition(3, 2.0, 1, "s3", "s3")]
    expected = model
    for x in xs:
        expected = expected.observe(x.src, x.dst, forgetting=0.9)
    got = learn(model, xs, 0.9)
    assert np.array_equal(got.counts, expected.counts)
    assert np.array_equal(got.dense_matrix(), expected.dense_matrix())
    assert learn(model, [], 0.9) is model


# -- Analyser ---------------------------------------------------------------------------------


def test_analysis_of_the_current_situation(risky):
    a = Analyser(PROPS).analyse(risky, "s3")
    ref = check(risky, list(PROPS))
    assert a.current == "s3" and a.violated == PROPS
    assert a.values == {PROPS[0]: float(ref.values[2, 0])}
    assert a.values[PROPS[0]] >= 0.5
    assert a.held_again == () and a.still_violated == PROPS
    assert a.trigger == f"s3|{PROPS[0]}"
    safe = Analyser(PROPS).analyse(risky, "s1")
    assert safe.violated == () and safe.values[PROPS[0]] < 0.5
    assert safe.still_violated == () and safe.trigger == "s1|"


def test_a_detected_violation_holds_again_only_everywhere(risky):
    two = (PROPS[0], 'P<0.99 [ F<10 "f1" ]')
    analyser = Analyser(two)
    # from s1 nothing is violated, but s3 still violates the first property: not held again
    a = analyser.analyse(risky, "s1", violated_before=two)
    assert a.violated == ()
    assert a.held_again == (two[1],)  # the loose bound holds in every situation
    assert a.still_violated == (two[0],)
    sunk = analyser.analyse(risky.with_sinks(["s3"]), "s1", violated_before=two)
    assert sunk.held_again == two and sunk.still_violated == ()


def test_new_violations_follow_the_earlier_ones(risky):
    two = ('P<0.99 [ F<10 "f1" ]', PROPS[0])
    a = Analyser(two).analyse(risky, "s3", violated_before=(two[1],))
    assert a.violated == (two[1],) and a.still_violated == (two[1],)
    b = Analyser((PROPS[0], 'P<0.6 [ F<10 "f1" ]')).analyse(
        risky, "s3", violated_before=('P<0.6 [ F<10 "f1" ]',)
    )
    assert b.still_violated == ('P<0.6 [ F<10 "f1" ]', PROPS[0])


def test_a_given_check_is_reused(model, risky):
    analyser = Analyser(PROPS)
    reused = analyser.analyse(model, "s3", result=analyser.check(risky))
    assert reused.violated == PROPS  # the risky check, not the safe model's
    assert analyser.analyse(model, "s3").violated == ()


def test_from_config():
    cfg = RuntimeConfig(properties=PROPS, engine="storm", aggregation="sum")
    assert Analyser.from_config(cfg) == Analyser(PROPS, "storm", "sum")


def test_storm_agrees(risky):
    pytest.importorskip("stormpy")
    for scg in (risky, risky.with_sinks(["s4"])):
        for s in SITUATIONS:
            a = Analyser(PROPS).analyse(scg, s, violated_before=PROPS)
            b = Analyser(PROPS, engine="storm").analyse(scg, s, violated_before=PROPS)
            assert (a.violated, a.held_again, a.still_violated) == (
                b.violated,
                b.held_again,
                b.still_violated,
            )
            assert abs(a.values[PROPS[0]] - b.values[PROPS[0]]) <= 1e-9


def test_judge_on_a_check_is_analyse(risky):
    analyser = Analyser(PROPS)
    result = analyser.check(risky)
    for s in SITUATIONS:
        assert analyser.judge(result, s, PROPS) == analyser.analyse(risky, s, PROPS)


def test_properties_are_parsed_once():
    analyser = Analyser(PROPS)
    assert analyser.parsed is analyser.parsed
    assert [str(p) for p in analyser.parsed] == [str(parse_property(p)) for p in PROPS]


# -- Cadence ----------------------------------------------------------------------------------

DUE = [
    ("no check yet", 0.0, None, False, False, 5.0, True),
    ("model unchanged", 100.0, 0.0, False, True, 5.0, False),
    ("too soon", 4.0, 0.0, True, False, 5.0, False),
    ("on time", 5.0, 0.0, True, False, 5.0, True),
    ("late", 9.0, 0.0, True, False, 5.0, True),
    ("forced", 0.5, 0.0, True, True, 5.0, True),
    ("every observation", 0.0, 0.0, True, False, 0.0, True),
    ("a tenth summed", 0.1 + 0.2, 0.2, True, False, 0.1, True),
    ("epoch seconds", 1.7e9 + 0.3, 1.7e9 + 0.2, True, False, 0.1, True),
    ("epoch too soon", 1.7e9 + 0.25, 1.7e9 + 0.2, True, False, 0.1, False),
]


@pytest.mark.parametrize(
    ("what", "t", "last", "stale", "forced", "every", "due"), DUE, ids=[d[0] for d in DUE]
)
def test_cadence_due(what, t, last, stale, forced, every, due):
    assert Cadence(every).due(t, last, stale=stale, forced=forced) is due


@settings(deadline=None, max_examples=200)
@given(
    st.floats(0.01, 100.0),
    st.integers(1, 10_000),
    st.floats(0.0, 2e9, allow_nan=False),
)
def test_cadence_checks_every_step_of_a_summed_clock(step, k, origin):
    """A clock advanced by ``step`` (any rounding) is due at each step, never in between."""
    cadence = Cadence(step)
    last = origin + (k - 1) * step
    t = origin + k * step
    assume(t - last > 0.5 * step)  # the clock resolves the step at this magnitude
    assert cadence.due(t, last, stale=True, forced=False)
    assert not cadence.due(last + 0.5 * step, last, stale=True, forced=False)
