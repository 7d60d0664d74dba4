from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.driving.perturbations import (
    DEFAULT_PERTURBATIONS,
    DrivingPerturbation,
    parse_perturbation,
)
from save_odd.errors import ScenarioError


def test_defaults_parse() -> None:
    assert [parse_perturbation(t).spec() for t in DEFAULT_PERTURBATIONS] == list(
        DEFAULT_PERTURBATIONS
    )


@settings(deadline=None, max_examples=50)
@given(
    st.sampled_from(["faster", "aggressive", "noise"]),
    st.floats(0.01, 1.0),
    st.floats(0, 1e4, allow_nan=False),
)
def test_spec_round_trips(name: str, fraction: float, at: float) -> None:
    factor = 1 + 0.5 * fraction if name == "faster" else fraction
    p = DrivingPerturbation(name, factor, at)  # type: ignore[arg-type]
    back = parse_perturbation(p.spec())
    assert back.name == p.name
    assert back.factor == pytest.approx(p.factor, rel=1e-5)
    assert back.at_s == pytest.approx(p.at_s, rel=1e-5, abs=1e-5)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("faster", "expected NAME:FACTOR@TIME"),
        ("storm:1@0", "unknown name 'storm'"),
        ("faster:3@0", "faster: factor must be > 1 (and at most 1.5), got 3"),
        ("traffic:2.5@0", "traffic: factor must be a vehicle count"),
        ("traffic:31@0", "traffic: factor must be a vehicle count"),
        ("aggressive:0@0", "aggressive: factor must be a fraction"),
        ("noise:0.5@-1", "noise: time must be"),
        ("faster:1.e.2@0", "must be numbers"),
    ],
)
def test_bad_perturbations_are_one_line(text: str, message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_perturbation(text)
    assert message in str(err.value)
    assert "\n" not in str(err.value)


def test_constructor_validates() -> None:
    with pytest.raises(ScenarioError, match="noise: factor"):
        DrivingPerturbation("noise", 2.0)
