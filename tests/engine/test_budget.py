from __future__ import annotations

import math

import pytest

from save_odd.engine import budget
from save_odd.engine.budget import (
    available_memory,
    format_bytes,
    require_count,
    require_memory,
    step_allowance,
    steps_refused,
)
from save_odd.errors import LimitError, SaveOddError


def test_step_allowance_keeps_bounds_that_fit() -> None:
    assert step_allowance(50, 10**6) == 50
    assert step_allowance(0, 10**6) == 0


def test_step_allowance_caps_huge_bounds_by_the_work_limit() -> None:
    assert step_allowance(10**12, 10**6, limit=10**9) == 1000
    assert step_allowance(10**12, 10**6) == budget.MAX_ITERATION_WORK // 10**6
    # Tiny steps count their fixed cost: at most limit / STEP_OVERHEAD of them.
    assert step_allowance(10**12, 1) == budget.MAX_ITERATION_WORK // budget.STEP_OVERHEAD
    assert step_allowance(10**12, 10**30, limit=10) == 1


def test_steps_refused_names_the_bound_and_the_limit() -> None:
    error = steps_refused("F<=k", 10**12, 1000, 10**6, limit=10**9)
    assert isinstance(error, LimitError) and isinstance(error, SaveOddError)
    text = str(error)
    assert "1000000000000" in text and "1e+09" in text and "MAX_ITERATION_WORK" in text
    assert "\n" not in text


@pytest.mark.parametrize(
    ("count", "message"),
    [
        (math.inf, "not a finite number"),
        (-math.inf, "not a finite number"),
        (math.nan, "not a finite number"),
        (-1, "negative"),
        (10**12, "above the limit of 1000"),
        (1000.5, "above the limit of 1000"),
    ],
)
def test_require_count_refuses(count: float, message: str) -> None:
    with pytest.raises(LimitError, match=message) as info:
        require_count("simulation steps", count, 1000)
    assert str(info.value).startswith("simulation steps: ")


def test_require_count_passes_counts_within_the_limit() -> None:
    assert require_count("episodes", 1000, 1000) == 1000
    assert require_count("episodes", 12.0, 1000) == 12


def test_require_memory_refuses_before_allocating() -> None:
    with pytest.raises(LimitError, match=r"dense 30000 x 30000 matrix needs 6\.7 GiB, more than"):
        require_memory("dense 30000 x 30000 matrix", 30000 * 30000 * 8, available=2**30)
    require_memory("small", 1024, available=2**30)


def test_require_memory_reads_the_machine() -> None:
    free = available_memory()
    assert free is None or free > 0
    require_memory("nothing", 0)
    if free is not None:
        with pytest.raises(LimitError, match="memory available"):
            require_memory("everything", 2**62)


@pytest.mark.parametrize(
    ("size", "text"), [(0, "0 B"), (1023, "1023 B"), (1536, "1.5 KiB"), (7.2e9, "6.7 GiB")]
)
def test_format_bytes(size: float, text: str) -> None:
    assert format_bytes(size) == text
