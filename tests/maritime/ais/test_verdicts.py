"""AIS beside the simulator per situation: thinning to one clock, bounds on it, the verdicts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.maritime.ais.verdicts import compare_verdicts, on_clock, plot_verdicts, thin
from save_odd.odd import ODD

from .conftest import ODD_FILE


@settings(deadline=None, max_examples=50)
@given(
    st.lists(st.integers(1, 30), min_size=1, max_size=6),
    st.integers(1, 7),
    st.integers(0, 2**31),
)
def test_thin_keeps_every_kth_row_and_every_failure(
    lengths: list[int], every: int, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    parts = []
    for e, n in enumerate(lengths):
        failure = np.where(rng.random(n) < 0.1, "f1", "")
        parts.append(pd.DataFrame({"episode": e, "step": np.arange(n) + 3, "failure": failure}))
    traces = pd.concat(parts, ignore_index=True)
    out = thin(traces, every)
    for e in range(len(lengths)):
        rows = traces[traces["episode"] == e]
        want = rows[((rows["step"] - 3) % every == 0) | (rows["failure"] != "")]
        got = out[out["episode"] == e]
        assert got["failure"].tolist() == want["failure"].tolist()
        renumbered = list(range(len(want))) if every > 1 else want["step"].tolist()
        assert got["step"].tolist() == renumbered


@pytest.mark.parametrize(
    ("prop", "ratio", "want"),
    [
        ('P<=0.15 [ F<=120 "f1" ]', 1 / 60, 'P<=0.15 [ F<=2 "f1" ]'),
        ('P<=0.15 [ F<=121 "f1" ]', 1 / 60, 'P<=0.15 [ F<=3 "f1" ]'),
        ('P<=0.15 [ F<=5 "f1" ]', 1 / 60, 'P<=0.15 [ F<=1 "f1" ]'),
        ('P<=0.15 [ F "f1" ]', 1 / 60, 'P<=0.15 [ F "f1" ]'),
        ('P>=0.5 [ !"f2" U<=10 "f1" ]', 1.0, 'P>=0.5 [ !"f2" U<=10 "f1" ]'),
    ],
)
def test_bounds_go_onto_the_common_clock(prop: str, ratio: float, want: str) -> None:
    assert str(on_clock(prop, ratio)) == want


def _traces(seed: int, n: int = 400) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    return pd.DataFrame(
        {
            "episode": np.repeat(np.arange(n // 20), 20),
            "step": np.tile(np.arange(20), n // 20),
            "count_a": rng.poisson(0.5, n),
            "count_b": rng.poisson(1.5, n),
            "ttc_s": np.where(rng.random(n) < 0.2, 50.0, np.inf),
            # a failure ends an episode's chain: only an episode's last row may fail
            "failure": np.where(
                (np.arange(n) % 20 == 19) & (rng.random(n) < 0.4), rng.choice(["f1", "f2"], n), ""
            ),
        }
    )


def test_the_same_traces_on_both_sides_agree_everywhere(tmp_path: Path) -> None:
    odd = ODD.from_yaml(ODD_FILE)
    t = _traces(1)
    props = ['P<=0.15 [ F<=2 "f1" ]', 'P<=0.1 [ F<=2 "f2" ]']
    c = compare_verdicts(odd, t, t, props, ais_step_s=60.0, sim_step_s=60.0)
    assert c.properties == tuple(props)
    for s in c.situations:
        assert s.rows[0] == s.rows[1] and s.share[0] == s.share[1]
        assert all(a == b for a, b in s.values) and all(a == b for a, b in s.violated)
    agree, total = c.agreement
    assert agree == total == 2 * sum(1 for s in c.situations if s.rows[0] > 0)
    assert c.as_dict()["agree"] == agree
    plot_verdicts(c, tmp_path / "v.png")
    assert (tmp_path / "v.png").read_bytes()[:4] == b"\x89PNG"


def test_a_simulator_on_a_finer_clock_is_thinned_to_the_ais_step() -> None:
    odd = ODD.from_yaml(ODD_FILE)
    ais, fine = _traces(2), _traces(3, n=4000)
    c = compare_verdicts(
        odd, ais, fine, ['P<=0.15 [ F<=120 "f1" ]'], ais_step_s=60.0, sim_step_s=1.0
    )
    assert c.properties == ('P<=0.15 [ F<=2 "f1" ]',) and c.step_s == 60.0
    failures = int((fine["failure"] != "").sum())
    kept = sum(s.rows[1] for s in c.situations)
    assert kept <= 200 + failures  # each 20-step episode's first row (of one a minute), failures
