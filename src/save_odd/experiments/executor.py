"""One seam for many independent tasks: in process, local processes, or a Dask cluster."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from save_odd.engine.dispatch import cpu_count, limit_worker_threads
from save_odd.errors import DependencyNotInstalled, ExperimentError, OptionError

__all__ = [
    "DISTRIBUTED_HINT",
    "Executor",
    "default_workers",
    "die_with",
    "distributed_available",
    "probe_scheduler",
    "run_tasks",
    "start_worker",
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
    """The cores this process may use: the default worker count, and the most ever started.

    More local processes than cores only compete for them (and each holds its own copy of
    numpy and the models), so :attr:`Executor.processes` caps ``--workers`` here.
    """
    return cpu_count()


@dataclass(frozen=True)
class Executor:
    """Where tasks run.

    Attributes:
        workers: Processes asked for (1: in this process; more: a standard-library process
            pool forked from a server that has imported ``save_odd`` once, see
            :data:`LOCAL_POOL`), of which at most :func:`default_workers` start
            (:attr:`processes`). Ignored with ``scheduler``.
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
    def processes(self) -> int:
        """Local processes that run tasks: ``workers``, capped at :func:`default_workers`.

        The one place the cap is decided (``--workers 1000`` on 2 cores starts 2).
        """
        return max(1, min(self.workers, default_workers()))

    @property
    def in_process(self) -> bool:
        """Whether tasks run in this process, one after the other."""
        return self.scheduler is None and self.processes == 1

    def describe(self) -> str:
        """A few words for logs and reports (``in process``, ``2 local processes``...)."""
        if self.scheduler is not None:
            return f"Dask scheduler {self.scheduler}"
        n = self.processes
        capped = f", capped from {self.workers} at the cores" if n < self.workers else ""
        return "in process" + capped if n == 1 else f"{n} local processes{capped}"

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


MAX_HANDSHAKE_BYTES = 1 << 20
"""Largest first message accepted from a scheduler: Dask's handshake is a few hundred bytes;
a peer that announces more is not Dask (a random 8-byte prefix asked for 3 EiB)."""


def _recv_exactly(sock: Any, n: int, deadline: float) -> bytes:
    import time

    data = b""
    while len(data) < n:
        left = deadline - time.monotonic()
        if left <= 0:
            raise TimeoutError
        sock.settimeout(left)
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise ConnectionError("the peer closed the connection")
        data += chunk
    return data


def probe_scheduler(address: str, timeout_s: float) -> None:
    """Check, within ``timeout_s``, that a ``tcp://`` address answers as a Dask scheduler.

    A Dask server speaks first: an 8-byte length, then that many bytes of handshake. A peer
    that says nothing, closes, or announces an implausible length is refused here, before
    ``distributed`` would wait for it or allocate what it announces. Other protocols
    (``tls://``, ``inproc://``) are left to ``distributed``, which bounds its own connect.

    Raises:
        ExperimentError: The peer cannot be reached or is not a Dask scheduler (one line).
    """
    import socket
    import struct
    import time
    from urllib.parse import urlsplit

    parts = urlsplit(address)
    if parts.scheme != "tcp":
        return
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        raise ExperimentError(f"--scheduler {address}: not an address tcp://HOST:PORT") from None
    if not host or port is None:
        raise ExperimentError(f"--scheduler {address}: not an address tcp://HOST:PORT")
    deadline = time.monotonic() + timeout_s
    try:
        with socket.create_connection((host, port), timeout=timeout_s) as sock:
            (size,) = struct.unpack("<Q", _recv_exactly(sock, 8, deadline))
            if not 8 <= size <= MAX_HANDSHAKE_BYTES:
                raise ExperimentError(
                    f"{address} is not a Dask scheduler (its first message announces "
                    f"{size} bytes; Dask's handshake is at most {MAX_HANDSHAKE_BYTES})"
                )
            (frames,) = struct.unpack("<Q", _recv_exactly(sock, 8, deadline))
            if not 1 <= frames <= 64:
                raise ExperimentError(
                    f"{address} is not a Dask scheduler (its first message has {frames} "
                    "frames, not a handshake)"
                )
    except TimeoutError:
        raise ExperimentError(
            f"{address} did not answer as a Dask scheduler within {timeout_s:g} s"
        ) from None
    except OSError as exc:
        raise ExperimentError(
            f"cannot reach the Dask scheduler at {address} ({exc.strerror or exc})"
        ) from None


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
        return _pool(fn, tasks, min(ex.processes, total), progress, on_result)
    dist = _distributed()
    probe_scheduler(ex.scheduler, ex.connect_timeout_s)
    try:
        client = dist.Client(ex.scheduler, timeout=f"{ex.connect_timeout_s}s")
    except Exception as exc:  # whatever a peer that is not Dask makes distributed raise
        raise ExperimentError(
            f"cannot use the Dask scheduler at {ex.scheduler} ({type(exc).__name__}: "
            f"{' '.join(str(exc).split())[:200]})"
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
    before = set(multiprocessing.active_children())
    # each worker ends with the campaign and takes a share of the cores for its BLAS and
    # engine threads, not every core each
    pool = ProcessPoolExecutor(
        max_workers=workers,
        mp_context=ctx,
        initializer=start_worker,
        initargs=(os.getpid(), workers),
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
    except BaseException:  # a task's error, Ctrl-C or SIGTERM: stop the workers, now
        _stop(set(multiprocessing.active_children()) - before)
        # with its workers gone the pool's manager thread ends at once; joining it here keeps
        # it from racing the interpreter's exit hook on a closed pipe (CPython 3.11 prints
        # "Exception ignored ... Bad file descriptor" when that race is lost)
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown()
    return results


WATCH_PARENT_S = 0.5
"""How often a worker checks that the process that started the pool is still alive."""


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, killed but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:  # noqa: PTH123 - /proc, not user data
            state = fh.read().rsplit(b")", 1)[-1].split()[0]
    except (OSError, IndexError):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True
    return state not in (b"Z", b"X")


def start_worker(parent: int, workers: int) -> None:
    """Pool worker start-up: :func:`die_with` the campaign, threads limited to a share."""
    die_with(parent)
    limit_worker_threads(workers)


def die_with(parent: int) -> None:
    """Pool worker start-up: end this worker when ``parent`` (the campaign) ends.

    Two guards, because a worker's own parent is the fork server, not the campaign: the
    kernel kills the worker when the fork server dies (``PR_SET_PDEATHSIG``, Linux), and a
    daemon thread ends it within :data:`WATCH_PARENT_S` of the campaign process ending,
    however it ended (SIGKILL included). The resource tracker then sees its last client go
    and exits too, so nothing outlives the command.
    """
    import signal
    import threading
    import time

    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass

    def watch() -> None:
        while _alive(parent):
            time.sleep(WATCH_PARENT_S)
        os._exit(1)

    threading.Thread(target=watch, name="save-odd-parent-watch", daemon=True).start()


def _stop(processes: set[Any]) -> None:
    """Terminate, then kill, the pool's worker processes; reap them (bounded: 5 s)."""
    import time

    for p in processes:
        p.terminate()
    deadline = time.monotonic() + 5.0
    for p in processes:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            p.kill()
            p.join(1.0)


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
