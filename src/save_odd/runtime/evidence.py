"""Evidence per controller: each controller's own online counts, forgotten per unit of time.

A controller's online SCG is its design-time counts plus the transitions observed while it was
in force, and nothing else: a switch never carries another controller's counts on. How old
evidence fades is one rule, :func:`row_factor`: per transition (``forgetting``) or per second
of observation time (``half_life_s``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from save_odd.engine.dispatch import load_numba, numba_allowed
from save_odd.engine.kernels import warm
from save_odd.errors import KnowledgeError, OptionError
from save_odd.runtime.config import PRECURSOR, RuntimeConfig
from save_odd.runtime.counts import OnlineCounts, SavedRow
from save_odd.runtime.knowledge import Transition
from save_odd.scg import AugmentedSCG
from save_odd.scg.estimators import PriorSupport
from save_odd.scg.model import Counts
from save_odd.scg.storage import RANK_ONE_STATES, Layout

__all__ = [
    "Evidence",
    "EvidenceUndo",
    "OnlineModel",
    "SavedCount",
    "online_layout",
    "row_factor",
    "runtime_estimator",
]

OBSERVE_AT_MOST = 32
"""Pending transitions applied by :meth:`AugmentedSCG.observe_many`; more rebuild the model.

Measured (benchmarks/service.py's 200-situation model, dense): ``observe_many`` of 64
transitions costs about a rebuild from the counts, 4 about a fifth of one.
"""


def online_layout(n_states: int, rank_one: bool = True) -> Layout | None:
    """How the loop stores the models it checks again and again: None for the layout rule.

    Sparse plus rank one (the symmetric Bayes estimate's form, ``rank_one``) from
    :data:`~save_odd.scg.storage.RANK_ONE_STATES` states where numba is installed and not
    turned off (``SAVE_ODD_KERNEL=scipy``), which this loads, with the compiled kernels
    (:func:`~save_odd.engine.kernels.warm`): the engine then runs each check as one compiled
    call (:data:`~save_odd.engine.dispatch.ONE_CALL_STEP_WORK`), cheaper than the dense
    products the rule would store them for. Values agree with the dense model's to rounding.
    Other estimates (no rank-one part) keep the rule's storage, and its bits.
    """
    if not (rank_one and n_states >= RANK_ONE_STATES and numba_allowed()):
        return None
    if load_numba() is None or not warm():
        return None
    return "sparse"


def runtime_estimator(
    model: AugmentedSCG, config: RuntimeConfig
) -> Callable[[Counts], AugmentedSCG]:
    """How the loop estimates an SCG from counts: the design-time model's own estimator.

    With ``config.estimator`` None (the default) the estimator, ``alpha``, unseen policy and
    prior support are the design-time model's, so the counts it was certified with give the
    certified model back at t = 0 (no adaptation before any data), stored as
    :func:`online_layout` says. ``config.precursor`` adds the :data:`PRECURSOR` label.

    Raises:
        OptionError: A precursor is neither a situation nor a label of the model.
    """
    est = model.estimator
    support: PriorSupport
    if config.estimator is not None and config.alpha is not None:
        name, alpha = config.estimator, config.alpha
        unseen = est.unseen if est is not None else "self-loop"
        support = "all"
    elif est is not None:
        name, alpha, unseen, support = est.name, est.alpha, est.unseen, est.support
    else:
        name, alpha, unseen, support = "bayes", 1.0, "self-loop", "all"
    labels: dict[str, frozenset[str]] = dict(model.extra_labels)
    if config.precursor:
        members: set[str] = set()
        for item in config.precursor:
            if item in model.situations:
                members.add(item)
                continue
            try:
                mask = model.label(item)
            except Exception:
                raise OptionError(
                    f"precursor {item!r} is neither a situation nor a label of the model"
                ) from None
            members.update(s for s, m in zip(model.states, mask, strict=True) if m)
        labels[PRECURSOR] = frozenset(members)

    layout = online_layout(
        model.n_states, rank_one=name == "bayes" and support == "all" and alpha > 0
    )

    def build(counts: Counts) -> AugmentedSCG:
        return AugmentedSCG.from_counts(
            counts,
            situations=model.situations,
            failures=model.failures,
            estimator=name,
            alpha=alpha,
            unseen=unseen,
            names=model.names,
            labels=labels,
            odd=model.odd,
            prior_support=support,
            layout=layout,
        )

    return build


def row_factor(
    forgetting: float, half_life_s: float | None, t: float, last_t: float | None
) -> float:
    """What a row's earlier counts are multiplied by when a transition out of it counts at ``t``.

    Per transition: ``forgetting``. Per unit of time: ``0.5 ** ((t - last_t) / half_life_s)``
    with ``last_t`` the time the row was last counted (None: never, factor 1), so the weight
    left of evidence counted at ``t0`` is ``0.5 ** ((t - t0) / half_life_s)`` whatever the
    number of transitions in between.

    >>> row_factor(0.9, None, 5.0, 1.0)
    0.9
    >>> row_factor(0.9, 10.0, 20.0, 10.0)
    0.5
    """
    if half_life_s is None:
        return forgetting
    if last_t is None or t <= last_t:
        return 1.0
    return max(math.exp2(-(t - last_t) / half_life_s), 1e-300)  # never 0: observe needs > 0


@dataclass(frozen=True)
class SavedCount:
    """What :meth:`OnlineModel.undo` needs to take one counted transition back."""

    row: SavedRow
    last_t: float | None


class OnlineModel:
    """One controller's online model: counts updated in place, the SCG built when needed.

    Between checks nothing reads the SCG, so a transition costs two row operations; when the
    SCG is asked for, the pending transitions are applied with
    :meth:`AugmentedSCG.observe_many` (a few) or the model is estimated again from the counts
    (many). Both give the same bits: the estimators compute a row the same way whether one
    row or all are estimated, which is what a restart relies on too (the counts from the
    knowledge base, then ``from_counts``). The loop keeps one per controller (its evidence)
    and one of every transition counted (the fleet's, per-transition forgetting).
    """

    def __init__(
        self,
        scg: AugmentedSCG,
        counts: Counts,
        forgetting: float,
        half_life_s: float | None,
        build: Callable[[Counts], AugmentedSCG],
    ) -> None:
        self.counts = OnlineCounts(counts)
        self.forgetting = forgetting
        self.half_life_s = half_life_s
        self.transitions = 0
        self._scg: AugmentedSCG | None = scg
        self._build = build
        self._pending: list[tuple[str, str, float]] = []
        self._index = {s: i for i, s in enumerate(scg.states)}
        self._row_t: dict[int, float] = {}

    def build(self, counts: Counts) -> AugmentedSCG:
        """The SCG of ``counts``."""
        return self._build(counts)

    def state(self) -> dict[str, Any]:
        """What :meth:`restore` needs besides the counts, as plain JSON data."""
        return {
            "transitions": self.transitions,
            "row_t": [[i, t] for i, t in sorted(self._row_t.items())],
        }

    def restore(self, counts: Counts, state: Mapping[str, Any]) -> None:
        """Hold ``counts`` and the :meth:`state` of another model (a restart's resume point).

        The SCG is estimated again from the counts when next asked for (the same bits as the
        transitions counted one by one).

        Raises:
            KnowledgeError, KeyError, TypeError, ValueError: ``state`` is not such a description.
        """
        row_t = {int(i): float(t) for i, t in state["row_t"]}
        transitions = int(state["transitions"])
        if transitions < 0 or not all(math.isfinite(t) for t in row_t.values()):
            raise KnowledgeError("negative transitions or a non-finite clock")
        if not all(0 <= i < len(self._index) for i in row_t):
            raise KnowledgeError("a clock of a row the model does not have")
        self.counts = OnlineCounts(counts)
        self.transitions, self._row_t = transitions, row_t
        self._pending.clear()
        self._scg = None

    @property
    def scg(self) -> AugmentedSCG:
        """The SCG of the counts now."""
        scg = self._scg
        if scg is None or len(self._pending) > OBSERVE_AT_MOST:
            scg = self._build(self.counts.matrix())
        elif self._pending:
            scg = scg.observe_many(self._pending)
        self._pending.clear()
        self._scg = scg
        return scg

    def count(self, transitions: Iterable[Transition]) -> list[SavedCount]:
        """Count ``transitions`` in place; return what :meth:`undo` needs to take them back."""
        saved = []
        for x in transitions:
            i, j = self._index[x.src], self._index[x.dst]
            last = self._row_t.get(i)
            factor = row_factor(self.forgetting, self.half_life_s, x.t, last)
            saved.append(SavedCount(self.counts.count(i, j, factor), last))
            self._row_t[i] = x.t if last is None else max(last, x.t)
            self._pending.append((x.src, x.dst, factor))
            self.transitions += 1
        return saved

    def undo(self, saved: Sequence[SavedCount]) -> None:
        """Take back the transitions of one :meth:`count`."""
        if not saved:
            return
        for s in reversed(saved):
            self.counts.restore(s.row)
            i = s.row[0]
            if s.last_t is None:
                self._row_t.pop(i, None)
            else:
                self._row_t[i] = s.last_t
            self.transitions -= 1
        self._pending.clear()
        self._scg = None  # rebuilt from the counts on next use


EvidenceUndo = list[tuple[str, list[SavedCount]]]
"""What :meth:`Evidence.undo` takes back: the controller and its saved rows, in order."""


class Evidence:
    """The online model of every controller, each from its own design-time counts.

    Args:
        bases: Each controller's design-time SCG, by name (the key ``""`` when the loop has
            no candidates: the one model).
        forgetting: Per-transition forgetting (used when ``half_life_s`` is None).
        half_life_s: Half-life of evidence in seconds of observation time (None: per
            transition).
        build: Estimates an SCG from counts, as the loop does (the same estimator for all).
        no_counts: Zero counts of the right storage, for a base built from probabilities.
    """

    def __init__(
        self,
        bases: Mapping[str, AugmentedSCG],
        forgetting: float,
        half_life_s: float | None,
        build: Callable[[Counts], AugmentedSCG],
        no_counts: Callable[[AugmentedSCG], Counts],
    ) -> None:
        self.bases = dict(bases)
        self.forgetting = forgetting
        self.half_life_s = half_life_s
        self._build = build
        self._no_counts = no_counts
        self._models: dict[str, OnlineModel] = {}

    def model(self, key: str) -> OnlineModel:
        """The online model of controller ``key`` (made from its design-time counts at first)."""
        found = self._models.get(key)
        if found is None:
            base = self.bases[key]
            counts = base.counts if base.counts is not None else self._no_counts(base)
            start = self._build(counts) if base.counts is not None else base
            found = OnlineModel(start, counts, self.forgetting, self.half_life_s, self._build)
            self._models[key] = found
        return found

    def started(self) -> tuple[str, ...]:
        """The controllers whose online model has been made (in the order they were)."""
        return tuple(self._models)

    def reset(self) -> None:
        """Forget every online model: each starts again from its design-time counts."""
        self._models.clear()

    def scg(self, key: str) -> AugmentedSCG:
        """Controller ``key``'s online SCG: its design-time model until it has been in force."""
        return self.model(key).scg

    def observed(self, key: str) -> int:
        """Transitions counted for controller ``key`` online."""
        found = self._models.get(key)
        return 0 if found is None else found.transitions

    def count(self, key: str, transitions: Sequence[Transition]) -> EvidenceUndo:
        """Count ``transitions`` into controller ``key``'s evidence."""
        if not transitions:
            return []
        return [(key, self.model(key).count(transitions))]

    def undo(self, saved: EvidenceUndo) -> None:
        """Take back what :meth:`count` counted."""
        for key, rows in reversed(saved):
            self._models[key].undo(rows)
