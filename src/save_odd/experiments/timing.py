"""Wall-clock medians for the experiments and benchmarks."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

__all__ = ["timed"]


def timed(fn: Callable[[], object], repeats: int, *, warmup: bool = True) -> float:
    """Median wall time of ``repeats`` calls of ``fn`` (after one untimed call if ``warmup``).

    >>> timed(lambda: None, 3) >= 0.0
    True
    """
    if warmup:
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)
