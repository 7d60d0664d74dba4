"""The pre-deployment design study on an executor: one task per sampled design.

The study is :func:`save_odd.domain.study.run_designs` (the one design loop);
:func:`executor_runner` is what it is given to spread its designs over an executor.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from save_odd.domain.study import TaskRunner
from save_odd.experiments.executor import Executor, run_tasks

__all__ = ["executor_runner"]


def executor_runner(
    executor: Executor | None, progress: Callable[[int, int], None] | None = None
) -> TaskRunner:
    """The design study's ``run_tasks`` on ``executor`` (``progress``: designs done, designs)."""
    return partial(run_tasks, executor=executor, progress=progress)
