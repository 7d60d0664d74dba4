"""The pre-deployment design study on an executor: one task per sampled design."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from save_odd.experiments.executor import Executor, run_tasks
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.designs import DesignOutcome, DesignReport
from save_odd.maritime.scenario import Scenario

__all__ = ["DesignTask", "evaluate_task", "run_designs_on"]


@dataclass(frozen=True)
class DesignTask:
    """One design of the study: what a worker needs (picklable)."""

    scenario: Scenario
    design: ControllerDesign
    index: int
    episodes: int
    seed: int
    out_dir: str
    properties: tuple[str, ...]


def evaluate_task(task: DesignTask) -> DesignOutcome:
    """Simulate, learn, save and check one design (``maritime.designs.evaluate_design``)."""
    from save_odd.maritime.designs import evaluate_design

    return evaluate_design(
        task.scenario,
        task.design,
        index=task.index,
        episodes=task.episodes,
        seed=task.seed,
        out_dir=Path(task.out_dir),
        properties=task.properties,
    )


def run_designs_on(
    scenario: Scenario,
    *,
    n_designs: int,
    seed: int,
    episodes: int,
    out_dir: str | Path,
    properties: Sequence[str],
    crash_stop: bool | None = False,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> DesignReport:
    """:func:`~save_odd.maritime.designs.run_designs` with the designs spread over ``executor``.

    The same designs, seeds and report as ``run_designs`` (the designs are sampled here, each
    simulated with :func:`~save_odd.maritime.designs.design_seed`); the workers write the SCG
    files, so they must see ``out_dir``. ``progress`` is called with ``(designs done,
    designs)``.
    """
    import numpy as np

    from save_odd.maritime.controller import sample_designs
    from save_odd.maritime.designs import design_seed, finish_report, output_folder

    out = output_folder(out_dir)
    chosen = sample_designs(n_designs, rng=np.random.default_rng(seed), crash_stop=crash_stop)
    tasks = [
        DesignTask(scenario, d, i, episodes, design_seed(seed, i), str(out), tuple(properties))
        for i, d in enumerate(chosen)
    ]
    outcomes = run_tasks(evaluate_task, tasks, executor=executor, progress=progress)
    return finish_report(scenario, seed, episodes, properties, outcomes, out)
