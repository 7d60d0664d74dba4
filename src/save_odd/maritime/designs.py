"""The maritime design study: the paper's properties and the study bound to the maritime domain.

The study itself runs on any domain (:mod:`save_odd.domain.study`); :func:`run_designs` and
:func:`evaluate_design` here are it on :data:`~save_odd.maritime.domain.MARITIME`, with the
crash stop of the sampled controllers as an option.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from save_odd.domain.defaults import PAPER_PROPERTIES
from save_odd.domain.study import (
    DesignOutcome,
    DesignReport,
    finish_report,
    output_folder,
    write_report,
)
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.perturbations import Perturbation
from save_odd.maritime.portfolio import SEAMAN_PORTFOLIO, STRESS_PERTURBATIONS
from save_odd.maritime.scenario import Scenario

__all__ = [
    "PAPER_PROPERTIES",
    "SEAMAN_PORTFOLIO",
    "STRESS_PERTURBATIONS",
    "DesignOutcome",
    "DesignReport",
    "evaluate_design",
    "finish_report",
    "output_folder",
    "run_designs",
    "sampled_controllers",
    "write_report",
]


def sampled_controllers(
    n_designs: int, seed: int, crash_stop: bool | None = False
) -> list[ControllerDesign]:
    """The controllers a study seeded ``seed`` samples (weights uniform in [0, 3]).

    ``crash_stop`` False is the maritime domain's own sample; True or None (drawn per design)
    are the ``--crash-stop on|random`` of ``save-odd design``.
    """
    import numpy as np

    from save_odd.maritime.controller import sample_designs

    return sample_designs(n_designs, rng=np.random.default_rng(seed), crash_stop=crash_stop)


def evaluate_design(
    scenario: Scenario,
    design: ControllerDesign,
    *,
    index: int = 0,
    episodes: int,
    seed: int,
    out_dir: Path,
    properties: Sequence[str] = PAPER_PROPERTIES,
    perturbations: Sequence[Perturbation] | None = None,
    progress: Callable[[int], None] | None = None,
) -> DesignOutcome:
    """One maritime design (:func:`save_odd.domain.study.evaluate_design`)."""
    from save_odd.domain.study import evaluate_design as evaluate
    from save_odd.maritime.domain import MARITIME

    return evaluate(
        MARITIME,
        scenario,
        design,
        index=index,
        episodes=episodes,
        seed=seed,
        out_dir=out_dir,
        properties=properties,
        perturbations=perturbations,
        progress=progress,
    )


def run_designs(
    scenario: Scenario,
    *,
    n_designs: int,
    seed: int,
    episodes: int,
    out_dir: str | Path,
    properties: Sequence[str] = PAPER_PROPERTIES,
    designs: Sequence[ControllerDesign] | None = None,
    crash_stop: bool | None = False,
    progress: Callable[[int, int], None] | None = None,
) -> DesignReport:
    """Sample maritime designs and evaluate each (:func:`save_odd.domain.study.run_designs`).

    Args:
        scenario: The scenario.
        n_designs: Designs to sample (ignored when ``designs`` is given).
        seed: Seeds the design sampling and, offset by the design index, each simulation.
        episodes: Simulated episodes per design.
        out_dir: Folder for the SCGs and the report (created).
        properties: PCTL properties checked.
        designs: Explicit designs instead of sampled ones.
        crash_stop: Crash stop for the sampled designs (None: drawn at random per design).
        progress: Called with ``(design index, episode-steps simulated in it)``.

    Returns:
        The report (also written as ``report.json`` and ``report.md`` in ``out_dir``).
    """
    from save_odd.domain.study import run_designs as run
    from save_odd.maritime.domain import MARITIME

    chosen = list(designs) if designs is not None else None
    if chosen is None and crash_stop is not False:
        chosen = sampled_controllers(n_designs, seed, crash_stop)
    return run(
        MARITIME,
        scenario,
        n_designs=n_designs,
        seed=seed,
        episodes=episodes,
        out_dir=out_dir,
        properties=properties,
        designs=chosen,
        progress=progress,
    )
