"""One seam for many independent tasks: in process, local processes, or a Dask cluster."""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from save_odd.errors import DependencyNotInstalled, ExperimentError, OptionError

__all__ = [
    "DISTRIBUTED_HINT",
    "Executor",
    "default_workers",
    "distributed_available",
    "run_tasks",
]

T = TypeVar("T")
R = TypeVar("R")

DISTRIBUTED_HINT = (
    "local processes (--workers > 1) and Dask clusters (--scheduler) need the optional "
    "'distributed' package: pip install 'save-odd[distributed]' (or use --workers 1)"
)
"""The one line shown when ``distributed`` is missing."""


def distributed_available() -> bool:
    """Whether the optional ``distributed`` package can be imported (without importing it)."""
    import importlib.util

    try:
        return importlib.util.find_spec("distributed") is not None
    except (ImportError, ValueError):
        return False


def default_workers() -> int:
    """The default worker count: the cores this process may use, or 1 without ``distributed``.

    A plain install (no ``save-odd[distributed]``) therefore runs in process by default; only
    an explicit ``--workers N`` asks for the extra.
    """
    if not distributed_available():
        return 1
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class Executor:
    """Where tasks run.

    Attributes:
        workers: Processes (1: in this process, no dependency; more: a
            ``distributed.LocalCluster`` of that many single-threaded worker processes).
            Ignored with ``scheduler``.
        scheduler: Address of a running Dask scheduler (``tcp://HOST:PORT``), e.g. one started
            with ``dask scheduler`` or by ``dask_jobqueue.SLURMCluster``; its workers must see
            the same files at the same paths.
        connect_timeout_s: How long to try to reach ``scheduler``.
    """

    workers: int = 1
    scheduler: str | None = None
    connect_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, int):
            raise OptionError(f"workers must be an integer >= 1, got {self.workers!r}")
        if self.workers < 1:
            raise OptionError(f"workers must be >= 1, got {self.workers}")
        if self.scheduler is not None and "://" not in self.scheduler:
            raise OptionError(
                f"scheduler must be an address like tcp://HOST:PORT, got {self.scheduler!r}"
            )

    @property
    def in_process(self) -> bool:
        """Whether tasks run in this process, one after the other."""
        return self.scheduler is None and self.workers == 1

    def describe(self) -> str:
        """A few words for logs and reports (``in process``, ``2 local processes``...)."""
        if self.scheduler is not None:
            return f"Dask scheduler {self.scheduler}"
        return "in process" if self.workers == 1 else f"{self.workers} local processes"

    def map(
        self,
        fn: Callable[[T], R],
        tasks: Sequence[T],
        *,
        progress: Callable[[int, int], None] | None = None,
        on_result: Callable[[int, R], None] | None = None,
    ) -> list[R]:
        """:func:`run_tasks` with this executor."""
        return run_tasks(fn, tasks, executor=self, progress=progress, on_result=on_result)


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise DependencyNotInstalled(DISTRIBUTED_HINT) from None
    return distributed


def run_tasks(
    fn: Callable[[T], R],
    tasks: Sequence[T],
    *,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_result: Callable[[int, R], None] | None = None,
) -> list[R]:
    """Run ``fn`` on every task and return the results in task order.

    The tasks must be independent; with more than one worker, ``fn`` and the tasks are
    pickled (a module-level function and plain data). Results come back to this process as
    they finish: ``on_result(index, result)`` is called here, in completion order (save each
    result there to make a long run resumable), and ``progress(done, total)`` after each.

    Args:
        fn: The task function.
        tasks: The tasks.
        executor: Where to run them (default: in process).
        progress: Called with ``(tasks done, tasks)``.
        on_result: Called with ``(task index, result)`` as each task finishes.

    Returns:
        ``[fn(t) for t in tasks]``, whatever the executor.

    Raises:
        DependencyNotInstalled: More than one worker or a scheduler without ``distributed``.
        ExperimentError: The scheduler cannot be reached.

    >>> run_tasks(abs, [-2, 3, -1])
    [2, 3, 1]
    """
    ex = executor or Executor()
    total = len(tasks)
    if ex.in_process or total == 0:
        results: list[R] = []
        for i, task in enumerate(tasks):
            results.append(fn(task))
            if on_result is not None:
                on_result(i, results[-1])
            if progress is not None:
                progress(i + 1, total)
        return results
    dist = _distributed()
    if ex.scheduler is not None:
        try:
            client = dist.Client(ex.scheduler, timeout=f"{ex.connect_timeout_s}s")
        except (OSError, TimeoutError) as exc:
            raise ExperimentError(
                f"cannot reach the Dask scheduler at {ex.scheduler} ({exc})"
            ) from None
        with client:
            return _gather(dist, client, fn, tasks, progress, on_result)
    with (
        dist.LocalCluster(
            n_workers=min(ex.workers, total),
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",
            silence_logs=logging.ERROR,
        ) as cluster,
        dist.Client(cluster) as client,
    ):
        return _gather(dist, client, fn, tasks, progress, on_result)


def _gather(
    dist: Any,
    client: Any,
    fn: Callable[[T], R],
    tasks: Sequence[T],
    progress: Callable[[int, int], None] | None,
    on_result: Callable[[int, R], None] | None,
) -> list[R]:
    futures = client.map(fn, list(tasks), pure=False)
    index = {f.key: i for i, f in enumerate(futures)}
    results: list[Any] = [None] * len(futures)
    try:
        for done, future in enumerate(dist.as_completed(futures), start=1):
            i = index[future.key]
            results[i] = future.result()
            if on_result is not None:
                on_result(i, results[i])
            if progress is not None:
                progress(done, len(futures))
    finally:
        client.cancel([f for f in futures if not f.done()])
    return results
