"""Pre-deployment design study on any domain: sample designs, simulate, learn, check, report."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypedDict

import numpy as np

from save_odd.domain.defaults import (
    REPORT_FILE,
    design_scg_file,
    design_seed,
    resolve_properties,
)
from save_odd.domain.protocol import Design, Domain, DomainScenario, Perturbation
from save_odd.io.atomic import make_folder

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "DesignOutcome",
    "DesignReport",
    "DesignTask",
    "TaskRunner",
    "design_steps",
    "design_time_choice",
    "evaluate_design",
    "evaluate_task",
    "finish_report",
    "format_param",
    "output_folder",
    "run_designs",
    "write_report",
]


@dataclass(frozen=True)
class DesignOutcome:
    """What the study found for one controller design.

    Attributes:
        index: Position of the design in the study (0-based).
        label: The design's :attr:`~save_odd.domain.protocol.Design.label` (``controller``
            in ``report.json``; the domain's ``parse_design`` reads it back).
        params: The design's named parameters (keys of ``report.json``, table columns).
        safe: No situation violates any property.
        ranking: Critical situation ids by decreasing criticality (the engine's ranking).
        by_risk: All situations by decreasing summed property value (even when all are safe).
        values: Property values per situation: ``{situation id: [value per property]}``.
        violated: Situations violating some property.
        failures: Failure rows seen in the traces, per failure name.
        episodes: Trace episodes (a failure starts a new one).
        rows: Trace rows.
        out_of_odd_rows: Rows outside the ODD.
        scg_file: The learned augmented SCG (JSON), relative to the report's folder.
        efficiency: Progress to goal per episode-hour in the scenario's own world (the
            domain's unit, metres at sea; None when its simulator reports no progress).
        stress_worlds: The held-out stress worlds whose traces were learnt beside the
            scenario's (perturbation texts per world).
    """

    index: int
    label: str
    params: dict[str, float | bool]
    safe: bool
    ranking: tuple[str, ...]
    by_risk: tuple[str, ...]
    values: dict[str, list[float]]
    violated: tuple[str, ...]
    failures: dict[str, int]
    episodes: int
    rows: int
    out_of_odd_rows: int
    scg_file: str
    efficiency: float | None = None
    stress_worlds: tuple[tuple[str, ...], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data (the parameters next to ``controller``)."""
        return {
            "index": self.index,
            "controller": self.label,
            **self.params,
            "safe": self.safe,
            "ranking": list(self.ranking),
            "by_risk": list(self.by_risk),
            "violated": list(self.violated),
            "values": self.values,
            "failures": self.failures,
            "episodes": self.episodes,
            "rows": self.rows,
            "out_of_odd_rows": self.out_of_odd_rows,
            "scg": self.scg_file,
            "efficiency": None if self.efficiency is None else round(self.efficiency, 3),
            "stress_worlds": [list(w) for w in self.stress_worlds],
        }


@dataclass(frozen=True)
class DesignReport:
    """The whole pre-deployment study."""

    scenario: str
    seed: int
    episodes_per_design: int
    properties: tuple[str, ...]
    situations: dict[str, str]
    outcomes: tuple[DesignOutcome, ...] = field(default=())

    @property
    def safe_designs(self) -> tuple[int, ...]:
        """Indices of the safe designs."""
        return tuple(o.index for o in self.outcomes if o.safe)

    @property
    def design_time(self) -> int | None:
        """The design-time controller: :func:`design_time_choice` of the outcomes."""
        return design_time_choice(self.outcomes)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data."""
        return {
            "scenario": self.scenario,
            "seed": self.seed,
            "episodes_per_design": self.episodes_per_design,
            "properties": list(self.properties),
            "situations": self.situations,
            "safe_designs": list(self.safe_designs),
            "design_time": self.design_time,
            "designs": [o.to_dict() for o in self.outcomes],
        }


def design_time_choice(outcomes: Sequence[DesignOutcome]) -> int | None:
    """The index of the design-time controller: the most efficient safe design.

    Efficiency is progress to goal per episode-hour in the scenario's own world; ties (and a
    domain without progress) fall to the lower index. When no design is safe, the one that
    violates the requirements in the fewest situations (then the most efficient, then the
    lower index): what an engineer would field when nothing passes, rather than whichever
    design happens to be first. None only without outcomes.

    Examples:
        >>> def o(i, safe, eff, violated=()):
        ...     return DesignOutcome(i, "", {}, safe, (), (), {}, violated, {}, 1, 1, 0, "", eff)
        >>> design_time_choice([o(0, True, 5.0), o(1, False, 9.0, ("a",)), o(2, True, 7.0)])
        2
        >>> design_time_choice([o(0, False, 9.0, ("a", "b")), o(1, False, 1.0, ("a",))])
        1
        >>> design_time_choice([]) is None
        True
    """
    safe = [o for o in outcomes if o.safe]
    if safe:
        return min(safe, key=lambda o: (-(o.efficiency or 0.0), o.index)).index
    if not outcomes:
        return None
    return min(outcomes, key=lambda o: (len(o.violated), -(o.efficiency or 0.0), o.index)).index


def evaluate_design(
    domain: Domain,
    scenario: DomainScenario,
    design: Design,
    *,
    index: int = 0,
    episodes: int,
    seed: int,
    out_dir: Path,
    properties: Sequence[str],
    perturbations: Sequence[Perturbation] | None = None,
    progress: Callable[[int], None] | None = None,
    stress: Sequence[Sequence[str]] = (),
) -> DesignOutcome:
    """Simulate one design, learn its augmented SCG, save it, check the properties: its outcome.

    With ``stress`` worlds the design is also simulated, ``episodes`` more each, in every one
    (the domain's perturbation texts, from t = 0), and the SCG is learnt from all traces, so
    situations the scenario's own world rarely visits (dense, fast traffic) have data; the
    efficiency is the scenario's own world's.

    Args:
        domain: The domain the scenario belongs to.
        scenario: The scenario.
        design: The controller design.
        index: The design's number in the study (names the SCG file).
        episodes: Simulated episodes.
        seed: Simulation seed.
        out_dir: Folder for the SCG file ``design_NN.scg.json``.
        properties: PCTL properties to check for every situation.
        perturbations: Perturbations (None: the scenario's own).
        progress: Called with the number of episode-steps simulated so far.
        stress: Held-out stress worlds (perturbation texts per world).
    """
    from save_odd.domain.traces import HOURS_ATTR, PROGRESS_ATTR
    from save_odd.odd import ODD
    from save_odd.scg import AugmentedSCG

    odd = ODD.from_yaml(scenario.odd_path())
    traces = domain.simulate_traces(
        scenario,
        design,
        episodes=episodes,
        seed=seed,
        perturbations=perturbations,
        progress=progress,
    )
    hours = float(traces.attrs.get(HOURS_ATTR, 0.0))
    done = traces.attrs.get(PROGRESS_ATTR)
    efficiency = float(done) / hours if done is not None and hours > 0 else None
    worlds = tuple(tuple(str(t) for t in world) for world in stress)
    traces = _with_stress(
        domain, scenario, design, traces, worlds, episodes=episodes, seed=seed, progress=progress
    )
    scg = AugmentedSCG.from_traces(odd, traces)
    name = design_scg_file(index)
    scg.save(out_dir / name)
    fail = traces["failure"].value_counts()
    return DesignOutcome(
        index=index,
        label=design.label,
        params=dict(design.params()),
        **_verdict(scg, properties),
        failures={str(f): int(fail.get(f, 0)) for f in odd.failures},
        episodes=int(traces["episode"].nunique()),
        rows=len(traces),
        out_of_odd_rows=int(scg.out_of_odd_rows),
        scg_file=name,
        efficiency=efficiency,
        stress_worlds=worlds,
    )


class _Verdict(TypedDict):
    """The :class:`DesignOutcome` fields a check of the design's SCG decides."""

    safe: bool
    ranking: tuple[str, ...]
    by_risk: tuple[str, ...]
    values: dict[str, list[float]]
    violated: tuple[str, ...]


def _verdict(scg: Any, properties: Sequence[str]) -> _Verdict:
    """The check of ``scg``'s situations as :class:`DesignOutcome` fields.

    ``safe``, the engine's ``ranking``, ``by_risk`` (decreasing summed value), the rounded
    ``values`` and the ``violated`` situations.
    """
    from save_odd.engine import check

    result = check(scg, list(properties))
    values = np.asarray(result.values, dtype=np.float64)
    sids = list(result.situations)
    risk_order = np.lexsort((np.arange(len(sids)), -values.sum(axis=1)))
    violated = np.asarray(result.violated, dtype=bool)
    return _Verdict(
        safe=not bool(violated.any()),
        ranking=tuple(result.ranking()),
        by_risk=tuple(sids[i] for i in risk_order),
        values={sid: [round(float(v), 6) for v in values[k]] for k, sid in enumerate(sids)},
        violated=tuple(sids[k] for k in np.flatnonzero(violated.any(axis=1))),
    )


def _with_stress(
    domain: Domain,
    scenario: DomainScenario,
    design: Design,
    traces: pd.DataFrame,
    worlds: tuple[tuple[str, ...], ...],
    *,
    episodes: int,
    seed: int,
    progress: Callable[[int], None] | None = None,
) -> pd.DataFrame:
    """``traces`` and ``episodes`` more of ``design`` in each stress world (numbered on).

    ``progress`` goes on counting from the scenario world's ``episodes x steps``: a design's
    whole study is ``(1 + len(worlds))`` times that.
    """
    import pandas as pd

    from save_odd.domain.defaults import stream_seed

    parts = [traces]
    for k, world in enumerate(worlds, start=1):
        part = domain.simulate_traces(
            scenario,
            design,
            episodes=episodes,
            seed=stream_seed(seed, k),
            perturbations=[domain.parse_perturbation(t) for t in world],
            progress=_counted_on(progress, k * episodes * scenario.steps),
        )
        part["episode"] += int(parts[-1]["episode"].max()) + 1
        parts.append(part)
    return pd.concat(parts, ignore_index=True) if len(parts) > 1 else traces


def design_steps(
    scenario: DomainScenario, episodes: int, stress: Sequence[Sequence[str]] = ()
) -> int:
    """Episode-steps one design's study simulates (what its ``progress`` counts up to).

    ``episodes`` in the scenario's world, and as many in each ``stress`` world.
    """
    return episodes * scenario.steps * (1 + len(stress))


def _counted_on(
    progress: Callable[[int], None] | None, offset: int
) -> Callable[[int], None] | None:
    """``progress`` called with ``offset`` more than it is told (None stays None)."""
    if progress is None:
        return None
    told = progress
    return lambda done: told(offset + done)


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
    stress: tuple[tuple[str, ...], ...] = ()


def evaluate_task(
    task: DesignTask,
    *,
    domain: Domain | None = None,
    progress: Callable[[int], None] | None = None,
) -> DesignOutcome:
    """:func:`evaluate_design` of one task (the domain from the registry unless given)."""
    from save_odd.domain.registry import get_domain

    return evaluate_design(
        domain if domain is not None else get_domain(task.domain),
        task.scenario,
        task.design,
        index=task.index,
        episodes=task.episodes,
        seed=task.seed,
        out_dir=Path(task.out_dir),
        properties=task.properties,
        progress=progress,
        stress=task.stress,
    )


TaskRunner = Callable[
    [Callable[[DesignTask], DesignOutcome], Sequence[DesignTask]], Sequence[DesignOutcome]
]
"""Runs a function on every task and returns the results in task order (an executor's map)."""


def run_designs(
    domain: Domain,
    scenario: DomainScenario,
    *,
    n_designs: int,
    seed: int,
    episodes: int,
    out_dir: str | Path,
    properties: Sequence[str] | None = None,
    designs: Sequence[Design] | None = None,
    progress: Callable[[int, int], None] | None = None,
    run_tasks: TaskRunner | None = None,
    stress: Sequence[Sequence[str]] = (),
) -> DesignReport:
    """Sample designs from the domain's design space and evaluate each; write the report.

    The one design loop: in this process (``progress`` per episode-step), or every design a
    :class:`DesignTask` handed to ``run_tasks`` (an executor: the workers find the domain by
    name in the registry and write the SCG files, so they must see ``out_dir``); the same
    designs, seeds and report either way.

    Args:
        domain: The domain the scenario belongs to.
        scenario: The scenario.
        n_designs: Designs to sample (ignored when ``designs`` is given).
        seed: Seeds the design sampling and, offset by the design index, each simulation
            (:func:`~save_odd.domain.defaults.design_seed`).
        episodes: Simulated episodes per design.
        out_dir: Folder for the SCGs and the report (created).
        properties: PCTL properties checked (None: the scenario's, else the domain's:
            :func:`~save_odd.domain.defaults.resolve_properties`).
        designs: Explicit designs instead of sampled ones.
        progress: Called with ``(design index, episode-steps simulated in it)`` (in process).
        run_tasks: Where the designs run (None: here, one after the other).
        stress: Held-out stress worlds every design is also simulated in
            (:func:`evaluate_design`).

    Returns:
        The report (also written as ``report.json`` and ``report.md`` in ``out_dir``).
    """
    out = output_folder(out_dir)
    props = resolve_properties(domain, scenario, properties)
    chosen = (
        list(designs)
        if designs is not None
        else domain.sample_designs(n_designs, np.random.default_rng(seed))
    )
    worlds = tuple(tuple(str(t) for t in world) for world in stress)
    tasks = [
        DesignTask(
            domain.name, scenario, d, i, episodes, design_seed(seed, i), str(out), props, worlds
        )
        for i, d in enumerate(chosen)
    ]
    if run_tasks is not None:
        outcomes = list(run_tasks(evaluate_task, tasks))
    else:
        outcomes = []
        for task in tasks:

            def tick(done: int, i: int = task.index) -> None:
                if progress is not None:
                    progress(i, done)

            outcomes.append(evaluate_task(task, domain=domain, progress=tick))
    return finish_report(scenario, seed, episodes, props, outcomes, out)


def output_folder(out_dir: str | Path) -> Path:
    """The study's output folder, created (one line naming it when that fails)."""
    return make_folder(out_dir, what="output folder")


def finish_report(
    scenario: DomainScenario,
    seed: int,
    episodes: int,
    properties: Sequence[str],
    outcomes: Sequence[DesignOutcome],
    out: Path,
) -> DesignReport:
    """The study's report from its outcomes, written into ``out`` (see :func:`write_report`)."""
    from save_odd.odd import ODD

    odd = ODD.from_yaml(scenario.odd_path())
    report = DesignReport(
        scenario=scenario.name,
        seed=seed,
        episodes_per_design=episodes,
        properties=tuple(properties),
        situations={s.id: s.name for s in odd.situations},
        outcomes=tuple(outcomes),
    )
    write_report(report, out)
    return report


def format_param(value: float | bool) -> str:
    """A parameter in the report's table: ``yes``/``no`` for a flag, two decimals otherwise."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    return f"{value:.2f}"


def write_report(report: DesignReport, out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``report.json`` and a readable ``report.md`` into ``out_dir``.

    The table has one column per design parameter and one per failure seen.

    Returns:
        The two paths.
    """
    out = Path(out_dir)
    js = out / REPORT_FILE
    js.write_text(json.dumps(report.to_dict(), indent=2) + "\n", encoding="utf-8")
    params = list(dict.fromkeys(k for o in report.outcomes for k in o.params))
    failures = list(dict.fromkeys(k for o in report.outcomes for k in o.failures))
    header = ["#", *params]
    header += ["safe", *failures, "most critical situations"]
    lines = [
        f"# Pre-deployment design report: {report.scenario}",
        "",
        f"Seed {report.seed}, {report.episodes_per_design} simulated episodes per design.",
        "Properties: " + "; ".join(f"`{p}`" for p in report.properties),
        "",
        f"Safe designs: {', '.join(map(str, report.safe_designs)) or 'none'}",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "|".join("-" * (len(h) + 2) for h in header) + "|",
    ]
    for o in report.outcomes:
        top = list(o.ranking[:3]) or list(o.by_risk[:3])
        shown = ", ".join(f"{s} ({report.situations.get(s, s)})" for s in top)
        cells = [
            str(o.index),
            *(format_param(o.params[p]) if p in o.params else "" for p in params),
        ]
        cells += ["yes" if o.safe else "**no**", *(str(o.failures.get(f, 0)) for f in failures)]
        lines.append("| " + " | ".join([*cells, shown]) + " |")
    md = out / "report.md"
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return js, md
