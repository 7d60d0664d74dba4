from __future__ import annotations

import math
from typing import Annotated

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import AfterValidator, BaseModel, ValidationError

from save_odd.errors import SaveOddError
from save_odd.io.numbers import MAX_SEED, SEED, Limits, check_option


@pytest.mark.parametrize(
    ("limits", "value", "problem"),
    [
        (Limits(gt=0), math.inf, "must be a finite number greater than 0, got inf"),
        (Limits(gt=0), -math.inf, "must be a finite number greater than 0, got -inf"),
        (Limits(gt=0), math.nan, "must be a finite number greater than 0, got nan"),
        (Limits(gt=0), 0.0, "must be a finite number greater than 0, got 0"),
        (Limits(ge=0), -1e-6, "must be a finite number at least 0, got -1e-06"),
        (Limits(le=1), 2, "must be a finite number at most 1, got 2"),
        (Limits(lt=1), 1, "must be a finite number less than 1, got 1"),
        (Limits(gt=0, lt=1), 1.0, "must be a finite number in (0, 1), got 1"),
        (Limits(ge=1, le=64, integer=True), 2.5, "must be a whole number in [1, 64], got 2.5"),
        (SEED, -1, f"must be a whole number in [0, {MAX_SEED}], got -1"),
        (SEED, np.int64(-7), f"must be a whole number in [0, {MAX_SEED}], got -7"),
        (SEED, 10**400, f"must be a whole number in [0, {MAX_SEED}], got a 401-digit number"),
        (Limits(), math.nan, "must be a finite number, got nan"),
        (Limits(gt=0, words="> 0 (and small)"), 0, "must be > 0 (and small), got 0"),
    ],
)
def test_problems_are_worded_as_written(limits: Limits, value: float, problem: str) -> None:
    assert limits.problem(value) == problem
    with pytest.raises(ValueError) as info:
        limits(value)
    assert str(info.value) == problem
    with pytest.raises(SaveOddError) as err:
        limits.check(value, "--x")
    assert str(err.value) == f"--x {problem}"


@pytest.mark.parametrize("value", [0.5, 1, 1e-300, np.float64(0.25), np.int64(1)])
def test_good_values_pass_through(value: float) -> None:
    assert check_option(value, "--p", gt=0, le=1) is value


@settings(deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1e6, 1e6), st.booleans())
def test_accepts_exactly_finite_values_above_the_bound(x: float, low: float, whole: bool) -> None:
    ok = math.isfinite(x) and x > low and (not whole or x.is_integer())
    assert (Limits(gt=low, integer=whole).problem(x) is None) == ok


def test_same_check_in_a_pydantic_model() -> None:
    class Model(BaseModel):
        step: Annotated[float, AfterValidator(Limits(gt=0))]

    assert Model(step=2).step == 2.0
    with pytest.raises(ValidationError, match="must be a finite number greater than 0, got inf"):
        Model(step=math.inf)
