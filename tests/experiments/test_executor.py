from __future__ import annotations

import sys

import pytest

from save_odd.errors import DependencyNotInstalled, ExperimentError, OptionError, ScenarioError
from save_odd.experiments.executor import Executor, default_workers, run_tasks
from save_odd.maritime.perturbations import parse_perturbation


def test_in_process_order_progress_and_results() -> None:
    seen: list[tuple[int, int]] = []
    ticks: list[tuple[int, int]] = []
    out = run_tasks(
        abs,
        [-3, 1, -2],
        on_result=lambda i, r: seen.append((i, r)),
        progress=lambda d, t: ticks.append((d, t)),
    )
    assert out == [3, 1, 2]
    assert seen == [(0, 3), (1, 1), (2, 2)]
    assert ticks == [(1, 3), (2, 3), (3, 3)]
    assert run_tasks(abs, []) == []


def test_local_cluster_keeps_task_order() -> None:
    seen: dict[int, int] = {}
    ticks: list[int] = []
    tasks = [-5, 4, -3, 2, -1, 0]
    out = Executor(workers=2).map(
        abs, tasks, on_result=seen.__setitem__, progress=lambda d, t: ticks.append(d)
    )
    assert out == [5, 4, 3, 2, 1, 0]
    assert seen == {i: abs(t) for i, t in enumerate(tasks)}
    assert ticks == [1, 2, 3, 4, 5, 6]


def test_scheduler_address_runs_on_that_cluster() -> None:
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=":0") as cluster:
        ex = Executor(scheduler=cluster.scheduler_address)
        assert ex.map(abs, [-1, -2]) == [1, 2]
        assert "Dask scheduler" in ex.describe()


@pytest.mark.parametrize("workers", [1, 2])
def test_a_task_error_reaches_the_caller(workers: int) -> None:
    with pytest.raises(ScenarioError, match="expected NAME:FACTOR@TIME"):
        run_tasks(parse_perturbation, ["speedup:2@1", "nonsense"], executor=Executor(workers))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"workers": 0}, "workers must be >= 1"),
        ({"workers": -2}, "workers must be >= 1"),
        ({"workers": True}, "workers must be an integer"),
        ({"workers": 1.5}, "workers must be an integer"),
        ({"scheduler": "localhost:8786"}, "tcp://HOST:PORT"),
    ],
)
def test_bad_executor(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(OptionError, match=message):
        Executor(**kwargs)  # type: ignore[arg-type]


def test_unreachable_scheduler_is_one_line() -> None:
    ex = Executor(scheduler="tcp://127.0.0.1:1", connect_timeout_s=1.0)
    with pytest.raises(
        ExperimentError, match=r"cannot reach the Dask scheduler at tcp://127\.0\.0\.1:1"
    ):
        ex.map(abs, [1])


def test_without_distributed(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(DependencyNotInstalled, match=r"save-odd\[distributed\]"):
        Executor(scheduler="tcp://127.0.0.1:1").map(abs, [1, 2])
    assert Executor(1).map(abs, [-1]) == [1]  # one worker needs nothing
    assert Executor(2).map(abs, [-1, -2, 3]) == [1, 2, 3]  # local processes need nothing
    assert default_workers() >= 1


def test_default_workers() -> None:
    assert default_workers() >= 1
    assert Executor().in_process and Executor().describe() == "in process"
    n = default_workers()
    if n > 1:
        assert Executor(n).describe() == f"{n} local processes"
    assert Executor(n + 1).describe().endswith(f"capped from {n + 1} at the cores")


def test_local_pool_stops_at_the_first_error_and_keeps_what_finished() -> None:
    seen: dict[int, object] = {}
    with pytest.raises(ScenarioError, match="expected NAME:FACTOR@TIME"):
        run_tasks(
            parse_perturbation,
            ["speedup:2@1", "nonsense", *["crowd:2@1"] * 6],
            executor=Executor(2),
            on_result=seen.__setitem__,
        )
    assert 1 not in seen  # the failed task has no result
