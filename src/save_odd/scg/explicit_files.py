"""What the explicit model files (UMB, DRN) share: a model's CSR and labels out, an SCG in.

Out: the states in the SCG's order (situations, then failures), every situation an initial
state, each label of the model (failures, ``failure``, ``situation``, ``sink``, ``out_of_odd``,
the ODD's ``attr=value``, extra labels) as a set of states. In: a DTMC's CSR rows and named
state sets become an augmented SCG; the labels named as failures become absorbing failure
states (a label of several states is one failure: every transition into any of them goes to
it), the other states the situations, in the file's order.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from save_odd.errors import LimitError, SaveOddError, ScgFormatError
from save_odd.io.memory import require_memory
from save_odd.lazy import scipy_sparse as sp
from save_odd.scg.labels import LabelMasks, identifiers_of, label_identifiers
from save_odd.scg.lowrank import SparsePlusRankOne
from save_odd.scg.model import AugmentedSCG

__all__ = [
    "ID_LABELS",
    "MAX_FILE_STATES",
    "MAX_FILE_TRANSITIONS",
    "ExplicitModel",
    "default_failures",
    "explicit_model",
    "scg_from_explicit",
]

MAX_FILE_TRANSITIONS = 50_000_000
"""The most transitions an exported or imported model file may have (about 1.2 GB of CSR)."""
ID_LABELS = 4096
"""Up to this many situations, each situation's id is also a label of its state in the files.

