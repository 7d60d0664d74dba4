from __future__ import annotations

import json

from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.runtime import Decision

NAMES = st.text("abs1234", min_size=1, max_size=4)


@settings(deadline=None)
@given(
    st.integers(1, 10**9),
    st.floats(0, 1e6),
    st.integers(0, 50),
    st.sampled_from(["keep", "adapt", "unresolved", "recovered", "reject", "replay"]),
    st.one_of(st.none(), NAMES),
    st.lists(NAMES, max_size=3),
    st.dictionaries(NAMES, st.floats(0, 1), max_size=3),
)
def test_stored_form_round_trips_through_json(seq, t, stream, kind, controller, blocked, values):
    d = Decision(
        seq,
        t,
        stream,
        kind,
        situation="s1",
        controller=controller,
        blocked=tuple(blocked),
        violated=tuple(values)[:1],
        values=values,
        synthesis={"sinks": blocked},
        reason=None if kind != "reject" else "why",
        latency_s=0.25,
    )
    back = Decision.from_dict(json.loads(json.dumps(d.to_dict())))
    assert back == d  # latency and replayed are not part of the stored form
    assert back.latency_s == 0.0 and not back.replayed
    assert "latency_s" not in d.to_dict()


def test_defaults_of_a_bare_decision():
    d = Decision.from_dict({"seq": 3, "t": 1, "stream": 0, "kind": "keep"})
    assert d == Decision(3, 1.0, 0, "keep")
    assert (d.blocked, d.values, d.synthesis, d.selection) == ((), {}, None, None)


def test_from_dict_takes_the_fields_the_stored_form_leaves_out():
    stored = Decision(4, 2.0, 1, "adapt", blocked=("s2",)).to_dict()
    d = Decision.from_dict(stored, latency_s=0.5, replayed=True)
    assert d == Decision.from_dict(stored) and (d.latency_s, d.replayed) == (0.5, True)
