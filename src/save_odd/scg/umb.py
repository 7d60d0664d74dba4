"""The unified Markov binary format (UMB): an augmented SCG out, every situation initial; a DTMC in.

A UMB file is a tar archive of an ``index.json`` and little-endian binary arrays: the CSR of
choices and branches (``state-to-choices.bin``, ``choice-to-branches.bin``, uint64 offsets),
``branch-to-target.bin`` (uint64), ``branch-to-probability.bin`` (float64, or for a robust
model float64 pairs ``[lower, upper]`` of type ``double-interval``), the initial states and
each atomic proposition as bit vectors (least significant bit first, padded to 8 bytes), and a
state valuation ``situation`` (the 1-based number in the situation's id ``s<k>``, 0 for a
failure). The index is built and validated with ``umbi``'s schema (``umbi.umb.index``); the
arrays are written from numpy directly, since umbi encodes one Python value at a time.
Storm reads the file with ``stormpy.build_model_from_umb``.

Each label of the model is an atomic proposition. A situation's own id is one only for models
of at most :data:`~save_odd.scg.explicit_files.ID_LABELS` situations (a bit vector per
situation is situations-squared bits); beyond that the ``situation`` valuation names every
state.
"""

from __future__ import annotations

import io
import json
import re
import tarfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from save_odd.errors import DependencyNotInstalled, ScgFormatError
from save_odd.scg.explicit_files import (
    ID_LABELS,
    MAX_FILE_STATES,
    MAX_FILE_TRANSITIONS,
    explicit_model,
    scg_from_explicit,
)
from save_odd.scg.model import AugmentedSCG

if TYPE_CHECKING:
    from save_odd.scg.intervals import IntervalBound

__all__ = ["read_umb", "umb_index", "write_umb"]

_INSTALL = "UMB files need umbi: pip install 'save-odd[formats]'"
_MAX_INDEX_BYTES = 64 << 20
_AP_NAME = re.compile(r"^[^/\\\x00]+$")


def _umbi() -> Any:
    try:
        import umbi.umb.index
    except ImportError:
        raise DependencyNotInstalled(_INSTALL) from None
    return umbi


def _bits(mask: npt.NDArray[np.bool_]) -> bytes:
    packed = np.packbits(mask.astype(bool), bitorder="little")
    pad = (-packed.size) % 8
    return packed.tobytes() + bytes(pad)


def umb_index(
    n_states: int,
    n_initial: int,
    n_branches: int,
    labels: Sequence[str],
    *,
    interval: bool = False,
    valuation_bits: int = 64,
) -> dict[str, Any]:
    """The ``index.json`` of a DTMC, built and validated with umbi's schema.

    Raises:
        DependencyNotInstalled: umbi is missing.
    """
    umbi = _umbi()
    idx = umbi.umb.index
    sized = umbi.binary.SizedType
    prims = umbi.datatypes
    double = prims.NumericPrimitiveType.DOUBLE
    probability = sized(prims.IntervalType(double), 128) if interval else sized(double, 64)
    ts = idx.TransitionSystem(
        time="discrete",
        num_players=0,
        num_states=n_states,
        num_initial_states=n_initial,
        num_choices=n_states,
        num_choice_actions=0,
        num_branches=n_branches,
        num_branch_actions=0,
        num_observations=0,
        branch_probability_type=probability if n_branches else None,
    )
    aps = {
        name: idx.AnnotationDescription(applies_to=["states"], type=umbi.binary.BOOL1)
        for name in labels
    }
    struct = umbi.binary.StructType(
        fields=[
            umbi.binary.StructAttribute(
                name="situation", sized_type=sized(prims.NumericPrimitiveType.UINT, valuation_bits)
            )
        ]
    )
    index = idx.UmbIndex(
        format_version=umbi.__format_version__,
        format_revision=umbi.__format_revision__,
        transition_system=ts,
        annotations={"aps": aps} if aps else None,
        valuations={"states": idx.ValuationDescription(unique=True, classes=[struct])},
    )
    index.file_data = idx.FileData(tool="save-odd", tool_version="", creation_date=0)
    index.validate()
    out: dict[str, Any] = index.to_json()
    return out


