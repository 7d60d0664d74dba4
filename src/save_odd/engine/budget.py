"""Work and memory limits: the one place that decides whether a bound or a size is affordable."""

from __future__ import annotations

from save_odd.errors import LimitError
from save_odd.io.memory import available_memory, format_bytes, require_memory

__all__ = [
    "MAX_ITERATION_WORK",
    "STEP_OVERHEAD",
    "available_memory",
    "format_bytes",
    "require_count",
    "require_memory",
    "step_allowance",
    "steps_refused",
]

MAX_ITERATION_WORK = 2 * 10**10
"""Multiply-adds a bounded iteration may spend (some seconds to a minute on one core).

Each step counts at least :data:`STEP_OVERHEAD`, so tiny models get at most two million steps.

A bounded until, globally or robust step sequence whose bound ``k`` times the work of one step
(non-zeros times columns) fits runs all ``k`` steps, stopping early at an exact fixed point
(an iterate equal to the one before, after which every iterate is the same). A larger bound
runs as many steps as fit; when an exact fixed point comes within them the answer is exact
for any ``k``; otherwise the native bounded until squares the step (when that fits the limit
too) and everything else refuses the bound with a :class:`LimitError`.
"""

STEP_OVERHEAD = 10**4
"""The least work one step counts for: its fixed cost (tens of microseconds) in multiply-adds."""


def step_allowance(steps: int, work_per_step: int, limit: int | None = None) -> int:
    """How many of ``steps`` steps of ``work_per_step`` multiply-adds the work limit allows.

    Args:
        steps: The bound k >= 0.
        work_per_step: The work of one step (at least 1 is assumed).
        limit: The work limit; :data:`MAX_ITERATION_WORK` when None.

    Returns:
        ``steps`` when they fit, else the number of steps that do (at least 1).

    Example:
        >>> step_allowance(10**12, 10**6, limit=10**9)
        1000
        >>> step_allowance(50, 10**6)
        50
    """
    cap = MAX_ITERATION_WORK if limit is None else limit
    return min(steps, max(1, cap // max(STEP_OVERHEAD, work_per_step)))


def steps_refused(
    what: str, steps: int, allowed: int, work_per_step: int, limit: int | None = None
) -> LimitError:
    """The error for a bound whose iterates reach no fixed point within the work limit.

    Args:
        what: What was computed (e.g. ``'F<=1000000 "f1"'`` or ``"robust G<=k"``).
        steps: The bound asked for.
        allowed: The steps the limit allowed (all run, none a fixed point).
        work_per_step: The work of one step.
        limit: The work limit; :data:`MAX_ITERATION_WORK` when None.

    Returns:
        The :class:`LimitError` to raise.
    """
    cap = MAX_ITERATION_WORK if limit is None else limit
    return LimitError(
        f"{what}: step bound {steps} reaches no fixed point within {allowed} steps of "
        f"{work_per_step} multiply-adds each (work limit {cap:.3g}, "
        "save_odd.engine.budget.MAX_ITERATION_WORK); use a smaller bound or the unbounded form"
    )


def require_count(what: str, count: float, limit: int) -> int:
    """Refuse a count of steps, episodes or items past its documented limit.

    Args:
        what: What is counted, as the message should name it (``"simulation steps"``).
        count: The count asked for (may be a float from a division, inf or NaN).
        limit: The most allowed.

    Returns:
        The count as an int.

    Raises:
        LimitError: The count is not finite, negative or above ``limit``.

    Example:
        >>> require_count("episodes", 12, 1000)
        12
    """
    if count != count or count in (float("inf"), float("-inf")):  # NaN or infinite
        raise LimitError(f"{what}: {count} is not a finite number (limit {limit})")
    if count < 0:
        raise LimitError(f"{what}: {count} is negative")
    if count > limit:
        raise LimitError(f"{what}: {count:.6g} is above the limit of {limit}")
    return int(count)
