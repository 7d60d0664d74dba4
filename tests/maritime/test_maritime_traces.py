from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.perturbations import parse_perturbation
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.simulator import SimResult
from save_odd.maritime.traces import TRACE_COLUMNS, simulate_traces, to_frame, write_traces
from save_odd.odd import ODD

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "maritime"
SCENARIO = EXAMPLES / "scenario.yaml"


def _result(failure: list[list[int]]) -> SimResult:
    f = np.array(failure, dtype=np.int8)
    z = np.zeros(f.shape, np.int16)
    return SimResult(1.0, z, z + 1, np.full(f.shape, np.inf), z * 1.0, f, 0)


def test_failures_split_episodes() -> None:
    # two simulated episodes (columns), four steps (rows)
    frame = to_frame(_result([[0, 0], [2, 0], [0, 1], [1, 0]]), first_episode=10)
    assert list(frame.columns) == list(TRACE_COLUMNS)
    assert frame["episode"].tolist() == [10, 10, 11, 11, 12, 12, 12, 13]
    assert frame["step"].tolist() == [0, 1, 0, 1, 0, 1, 2, 0]
    assert frame["failure"].tolist() == ["", "f2", "", "f1", "", "", "f1", ""]


def test_failure_on_last_step_ends_without_continuation() -> None:
    frame = to_frame(_result([[0], [1]]))
    assert frame["episode"].tolist() == [0, 0] and frame["failure"].tolist() == ["", "f1"]


def test_simulated_traces_are_learnable(scenario: Scenario, tmp_path: Path) -> None:
    from save_odd.scg import AugmentedSCG

    reckless = ControllerDesign(0.0, 0.0, 3.0)
    frame = simulate_traces(scenario, reckless, episodes=40, seed=0, batch=16, steps=300)
    assert len(frame) == 40 * 300
    # episode ids unique, steps increasing, a failure is the last row of its episode
    g = frame.groupby("episode")
    assert (g["step"].diff().dropna() == 1).all()
    last = g.tail(1).index
    assert frame.index[frame["failure"] != ""].isin(last).all()
    assert set(frame["failure"]) <= {"", "f1", "f2"} and (frame["failure"] != "").any()
    assert frame["ttc_s"].dtype == np.float64 and np.isinf(frame["ttc_s"]).any()
    # same seed, same traces; batches are seeded in turn
    again = simulate_traces(scenario, reckless, episodes=40, seed=0, batch=16, steps=300)
    pd.testing.assert_frame_equal(frame, again)
    # written and read back by the foundations' learner
    path = write_traces(frame, tmp_path / "out" / "traces.parquet")
    odd = ODD.from_yaml(SCENARIO.parent / "odd.yaml")
    scg = AugmentedSCG.from_traces(odd, path)
    assert scg.out_of_odd_rows == 0
    assert scg.counts[:, len(odd.situations) :].sum() == (frame["failure"] != "").sum()
    csv = write_traces(frame, tmp_path / "traces.csv")
    assert AugmentedSCG.from_traces(odd, csv).counts.sum() == scg.counts.sum()


def test_most_situations_visited(scenario: Scenario) -> None:
    odd = ODD.from_yaml(scenario.odd_path())
    frame = simulate_traces(scenario, ControllerDesign(1.0, 1.0, 1.0), episodes=64, seed=0)
    idx = odd.classify_columns(
        {c: frame[c].to_numpy() for c in ("count_a", "count_b", "ttc_s")}
    ).index
    assert (idx >= 0).all()
    assert len(set(idx.tolist())) >= 13  # of 17


def _weighted_failure_probability(frame: pd.DataFrame, odd: ODD) -> np.ndarray:
    """P(F<=50 f1), P(F<=50 f2) of the learned SCG, averaged over where the ship was."""
    from save_odd.engine import check
    from save_odd.scg import AugmentedSCG

    scg = AugmentedSCG.from_traces(odd, frame)
    values = check(scg, ['P=? [ F<=50 "f1" ]', 'P=? [ F<=50 "f2" ]']).values
    idx = odd.classify_columns({c: frame[c].to_numpy() for c in ("count_a", "count_b", "ttc_s")})
    visits = np.bincount(idx.index[idx.index >= 0], minlength=len(odd.situations))
    return np.asarray(visits / visits.sum() @ values)


def test_speedup_raises_failure_probabilities(scenario: Scenario) -> None:
    odd = ODD.from_yaml(scenario.odd_path())
    design = ControllerDesign(1.0, 1.0, 1.0)
    base = simulate_traces(scenario, design, episodes=128, seed=0, steps=300)
    fast = simulate_traces(
        scenario,
        design,
        episodes=128,
        seed=0,
        steps=300,
        perturbations=[parse_perturbation("speedup:2@0")],
    )
    p_base, p_fast = (
        _weighted_failure_probability(base, odd),
        _weighted_failure_probability(fast, odd),
    )
    assert p_fast[0] > 1.3 * p_base[0]  # P(f1)
    assert p_fast[1] > p_base[1]  # P(f2)
    assert (fast["failure"] != "").sum() > (base["failure"] != "").sum()
