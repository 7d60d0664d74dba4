"""RQ1: does synthesis by sinking recover safety in deployment variants? (paper §4, RQ1)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from save_odd.analysis import synthesise
from save_odd.engine import check, normalise_properties
from save_odd.errors import ExperimentError, LimitError
from save_odd.experiments.executor import Executor, run_tasks
from save_odd.pctl.ast import Property
from save_odd.pctl.parser import parse_bound
from save_odd.scg import AugmentedSCG, load_any

__all__ = [
    "AUTHORS_BOUNDS",
    "AUTHORS_PROPERTIES",
    "Rq1Row",
    "Rq1Table",
    "Variant",
    "authors_properties",
    "make_variant",
    "random_counts_scg",
    "run_rq1",
]

AUTHORS_PROPERTIES = ("P=?[F<50 s=f1]", "P=?[F<50 s=f2]")
AUTHORS_BOUNDS = ("<0.99", "<0.95")
RAISE_FACTOR = 1.5
"""Each round of a variant multiplies the dangerous rows' failure counts by this."""
MAX_ROUNDS = 200

Source = Literal["random", "authors"]


def authors_properties() -> tuple[Property, ...]:
    """The authors' two properties with their bounds (``<0.99`` and ``<0.95``)."""
    return normalise_properties(list(AUTHORS_PROPERTIES), [parse_bound(b) for b in AUTHORS_BOUNDS])


def random_counts_scg(rng: np.random.Generator, n_situations: int = 5) -> AugmentedSCG:
    """A pre-deployment SCG from random counts in [0, 10000), as the authors drew theirs."""
    sits = [f"s{i + 1}" for i in range(n_situations)]
    n = n_situations + 2
    counts = np.zeros((n, n))
    counts[:n_situations] = rng.integers(0, 10_000, (n_situations, n))
    return AugmentedSCG.from_counts(counts, situations=sits, failures=["f1", "f2"], estimator="mle")


@dataclass(frozen=True, eq=False)
class Variant:
    """A deployment variant: some situations made dangerous until each violates a property.

    Attributes:
        model: the deployment SCG.
        dangerous: the situations whose failure mass was raised.
        failures: the failure raised in each dangerous situation.
        rounds: how many raises it took.
    """

    model: AugmentedSCG = field(repr=False)
    dangerous: tuple[str, ...]
    failures: tuple[str, ...]
    rounds: int


def make_variant(
    pre: AugmentedSCG,
    properties: Sequence[Property],
    rng: np.random.Generator,
    *,
    extra_raises: int = 0,
) -> Variant:
    """Make 1 to 5 random situations dangerous: raise their failure mass until each fails.

    Each variant starts afresh from ``pre``'s counts (or, without counts, from its
    probabilities scaled to 10,000 per row) and picks the situations and, for each, one failure
    at random. Every round multiplies that failure's count by :data:`RAISE_FACTOR` in each
    dangerous situation that does not violate a property yet, until all of them do; then
    ``extra_raises`` more rounds raise all of them (more severe variants, closer to the
    authors' published errors, which lie near the largest possible, 1 - 0.95).
    """
    if not pre.failures:
        raise ExperimentError("a variant needs a model with failure states")
    base = pre.counts if pre.counts is not None else pre.dense_matrix() * 10_000.0
    counts = np.array(base, dtype=np.float64)
    k = int(rng.integers(1, min(5, pre.n_situations) + 1))
    rows = np.sort(rng.choice(pre.n_situations, size=k, replace=False))
    chosen = [str(f) for f in rng.choice(pre.failures, size=k)]
    cols = np.array([pre.index(f) for f in chosen])
    counts[rows, cols] = np.maximum(counts[rows, cols], 1.0)

    def estimated() -> AugmentedSCG:
        return AugmentedSCG.from_counts(
            counts,
            situations=pre.situations,
            failures=pre.failures,
            estimator="mle",
            names=pre.names,
            odd=pre.odd,
        )

    pending = np.ones(k, dtype=bool)
    for rounds in range(1, MAX_ROUNDS + 1):
        counts[rows[pending], cols[pending]] *= RAISE_FACTOR
        model = estimated()
        pending = np.asarray(~check(model, properties).violated[rows].any(axis=1), dtype=bool)
        if not pending.any():
            counts[rows, cols] *= RAISE_FACTOR**extra_raises
            dangerous = tuple(pre.situations[i] for i in rows)
            return Variant(estimated(), dangerous, tuple(chosen), rounds + extra_raises)
    raise LimitError(f"dangerous situations still safe after {MAX_ROUNDS} raises")


