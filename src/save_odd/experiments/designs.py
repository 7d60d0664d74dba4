"""The pre-deployment design study on an executor: one task per sampled design."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from save_odd.domain import Design, Domain, DomainScenario
from save_odd.domain.study import DesignOutcome, DesignReport
from save_odd.experiments.executor import Executor, run_tasks

__all__ = ["DesignTask", "evaluate_task", "run_designs_on"]


@dataclass(frozen=True)
class DesignTask:
    """One design of the study: what a worker needs (picklable; the domain by its name)."""

    domain: str
    scenario: DomainScenario
    design: Design
    index: int
    episodes: int
    seed: int
    out_dir: str
    properties: tuple[str, ...]


def evaluate_task(task: DesignTask) -> DesignOutcome:
    """Simulate, learn, save and check one design (``domain.study.evaluate_design``)."""
    from save_odd.domain.registry import get_domain
    from save_odd.domain.study import evaluate_design

    return evaluate_design(
        get_domain(task.domain),
        task.scenario,
        task.design,
        index=task.index,
        episodes=task.episodes,
        seed=task.seed,
        out_dir=Path(task.out_dir),
        properties=task.properties,
    )


def run_designs_on(
    domain: Domain,
    scenario: DomainScenario,
    *,
    n_designs: int,
    seed: int,
    episodes: int,
    out_dir: str | Path,
    properties: Sequence[str],
    designs: Sequence[Design] | None = None,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> DesignReport:
    """:func:`~save_odd.domain.study.run_designs` with the designs spread over ``executor``.

    The same designs, seeds and report as ``run_designs`` (the designs are sampled here from
    the domain, each simulated with :func:`~save_odd.domain.defaults.design_seed`, unless
    ``designs`` are given); the workers find the domain by name in the registry and write the
    SCG files, so they must see ``out_dir``. ``progress`` is called with ``(designs done,
    designs)``.
    """
    import numpy as np

    from save_odd.domain.defaults import design_seed
    from save_odd.domain.study import finish_report, output_folder

    out = output_folder(out_dir)
    chosen = (
        list(designs)
        if designs is not None
        else domain.sample_designs(n_designs, np.random.default_rng(seed))
    )
    tasks = [
        DesignTask(
            domain.name, scenario, d, i, episodes, design_seed(seed, i), str(out), tuple(properties)
        )
        for i, d in enumerate(chosen)
    ]
    outcomes = run_tasks(evaluate_task, tasks, executor=executor, progress=progress)
    return finish_report(scenario, seed, episodes, properties, outcomes, out)
