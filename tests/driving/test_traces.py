from __future__ import annotations

import numpy as np
import pytest

from save_odd.driving.controller import DrivingDesign
from save_odd.driving.domain import DRIVING
from save_odd.driving.scenario import DrivingScenario
from save_odd.driving.traces import TRACE_COLUMNS
from save_odd.engine import check
from save_odd.engine.storm import storm_missing
from save_odd.errors import ScenarioError
from save_odd.odd import ODD
from save_odd.scg import AugmentedSCG

pytest.importorskip("highway_env", reason="the driving extra is not installed")


@pytest.fixture(scope="module")
def table(small: DrivingScenario) -> object:
    strict = small.model_copy(
        update={"thresholds": small.thresholds.model_copy(update={"headway_s": 2.0})}
    )
    return DRIVING.simulate_traces(
        strict, DrivingDesign(time_gap_s=0.5), episodes=3, seed=0, batch=2
    )


def test_table_format(table: object, small: DrivingScenario) -> None:
    import pandas as pd

    assert isinstance(table, pd.DataFrame)
    assert tuple(table.columns) == TRACE_COLUMNS
    assert len(table) == 3 * small.steps
    assert set(table["failure"]) <= {"", "f1", "f2"}
    for _, ep in table.groupby("episode"):
        assert list(ep["step"]) == list(range(len(ep)))
        assert (ep["failure"].iloc[:-1] == "").all()  # a failure ends its trace episode
    assert (table["failure"] != "").any()


def test_same_seed_same_table(small: DrivingScenario) -> None:
    a = DRIVING.simulate_traces(small, DrivingDesign(), episodes=2, seed=4, steps=4)
    b = DRIVING.simulate_traces(small, DrivingDesign(), episodes=2, seed=4, steps=4)
    assert a.equals(b)


def test_progress_counts_episode_steps(small: DrivingScenario) -> None:
    seen: list[int] = []
    DRIVING.simulate_traces(
        small, DrivingDesign(), episodes=3, seed=0, steps=2, batch=2, progress=seen.append
    )
    assert seen[-1] == 6 and seen == sorted(seen)


@pytest.mark.parametrize(
    ("kwargs", "message"), [({"episodes": 0}, "episodes must be"), ({"steps": 0}, "steps must")]
)
def test_bad_arguments(small: DrivingScenario, kwargs: dict[str, int], message: str) -> None:
    args = {"episodes": 1, "seed": 0, **kwargs}
    with pytest.raises(ScenarioError, match=message):
        DRIVING.simulate_traces(small, DrivingDesign(), **args)  # type: ignore[arg-type]


def test_learn_and_check_end_to_end(table: object, odd: ODD) -> None:
    model = AugmentedSCG.from_traces(odd, table)  # type: ignore[arg-type]
    assert model.n_situations == odd.n_situations
    result = check(model, ['P=? [ F<=10 "f1" ]', 'P=? [ F<=10 "f2" ]'])
    values = np.asarray(result.values)
    assert values.shape == (odd.n_situations, 2)
    assert np.all((values >= 0) & (values <= 1))
    assert values[:, 0].max() > 0  # the f1 failures of the table are reachable
    if storm_missing() is None:
        storm = np.asarray(
            check(model, ['P=? [ F<=10 "f1" ]', 'P=? [ F<=10 "f2" ]'], engine="storm").values
        )
        assert np.allclose(values, storm, atol=1e-9, rtol=0)
