"""One seam for many independent tasks: in process, local processes, or a Dask cluster."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from save_odd.engine.dispatch import cpu_count, limit_worker_threads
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
    "Dask clusters (--scheduler) need the optional 'distributed' package: "
    "pip install 'save-odd[distributed]' (or use --workers N for local processes)"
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
    """The default worker count: the cores this process may use (local processes need nothing)."""
    return cpu_count()


@dataclass(frozen=True)
class Executor:
    """Where tasks run.

    Attributes:
        workers: Processes (1: in this process; more: a standard-library process pool of
            that many workers, forked from a server that has imported ``save_odd`` once, see
            :data:`LOCAL_POOL`). Ignored with ``scheduler``.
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
        DependencyNotInstalled: A scheduler without ``distributed``.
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
    if ex.scheduler is None:
        return _pool(fn, tasks, min(ex.workers, total), progress, on_result)
    dist = _distributed()
    try:
        client = dist.Client(ex.scheduler, timeout=f"{ex.connect_timeout_s}s")
    except (OSError, TimeoutError) as exc:
        raise ExperimentError(
            f"cannot reach the Dask scheduler at {ex.scheduler} ({exc})"
        ) from None
    with client:
        return _gather(dist, client, fn, tasks, progress, on_result)


LOCAL_POOL = "forkserver"
"""How ``--workers N`` starts its processes: :class:`concurrent.futures.ProcessPoolExecutor`
with the ``forkserver`` start method, the server preloading :data:`PRELOAD`. A worker then
starts in a fraction of a second with numpy and ``save_odd`` already imported (a
``distributed.LocalCluster`` took about 1.4 s to start and ran its scheduler and nannies on
the same two cores: ``benchmarks/campaign.py`` measures both side by side). ``fork`` itself is
not used: the parent may hold threads (the progress bar's) whose locks a fork would copy."""

PRELOAD = ("numpy", "save_odd.domain", "save_odd.experiments.campaign")
"""Modules the fork server imports once, so that every worker starts with them."""


def _pool(
    fn: Callable[[T], R],
    tasks: Sequence[T],
    workers: int,
    progress: Callable[[int, int], None] | None,
    on_result: Callable[[int, R], None] | None,
) -> list[R]:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    ctx = multiprocessing.get_context(LOCAL_POOL)
    ctx.set_forkserver_preload(list(PRELOAD))
    results: list[Any] = [None] * len(tasks)
    # each worker's BLAS and engine threads: a share of the cores, not every core each
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=ctx,
        initializer=limit_worker_threads,
        initargs=(workers,),
    )
    try:
        pending = {pool.submit(fn, task): i for i, task in enumerate(tasks)}
        done = 0
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in sorted(finished, key=pending.__getitem__):
                i = pending.pop(future)
                results[i] = future.result()
                done += 1
                if on_result is not None:
                    on_result(i, results[i])
                if progress is not None:
                    progress(done, len(tasks))
    except BaseException:  # a task's error or Ctrl-C: start nothing more, wait for nothing
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    return results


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