def write_umb(
    scg: AugmentedSCG,
    path: str | Path,
    *,
    intervals: tuple[IntervalBound, IntervalBound] | None = None,
) -> None:
    """Write the SCG as a UMB file (see the module docstring).

    Args:
        scg: The model.
        path: The ``.umb`` file.
        intervals: ``(lower, upper)`` bounds of a robust model (same support as the matrix or
            wider); the branches then carry ``[lower, upper]`` pairs instead of probabilities.

    Raises:
        LimitError: More transitions than a model file may have.
        DependencyNotInstalled: umbi is missing.
    """
    model = explicit_model(scg, "UMB export")
    n, k = model.n_states, model.n_situations
    indptr, targets, probs = model.indptr, model.indices, model.data
    pairs: npt.NDArray[np.float64] | None = None
    if intervals is not None:
        indptr, targets, pairs = _interval_rows(intervals, n)
    labels = list(model.labels)
    ids = list(model.ids[:k]) if k <= ID_LABELS else []
    names = [*labels, *(i for i in ids if i not in model.labels)]
    for name in names:
        if not _AP_NAME.match(name):
            raise ScgFormatError(f"label {name!r} cannot name a UMB atomic proposition")
    index = umb_index(n, k, int(targets.size), names, interval=pairs is not None)
    numbers = np.zeros(n, dtype="<u8")
    numbers[:k] = np.arange(1, k + 1)  # the situation s<k>, or the k-th situation otherwise
    situations = list(scg.situations)
    if "\n".join(situations) != "\n".join(map("s{}".format, range(1, k + 1))):
        for i, sid in enumerate(situations):
            digits = sid[1:]
            if sid[:1] == "s" and digits.isdigit():
                numbers[i] = int(digits)
    initial = np.zeros(n, dtype=bool)
    initial[:k] = True
    files: list[tuple[str, bytes]] = [
        ("index.json", json.dumps(index, indent=2).encode()),
        ("state-is-initial.bin", _bits(initial)),
        ("state-to-choices.bin", np.arange(n + 1, dtype="<u8").tobytes()),
        ("choice-to-branches.bin", indptr.astype("<u8").tobytes()),
        ("branch-to-target.bin", targets.astype("<u8").tobytes()),
        (
            "branch-to-probability.bin",
            (pairs if pairs is not None else probs).astype("<f8").tobytes(),
        ),
    ]
    for name in labels:
        mask = np.zeros(n, dtype=bool)
        mask[model.labels[name]] = True
        files.append((f"annotations/aps/{name}/states/values.bin", _bits(mask)))
    for j, sid in enumerate(ids):
        if sid in model.labels:
            continue
        mask = np.zeros(n, dtype=bool)
        mask[j] = True
        files.append((f"annotations/aps/{sid}/states/values.bin", _bits(mask)))
    files.append(("valuations/states/valuations.bin", numbers.tobytes()))
    with tarfile.open(path, "w") as tar:
        for name, data in files:
            info = tarfile.TarInfo(name)
            info.size = len(data)
            info.mode = 0o644
            tar.addfile(info, io.BytesIO(data))


def _bound_csr(bound: Any, n: int) -> Any:
    """A bound matrix as CSR; a row with a value on every other state is written out whole."""
    import scipy.sparse as sp

    from save_odd.io.memory import require_memory
    from save_odd.scg.intervals import SparseBound

    if not isinstance(bound, SparseBound):
        return sp.csr_array(np.asarray(bound, dtype=np.float64))
    if not np.any(bound.rest):
        return sp.csr_array(bound.explicit)
    require_memory(f"the interval bounds of a {n}-state model written out", 8.0 * n * n)
    return sp.csr_array(bound.toarray())


