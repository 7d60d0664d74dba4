"""Sweeps: the RQ2 campaign at each strength of one perturbation (failure rate against drift)."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from save_odd.errors import ExperimentError
from save_odd.experiments.campaign import CampaignSpec, run_campaigns
from save_odd.experiments.executor import Executor
from save_odd.experiments.rq2 import campaign_agent, summarise_replicates

__all__ = ["SWEEP_FILE", "check_sweep_start", "point_folder", "run_sweep", "sweep_specs"]

SWEEP_FILE = "sweep.json"
"""The sweep summary in the run folder (with ``sweep.png``)."""


def point_folder(out: Path, name: str, strength: float) -> Path:
    """The run folder of one strength (``out/points/speedup-1.5``)."""
    return out / "points" / f"{name}-{strength:g}"


def check_sweep_start(scenario: str | Path, at_s: float, steps: int | None = None) -> None:
    """Refuse a sweep whose perturbation starts at or after the horizon (it would never act).

    ``steps`` is the campaign's ``--steps`` (None: the scenario's horizon).

    Raises:
        ExperimentError: ``at_s`` is not before the horizon.
    """
    from save_odd.domain.registry import get_domain, scenario_domain

    sc = get_domain(scenario_domain(str(scenario))).read_scenario(Path(scenario))
    horizon = (sc.steps if steps is None else int(steps)) * float(sc.time_step_s)
    if not at_s < horizon:
        raise ExperimentError(
            f"--at {at_s:g}: the swept perturbation starts at or after the horizon of "
            f"{horizon:g} s, so it would never act"
        )


def sweep_specs(
    base: CampaignSpec, name: str, strengths: Sequence[float], at_s: float
) -> list[CampaignSpec]:
    """One campaign per strength: ``base`` with every ``name`` perturbation replaced.

    The scenario's perturbations of that name are dropped, and so are those of ``base``.

    Raises:
        ExperimentError: No strengths, a repeated one, or an invalid perturbation.
    """
    from save_odd.domain.registry import get_domain, scenario_domain
    from save_odd.errors import ScenarioError

    if not strengths:
        raise ExperimentError("a sweep needs at least one strength")
    if len(set(strengths)) != len(strengths):
        raise ExperimentError(f"sweep strengths repeat: {', '.join(f'{s:g}' for s in strengths)}")
    check_sweep_start(base.scenario, at_s, base.steps)
    parse_perturbation = get_domain(scenario_domain(base.scenario)).parse_perturbation
    kept = tuple(p for p in base.perturbations if p.split(":", 1)[0] != name)
    specs = []
    for s in strengths:
        text = f"{name}:{s:g}@{at_s:g}"
        try:
            parse_perturbation(text)
        except ScenarioError as exc:
            raise ExperimentError(f"sweep: {exc}") from None
        specs.append(
            dataclasses.replace(
                base,
                perturbations=(*kept, text),
                drop=(*base.drop, name),
                extra={"sweep": name, "strength": float(s)},
            )
        )
    return specs


def run_sweep(
    base: CampaignSpec,
    out: Path,
    *,
    name: str,
    strengths: Sequence[float],
    at_s: float,
    replicates: int,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run (or resume) the campaign at every strength; write ``sweep.json`` and ``sweep.png``.

    All strengths' replicates go to the executor together; each strength has its own
    resumable run folder (:func:`point_folder`).

    Returns:
        ``{"perturbation", "at_s", "strengths", "replicates", "points": [{"strength", ...
        the RQ2 summary of that strength}]}``.
    """
    from save_odd.io.atomic import atomic_outputs
    from save_odd.report.figures import png_bytes, sweep_figure

    specs = sweep_specs(base, name, strengths, at_s)
    folders = [point_folder(out, name, s) for s in strengths]
    results = run_campaigns(
        list(zip(specs, folders, strict=True)), replicates, executor=executor, progress=progress
    )
    points = []
    agent = campaign_agent(base)
    for s, spec, reps in zip(strengths, specs, results, strict=True):
        summary = summarise_replicates(spec, reps, agent=agent)
        summary.pop("spec")
        points.append({"strength": float(s), **summary})
    data = {
        "perturbation": name,
        "at_s": float(at_s),
        "strengths": [float(s) for s in strengths],
        "replicates": replicates,
        "spec": base.to_dict(),
        "points": points,
    }
    with atomic_outputs() as outputs:
        outputs.file(out / SWEEP_FILE, parents=True).write_text(
            json.dumps(data, indent=2) + "\n", encoding="utf-8"
        )
        outputs.file(out / "sweep.png").write_bytes(png_bytes(sweep_figure(data)))
    return data