@dataclass(frozen=True)
class Rq1Row:
    """One variant's outcome, with and without SAVE."""

    id: int
    dangerous: tuple[str, ...]
    violated: tuple[str, ...]
    worst_criticality: float
    success: bool
    avoided: tuple[str, ...]
    vacuous: bool
    baseline_violations: int
    final_violations: int
    pre_deployment: str

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (the ``rows`` of the JSON output)."""
        return {
            "id": self.id,
            "violated": list(self.violated),
            "worst_criticality": self.worst_criticality,
            "success": self.success,
            "avoided": list(self.avoided),
            "vacuous": self.vacuous,
            "dangerous": list(self.dangerous),
            "baseline": {"violations": self.baseline_violations, "success": False},
            "final_violations": self.final_violations,
            "pre_deployment": self.pre_deployment,
        }


@dataclass(frozen=True)
class Rq1Table:
    """All RQ1 rows and how they were made."""

    rows: tuple[Rq1Row, ...]
    seed: int
    max_sinks: int | None
    properties: tuple[str, ...]
    source: str
    extra_raises: int = 0

    def to_dict(self) -> dict[str, Any]:
        """The JSON form ``{"rows": [...], ...}``."""
        ok = sum(r.success and not r.vacuous for r in self.rows)
        return {
            "seed": self.seed,
            "max_sinks": self.max_sinks,
            "source": self.source,
            "extra_raises": self.extra_raises,
            "properties": list(self.properties),
            "summary": {
                "variants": len(self.rows),
                "success": sum(r.success for r in self.rows),
                "success_not_vacuous": ok,
                "vacuous": sum(r.vacuous for r in self.rows),
                "baseline_success": 0,
            },
            "rows": [r.to_dict() for r in self.rows],
        }


def _label(prop: Property) -> str:
    """The target label of a reachability property (the authors write ``[f2, f1]``)."""
    from save_odd.pctl.ast import labels_in

    names = sorted(labels_in(prop.path))
    return names[0] if len(names) == 1 else str(prop)


@dataclass(frozen=True)
class _Rq1Task:
    id: int
    variant: Variant
    properties: tuple[Property, ...]
    max_sinks: int | None
    pre_name: str


def _rq1_row(task: _Rq1Task) -> Rq1Row:
    """Synthesis and the first check of one variant (an executor task)."""
    props, variant = task.properties, task.variant
    result = synthesise(variant.model, props, max_sinks=task.max_sinks)
    first = check(variant.model, props)
    violated_props = np.asarray(first.violated.any(axis=0), dtype=bool)
    order = np.argsort(-first.degrees.max(axis=0), kind="stable")
    return Rq1Row(
        id=task.id,
        dangerous=variant.dangerous,
        violated=tuple(_label(props[j]) for j in order if violated_props[j]),
        worst_criticality=result.worst_criticality,
        success=result.success,
        avoided=result.sinks,
        vacuous=result.vacuous,
        baseline_violations=int(first.violated.sum()),
        final_violations=int(result.final.violated.sum()),
        pre_deployment=task.pre_name,
    )


def run_rq1(
    *,
    variants: int = 20,
    seed: int = 0,
    max_sinks: int | None = 4,
    source: Source = "random",
    paper_dir: Path | None = None,
    pre_models: Sequence[AugmentedSCG] | None = None,
    properties: Sequence[Property] | None = None,
    extra_raises: int = 0,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Rq1Table:
    """Run the RQ1 protocol: a pre-deployment SCG per variant, a dangerous variant, SAVE.

    ``source`` ``random`` draws 5-situation count matrices; ``authors`` uses their
    ``pre-deploy-counts-*.csv`` (variant i uses file i mod 20); ``pre_models`` overrides both
    (e.g. SCGs learned from the simulator). The variants are drawn here, in order; their
    synthesis runs on ``executor`` (default: in process), with the same rows whatever it is.
    ``progress`` is called with ``(variants done, variants)``.
    """
    props = tuple(properties) if properties is not None else authors_properties()
    rng = np.random.default_rng(seed)
    if pre_models is None and source == "authors":
        if paper_dir is None or not paper_dir.is_dir():
            raise ExperimentError(f"the authors' artefacts are not at {paper_dir}")
        pre_models = [load_any(paper_dir / f"pre-deploy-counts-{k}.csv") for k in range(20)]
    tasks = []
    for i in range(variants):  # every random draw here, in order: the rows do not depend on
        if pre_models is not None:  # where they are computed
            pre, pre_name = pre_models[i % len(pre_models)], f"model {i % len(pre_models)}"
        else:
            pre, pre_name = random_counts_scg(rng), "random counts"
        variant = make_variant(pre, props, rng, extra_raises=extra_raises)
        tasks.append(_Rq1Task(i + 1, variant, props, max_sinks, pre_name))
    rows = run_tasks(_rq1_row, tasks, executor=executor, progress=progress)
    return Rq1Table(
        tuple(rows),
        seed,
        max_sinks,
        tuple(str(p) for p in props),
        "models" if pre_models is not None and source != "authors" else source,
        extra_raises,
    )