Storm holds a label as a bit vector over all states, so an id label per situation costs
situations-squared bits (10^5 situations: 1.25 GB, and minutes to build); beyond this a
situation ``s<k>`` is the state ``k - 1`` (UMB also names it by the state valuation
``situation = k``).
"""
MAX_FILE_STATES = 20_000_000
"""The most states an imported model file may declare."""
_ID = re.compile(r"^s[0-9]+$")


@dataclass(frozen=True)
class ExplicitModel:
    """A DTMC as the explicit formats hold it: CSR rows and named sets of states.

    Attributes:
        indptr: (states + 1,) row starts.
        indices: (transitions,) target states.
        data: (transitions,) probabilities.
        labels: label -> sorted state indices (situation ids not among them), each label
            named by its identifier (:func:`~save_odd.scg.labels.label_identifiers`: the
            property languages of PRISM and Storm take no ``=``, so ``ttc=short`` is
            ``ttc_short``).
        ids: each state's name as an identifier (situation ids, then failure names).
        n_situations: how many of the states are situations (the initial states).
    """

    indptr: npt.NDArray[np.int64]
    indices: npt.NDArray[np.int64]
    data: npt.NDArray[np.float64]
    labels: Mapping[str, npt.NDArray[np.int64]]
    ids: Sequence[str]
    n_situations: int

    @property
    def n_states(self) -> int:
        """Number of states."""
        return int(self.indptr.size - 1)


def explicit_model(scg: AugmentedSCG, what: str) -> ExplicitModel:
    """The model's CSR rows (zeros dropped, columns sorted) and its labels.

    Raises:
        LimitError: More transitions than :data:`MAX_FILE_TRANSITIONS`, or than fit in memory.
    """
    matrix = scg.matrix
    count = (
        int(np.count_nonzero(matrix))
        if isinstance(matrix, np.ndarray)
        else int(matrix.count_nonzero())
    )
    if count > MAX_FILE_TRANSITIONS:
        raise LimitError(
            f"{what}: this {scg.n_states}-state model has {count:,} transitions, more than "
            f"the {MAX_FILE_TRANSITIONS:,} a model file may have"
        )
    require_memory(f"{what} of {count:,} transitions", count * 24.0)
    csr = matrix.tocsr() if isinstance(matrix, SparsePlusRankOne) else sp.csr_array(matrix)
    csr = sp.csr_array(csr, dtype=np.float64)
    csr.eliminate_zeros()
    csr.sort_indices()
    labels_map = scg.labels
    named = (
        labels_map.named
        if isinstance(labels_map, LabelMasks)
        else tuple(k for k in labels_map if k not in set(scg.situations))
    )
    situation_ids = identifiers_of(scg.situations)
    names = [*dict.fromkeys([*scg.failures, *named])]  # failures are labels too: once each
    idents = label_identifiers(names, taken=set(situation_ids))
    labels = {
        idents[name]: np.flatnonzero(np.asarray(scg.label(name), dtype=bool)).astype(np.int64)
        for name in named
    }
    return ExplicitModel(
        indptr=np.asarray(csr.indptr, dtype=np.int64),
        indices=np.asarray(csr.indices, dtype=np.int64),
        data=np.asarray(csr.data, dtype=np.float64),
        labels=labels,
        ids=[*situation_ids, *(idents[f] for f in scg.failures)],
        n_situations=scg.n_situations,
    )


def _builtin(name: str) -> bool:
    return name in ("failure", "situation", "sink", "init", "deadlock") or bool(_ID.match(name))


def default_failures(source: str, labels: Mapping[str, npt.NDArray[np.int64]]) -> list[str]:
    """The failure labels of a file SAVE wrote: those inside its ``failure`` label."""
    inside = labels.get("failure")
    if inside is None:
        raise ScgFormatError(
            f"{source}: no label says which states are failures; name them with --failure "
            f"(labels: {', '.join(sorted(labels)[:12]) or 'none'})"
        )
    members = set(inside.tolist())
    return [
        name
        for name, states in labels.items()
        if not _builtin(name) and states.size and set(states.tolist()) <= members
    ]


def _checked_rows(
    source: str,
    indptr: npt.NDArray[np.int64],
    indices: npt.NDArray[np.int64],
    data: npt.NDArray[np.float64],
    labels: Mapping[str, npt.NDArray[np.int64]],
) -> int:
    """The number of states of well-formed CSR rows and labels (else one line naming what)."""
    n = int(indptr.size - 1)
    if n < 1:
        raise ScgFormatError(f"{source}: the model has no state")
    if indptr[0] != 0 or np.any(np.diff(indptr) < 0) or indptr[-1] != indices.size:
        raise ScgFormatError(
            f"{source}: the row offsets are not increasing from 0 to {indices.size}"
        )
    if indices.size != data.size:
        raise ScgFormatError(f"{source}: {indices.size} targets but {data.size} probabilities")
    if indices.size and (indices.min() < 0 or indices.max() >= n):
        raise ScgFormatError(f"{source}: a transition leads to a state outside 0..{n - 1}")
    if not np.all(np.isfinite(data)) or np.any(data < 0) or np.any(data > 1 + 1e-12):
        raise ScgFormatError(f"{source}: a probability is not a number in [0, 1]")
    for name, states in labels.items():
        if states.size and (states.min() < 0 or states.max() >= n):
            raise ScgFormatError(f"{source}: label {name!r} names a state outside 0..{n - 1}")
    return n


def _failure_owner(
    source: str, n: int, names: Sequence[str], labels: Mapping[str, npt.NDArray[np.int64]]
) -> npt.NDArray[np.int64]:
    """Per state: the index in ``names`` of the failure it is, or -1 (a situation)."""
    if not names:
        raise ScgFormatError(f"{source}: no failure label (name them with --failure)")
    owner = np.full(n, -1, dtype=np.int64)
    for j, name in enumerate(names):
        if name not in labels:
            raise ScgFormatError(
                f"{source}: no label {name!r} to make a failure (labels: "
                f"{', '.join(sorted(labels)[:12]) or 'none'})"
            )
        states = labels[name]
        if states.size == 0:
            raise ScgFormatError(f"{source}: failure label {name!r} marks no state")
        taken = owner[states]
        if np.any(taken >= 0):
            other = names[int(taken[taken >= 0][0])]
            raise ScgFormatError(f"{source}: a state is labelled both {other!r} and {name!r}")
        owner[states] = j
    return owner


def scg_from_explicit(
    source: str,
    indptr: npt.NDArray[np.int64],
    indices: npt.NDArray[np.int64],
    data: npt.NDArray[np.float64],
    labels: Mapping[str, npt.NDArray[np.int64]],
    failures: Sequence[str] | None,
    state_ids: Sequence[str | None] | None = None,
) -> AugmentedSCG:
    """An augmented SCG from a DTMC's rows and labels.

    Args:
        source: The file, as named in messages.
        indptr: (states + 1,) row starts of the CSR rows (checked here).
        indices: The target state of each transition.
        data: The probability of each transition.
        labels: Label name -> state indices.
        failures: The labels that are failures (None: those inside a ``failure`` label).
        state_ids: A situation id per state where the file gives one (``s3``), else None.

    Raises:
        ScgFormatError: One line naming the file and what is wrong.
    """
    n = _checked_rows(source, indptr, indices, data, labels)
    names = list(failures) if failures is not None else default_failures(source, labels)
    owner = _failure_owner(source, n, names, labels)
    situation = np.flatnonzero(owner < 0)
    if situation.size == 0:
        raise ScgFormatError(f"{source}: every state is a failure; no situation is left")
    k = int(situation.size)
    new_index = np.empty(n, dtype=np.int64)
    new_index[situation] = np.arange(k)
    failing = owner >= 0
    new_index[failing] = k + owner[failing]
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    keep = ~failing[rows]
    size = k + len(names)
    loops = np.arange(k, size, dtype=np.int64)
    matrix = sp.csr_array(
        (
            np.concatenate([data[keep], np.ones(loops.size)]),
            (
                np.concatenate([new_index[rows[keep]], loops]),
                np.concatenate([new_index[indices[keep]], loops]),
            ),
        ),
        shape=(size, size),
    )
    matrix.sum_duplicates()
    ids = [f"s{i + 1}" for i in range(k)]
    if state_ids is not None:
        given = [state_ids[int(s)] for s in situation]
        if all(g is not None for g in given) and len(set(given)) == k:
            ids = [str(g) for g in given]
    position = dict(zip(situation.tolist(), ids, strict=True))
    extra: dict[str, list[str]] = {}
    state_names = set(ids) | set(names)
    for name, states in labels.items():
        if _builtin(name) or name in names or name in state_names:
            continue
        extra[name] = [position[s] for s in states.tolist() if s in position]
    try:
        return AugmentedSCG.from_matrix(
            matrix, states=[*ids, *names], failures=names, labels=extra or None
        )
    except SaveOddError as exc:  # a row that is not stochastic, a name that clashes
        raise ScgFormatError(f"{source}: {exc}") from None
