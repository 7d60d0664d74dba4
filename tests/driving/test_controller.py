from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.driving.controller import (
    DESIGN_RANGES,
    PARAMETERS,
    DrivingDesign,
    parse_design,
    sample_designs,
)
from save_odd.errors import ScenarioError


@settings(deadline=None, max_examples=50)
@given(st.integers(0, 2**32 - 1))
def test_sampled_labels_round_trip(seed: int) -> None:
    for d in sample_designs(3, np.random.default_rng(seed)):
        assert parse_design(d.label) == d
        for name, value in d.params().items():
            lo, hi = DESIGN_RANGES[name]
            assert lo <= value <= hi


def test_params_name_every_parameter() -> None:
    assert tuple(DrivingDesign().params()) == PARAMETERS


def test_sampling_is_seeded() -> None:
    a = sample_designs(4, np.random.default_rng(7))
    assert a == sample_designs(4, np.random.default_rng(7))
    assert a != sample_designs(4, np.random.default_rng(8))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("1,2,3", "expected 6 numbers"),
        ("1,4,2,28,0.5,x", "must be numbers"),
        ("0,4,2,28,0.5,0.2", "time_gap_s must be a number in [0.1, 10]"),
        ("1,4,2,28,1.5,0.2", "politeness must be a number in [0, 1]"),
        ("1,4,2,nan,0.5,0.2", "speed_ms must be a number"),
        ("1,2,3,28,0.5,0.2", "accel_ms2 (3) must not exceed decel_ms2 (2)"),
    ],
)
def test_bad_designs_say_what_is_wrong(text: str, message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_design(text)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_negative_count() -> None:
    with pytest.raises(ScenarioError, match="design count"):
        sample_designs(-1, np.random.default_rng(0))