def _interval_rows(
    intervals: tuple[IntervalBound, IntervalBound], n: int
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """CSR rows of the entries whose upper bound is positive, with ``[lower, upper]`` pairs."""
    lower, upper = (_bound_csr(b, n) for b in intervals)
    upper.eliminate_zeros()
    upper.sort_indices()
    if upper.nnz > MAX_FILE_TRANSITIONS:
        raise ScgFormatError(f"UMB export: {upper.nnz:,} interval entries are too many")
    indptr = np.asarray(upper.indptr, dtype=np.int64)
    targets = np.asarray(upper.indices, dtype=np.int64)
    rows = np.repeat(np.arange(n), np.diff(indptr))
    lo = np.asarray(lower[rows, targets], dtype=np.float64).reshape(-1)
    return indptr, targets, np.stack([lo, np.asarray(upper.data, dtype=np.float64)], axis=1)


# -- in ------------------------------------------------------------------------------------------
def _member(tar: tarfile.TarFile, name: str, source: str, size: int | None = None) -> bytes:
    try:
        info = tar.getmember(name)
    except KeyError:
        raise ScgFormatError(f"{source}: the UMB archive has no {name}") from None
    if not info.isfile():
        raise ScgFormatError(f"{source}: {name} is not a regular file")
    if size is not None and info.size != size:
        raise ScgFormatError(f"{source}: {name} has {info.size} bytes, expected {size}")
    handle = tar.extractfile(info)
    assert handle is not None
    return handle.read()


def _bitvector(data: bytes, n: int) -> npt.NDArray[np.bool_]:
    bits = np.unpackbits(np.frombuffer(data, dtype=np.uint8), bitorder="little")
    return bits[:n].astype(bool)


def read_umb(path: str | Path, failures: Sequence[str] | None = None) -> AugmentedSCG:
    """Read a UMB DTMC as an augmented SCG.

    Args:
        path: The ``.umb`` file.
        failures: The atomic propositions that are failures (None: those inside ``failure``).

    Raises:
        ScgFormatError: One line naming the file and the construct.
        DependencyNotInstalled: umbi is missing.
    """
    source = str(path)
    umbi = _umbi()
    try:
        tar = tarfile.open(path, "r:*")  # noqa: SIM115 - closed by the with below
    except (tarfile.TarError, OSError) as exc:
        raise ScgFormatError(f"{source}: not a UMB archive ({exc})") from None
    with tar:
        try:
            info = tar.getmember("index.json")
        except KeyError:
            raise ScgFormatError(f"{source}: not a UMB archive (no index.json)") from None
        if info.size > _MAX_INDEX_BYTES:
            raise ScgFormatError(f"{source}: index.json is larger than {_MAX_INDEX_BYTES} bytes")
        raw = _member(tar, "index.json", source)
        try:
            doc = json.loads(raw)
            index = umbi.umb.index.UmbIndex.from_json(doc)
        except Exception as exc:  # umbi's schema errors are marshmallow's; JSON's ValueError
            first = str(exc).splitlines()[0][:200] if str(exc) else type(exc).__name__
            raise ScgFormatError(f"{source}: index.json is not a UMB index ({first})") from None
        ts = index.transition_system
        if ts.time != "discrete" or ts.num_players != 0:
            raise ScgFormatError(
                f"{source}: transition-system time {ts.time!r} with {ts.num_players} players "
                "is no DTMC (an SCG needs time 'discrete' and 0 players)"
            )
        n, branches = int(ts.num_states), int(ts.num_branches)
        if n > MAX_FILE_STATES or branches > MAX_FILE_TRANSITIONS:
            raise ScgFormatError(f"{source}: {n:,} states and {branches:,} branches are too many")
        if int(ts.num_choices) != n:
            raise ScgFormatError(
                f"{source}: #choices {ts.num_choices} is not #states {n}: an MDP is no SCG"
            )
        kind = ts.branch_probability_type
        type_name = getattr(getattr(kind, "type", None), "value", str(kind))
        if branches and type_name != "double":
            raise ScgFormatError(
                f"{source}: branch-probability-type {type_name!r}: only 'double' is read"
            )
        choices = np.frombuffer(
            _member(tar, "state-to-choices.bin", source, 8 * (n + 1)), dtype="<u8"
        )
        if not np.array_equal(choices, np.arange(n + 1)):
            raise ScgFormatError(f"{source}: state-to-choices.bin is not one choice per state")
        indptr = np.frombuffer(
            _member(tar, "choice-to-branches.bin", source, 8 * (n + 1)), dtype="<u8"
        ).astype(np.int64)
        targets = np.frombuffer(
            _member(tar, "branch-to-target.bin", source, 8 * branches), dtype="<u8"
        ).astype(np.int64)
        probs = np.frombuffer(
            _member(tar, "branch-to-probability.bin", source, 8 * branches), dtype="<f8"
        ).astype(np.float64)
        labels: dict[str, npt.NDArray[np.int64]] = {}
        words = 8 * ((n + 63) // 64)
        for name, desc in ((index.annotations or {}).get("aps") or {}).items():
            if "states" not in (desc.applies_to or []):
                continue
            data = _member(tar, f"annotations/aps/{name}/states/values.bin", source, words)
            labels[str(name)] = np.flatnonzero(_bitvector(data, n)).astype(np.int64)
    ids: list[str | None] = [None] * n
    for name, states in labels.items():
        if states.size == 1 and re.match(r"^s[1-9][0-9]*$", name):
            ids[int(states[0])] = name
    return scg_from_explicit(source, indptr, targets, probs, labels, failures, ids)
