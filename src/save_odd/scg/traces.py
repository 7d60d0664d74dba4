"""Test or simulation traces to transition counts between situations and into failures."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from save_odd.errors import TraceError
from save_odd.io.bounded import DATA_LIMIT, gunzip, read_bytes, regular_file
from save_odd.io.text import decode_text
from save_odd.lazy import scipy_sparse as sp
from save_odd.odd import ODD
from save_odd.scg.estimators import EstimatorName, PriorSupport, UnseenPolicy
from save_odd.scg.model import AugmentedSCG, register_io
from save_odd.scg.states import GridStates
from save_odd.scg.storage import CountMode, storage_layout

if TYPE_CHECKING:  # pandas costs 0.2 s to import: each function that reads a table loads it
    import pandas as pd


__all__ = [
    "BATCH_ROWS",
    "MAX_STEP",
    "CountMode",
    "CountedTransitions",
    "count_transitions",
    "learn_scg",
    "read_traces",
]


@dataclass(frozen=True)
class CountedTransitions:
    """Counts over the augmented SCG's states plus what was seen while counting.

    Attributes:
        counts: (states x states) transition counts, situations then failures: a float64
            ndarray or CSR, as :func:`save_odd.scg.model.storage_layout` says.
        rows: trace rows read.
        episodes: distinct episodes.
        out_of_odd_rows: rows outside the ODD (their transitions are not counted).
        failures: failure rows counted.
    """

    counts: npt.NDArray[np.float64] | sp.csr_array = field(repr=False)
    rows: int
    episodes: int
    out_of_odd_rows: int
    failures: int


BATCH_ROWS = 1 << 20
"""Rows read at a time from a trace file (Parquet record batches, CSV chunks)."""


def read_traces(path: str | Path) -> pd.DataFrame:
    """Read a whole trace table from CSV (optionally gzipped) or Parquet, by extension.

    :func:`count_transitions` given the path instead streams the file in batches.
    """
    import pandas as pd

    p = Path(path)
    if not p.exists():
        raise TraceError(f"{p}: no such trace file")
    regular_file(p, what="trace file", limit=DATA_LIMIT, error=TraceError)
    try:
        if p.suffix.lower() in (".parquet", ".pq"):
            return pd.read_parquet(p)
        return pd.read_csv(p, keep_default_na=False, na_values=[""], low_memory=False)
    except UnicodeDecodeError:
        _name_the_bad_byte(p)
        raise TraceError(f"{p}: trace file is not UTF-8 text") from None
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise TraceError(f"{p}: cannot read traces ({' '.join(str(exc).split())})") from None


def _name_the_bad_byte(path: Path) -> None:
    """Raise the one-line error that names the first byte of ``path`` that is not UTF-8."""
    data = read_bytes(path, what="trace file", limit=DATA_LIMIT, error=TraceError)
    if path.suffix.lower() == ".gz":
        data = gunzip(data, source=path, what="trace file", error=TraceError)
    decode_text(data, source=str(path), what="trace file", error=TraceError)


def _plain(value: object) -> object:
    """A numpy scalar as the Python value it holds, for readable messages."""
    item = getattr(value, "item", None)
    return item() if callable(item) else value


def _where(source: str, row: int) -> str:
    # CSV rows are shown as file lines (header = line 1); other tables by 1-based data row.
    if source.endswith((".csv", ".csv.gz")):
        return f"{source}, line {row + 2}"
    return f"{source}, row {row + 1}"


def _situation_index(
    odd: ODD, table: pd.DataFrame, source: str, offset: int
) -> npt.NDArray[np.int64]:
    """Situation index per row (-1 = out of the ODD); ``offset`` is the table's first row."""
    import pandas as pd

    if "situation" in table.columns:
        codes, uniques = pd.factorize(table["situation"], sort=False, use_na_sentinel=False)
        lookup = np.empty(len(uniques), dtype=np.int64)
        for u, key in enumerate(uniques):
            index = odd.situation_index(str(key))  # arithmetic on the id or name, no table
            if index < 0:
                row = offset + int(np.flatnonzero(codes == u)[0])
                raise TraceError(
                    f"{_where(source, row)}: unknown situation {key!r} "
                    f"(expected an id s1..s{odd.n_situations} or a name)"
                )
            lookup[u] = index
        return lookup[codes]
    columns: dict[str, Any] = {}
    for a in odd.attributes:
        if a.name in table.columns:
            column = table[a.name]  # values compared through their distinct values only
            is_category = isinstance(column.dtype, pd.CategoricalDtype)
            columns[a.name] = column if is_category else column.astype("category")
        elif a.bins is not None and a.bins.observe in table.columns:
            columns[a.bins.observe] = _numeric(table, a.bins.observe, source, offset)
        else:
            alt = f" or {a.bins.observe!r}" if a.bins else ""
            raise TraceError(
                f"{source}: missing column {a.name!r}{alt} (columns: {list(table.columns)})"
            )
    for key in odd.spec.out_of_odd:
        if key in table.columns and key not in columns:
            columns[key] = _numeric(table, key, source, offset)
    return odd.classify_columns(columns).index


def _numeric(table: pd.DataFrame, column: str, source: str, offset: int) -> npt.NDArray[np.float64]:
    import pandas as pd

    raw = table[column]
    if pd.api.types.is_numeric_dtype(raw.dtype) and not pd.api.types.is_bool_dtype(raw.dtype):
        return raw.to_numpy(dtype=float)
    values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
    bad = np.isnan(values) & raw.notna().to_numpy() & (raw.astype(str) != "nan").to_numpy()
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise TraceError(
            f"{_where(source, offset + row)}: column {column!r} value "
            f"{_plain(raw.iloc[row])!r} is not a number"
        )
    return values


MAX_STEP = 2**53
"""Steps must lie in ``(-MAX_STEP, MAX_STEP)``: beyond, floats cannot tell neighbours apart."""


def _steps(step_raw: pd.Series[Any], source: str, offset: int) -> npt.NDArray[np.int64]:
    """The step column as exact integers, naming the first row that is not one in range."""
    import pandas as pd

    if pd.api.types.is_signed_integer_dtype(step_raw.dtype):
        step = step_raw.to_numpy(dtype=np.int64)
        big = np.abs(step) >= MAX_STEP
    else:
        step_num = pd.to_numeric(step_raw, errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(step_num) | (step_num != np.floor(step_num))
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise TraceError(
                f"{_where(source, offset + row)}: step {_plain(step_raw.iloc[row])!r} "
                "is not an integer"
            )
        big = np.abs(step_num) >= MAX_STEP
        step = np.where(big, 0, step_num).astype(np.int64)
    if big.any():
        row = int(np.flatnonzero(big)[0])
        raise TraceError(
            f"{_where(source, offset + row)}: step {_plain(step_raw.iloc[row])!r} is out of "
            "range (steps must lie strictly between -2^53 and 2^53)"
        )
    return step


# -- reading in batches ---------------------------------------------------------------------


@dataclass(frozen=True)
class _Source:
    """A trace table read in batches: its column names and an iterator of DataFrames."""

    columns: list[str]
    batches: Iterator[pd.DataFrame]
    text: bool  # values come from text (CSV): an episode "7" and 7 are the same episode


def _needed(odd: ODD, columns: list[str]) -> list[str]:
    """The columns counting reads: the others are never loaded."""
    wanted = {"episode", "step", "failure", "situation", *odd.spec.out_of_odd}
    for a in odd.attributes:
        wanted.add(a.name)
        if a.bins is not None:
            wanted.add(a.bins.observe)
    return [c for c in columns if c in wanted]


def _open(odd: ODD, path: Path, batch_rows: int) -> _Source:
    if not path.exists():
        raise TraceError(f"{path}: no such trace file")
    regular_file(path, what="trace file", error=TraceError)  # streamed in batches: no limit
    if path.suffix.lower() in (".parquet", ".pq"):
        return _open_parquet(odd, path, batch_rows)
    return _open_csv(odd, path, batch_rows)


def _open_parquet(odd: ODD, path: Path, batch_rows: int) -> _Source:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        schema = pq.read_schema(path)
        columns = [str(c) for c in schema.names]
        wanted = _needed(odd, columns)
        text_columns = [  # read as dictionaries: one string per distinct value, not per row
            c for c in wanted if c != "step" and _is_text(pa, schema.field(c).type)
        ]
        handle = pq.ParquetFile(path, read_dictionary=text_columns)
    except (OSError, ValueError, pa.ArrowException) as exc:
        raise TraceError(f"{path}: cannot read traces ({' '.join(str(exc).split())})") from None

    def batches() -> Iterator[pd.DataFrame]:
        it = handle.iter_batches(batch_size=batch_rows, columns=wanted)
        while True:
            try:
                batch = next(it)
            except StopIteration:
                return
            except (OSError, ValueError, pa.ArrowException) as exc:
                message = " ".join(str(exc).split())
                raise TraceError(f"{path}: cannot read traces ({message})") from None
            yield batch.to_pandas()

    return _Source(columns, batches(), text=False)


def _is_text(pa: Any, kind: Any) -> bool:
    return bool(pa.types.is_string(kind) or pa.types.is_large_string(kind))


def _open_csv(odd: ODD, path: Path, batch_rows: int) -> _Source:
    import pandas as pd

    def reading(**options: Any) -> Any:
        try:
            return pd.read_csv(path, keep_default_na=False, na_values=[""], **options)
        except UnicodeDecodeError:
            _name_the_bad_byte(path)
            raise TraceError(f"{path}: trace file is not UTF-8 text") from None
        except (OSError, ValueError, pd.errors.ParserError) as exc:
            raise TraceError(f"{path}: cannot read traces ({' '.join(str(exc).split())})") from None

    header = reading(nrows=0)
    columns = [str(c) for c in header.columns]
    wanted = _needed(odd, columns)
    values = {a.name for a in odd.attributes}  # attribute values are words: read them as text
    reader = reading(
        usecols=wanted,
        dtype={c: str for c in wanted if c in values},
        chunksize=batch_rows,
        low_memory=False,
    )

    def batches() -> Iterator[pd.DataFrame]:
        it = iter(reader)
        while True:
            try:
                chunk = next(it)
            except StopIteration:
                return
            except UnicodeDecodeError:
                _name_the_bad_byte(path)
                raise TraceError(f"{path}: trace file is not UTF-8 text") from None
            except (OSError, ValueError, pd.errors.ParserError) as exc:
                message = " ".join(str(exc).split())
                raise TraceError(f"{path}: cannot read traces ({message})") from None
            yield chunk

    return _Source(columns, batches(), text=True)


# -- encoding a batch as integers -----------------------------------------------------------


class _Episodes:
    """Episode values -> dense codes in order of first appearance, across batches."""

    def __init__(self, *, text: bool) -> None:
        self.text = text
        self.code: dict[object, int] = {}
        self.values: list[object] = []

    def encode(self, raw: pd.Series[Any], source: str, offset: int) -> npt.NDArray[np.int64]:
        import pandas as pd

        codes, uniques = pd.factorize(raw, sort=False)
        if (codes < 0).any():
            row = offset + int(np.flatnonzero(codes < 0)[0])
            raise TraceError(f"{_where(source, row)}: missing episode")
        mapping = np.empty(len(uniques), dtype=np.int64)
        for u, value in enumerate(uniques):
            plain = _plain(value)
            key = _text_key(plain) if self.text else plain
            code = self.code.get(key)
            if code is None:
                code = self.code[key] = len(self.values)
                self.values.append(plain)
            mapping[u] = code
        return mapping[codes]


def _text_key(value: object) -> str:
    """An episode value read from text, as the text it was (``7`` whether read as 7 or 7.0)."""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def _failure_index(
    table: pd.DataFrame, odd: ODD, source: str, offset: int
) -> npt.NDArray[np.int64]:
    """The failure state of each row (-1: none)."""
    import pandas as pd

    n_sit, failures = odd.n_situations, odd.failures
    if "failure" not in table.columns:
        return np.full(len(table), -1, dtype=np.int64)
    codes, uniques = pd.factorize(table["failure"], sort=False, use_na_sentinel=False)
    mapping = np.empty(len(uniques), dtype=np.int64)
    for u, value in enumerate(uniques):
        name = "" if pd.isna(value) else str(value).strip()
        if name in ("", "nan", "None"):
            mapping[u] = -1
        elif name in failures:
            mapping[u] = n_sit + failures.index(name)
        else:
            row = offset + int(np.flatnonzero(codes == u)[0])
            raise TraceError(
                f"{_where(source, row)}: unknown failure {name!r} (known: {list(failures)})"
            )
    return mapping[codes]


def _counts_matrix(keys: npt.NDArray[np.int64], n_states: int) -> Any:
    """Counts from flat ``src * n_states + dst`` keys: only the pairs seen are aggregated.

    A grid with no more cells than keys is tallied by ``bincount`` (linear in the keys); a
    bigger one by sorting the keys, never with an ``n_states^2`` array.
    """
    if n_states * n_states <= max(keys.size, 1 << 16):
        tally = np.bincount(keys, minlength=n_states * n_states)
        pairs = np.flatnonzero(tally)
        per_pair = tally[pairs]
    else:
        pairs, per_pair = np.unique(keys, return_counts=True)
    rows, cols = np.divmod(pairs, n_states)
    indptr = np.zeros(n_states + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n_states), out=indptr[1:])
    csr = sp.csr_array(
        (per_pair.astype(np.float64), cols.astype(np.int64), indptr), shape=(n_states, n_states)
    )
    if storage_layout(csr) == "dense":
        return np.asarray(csr.toarray(), dtype=np.float64)
    return csr


def count_transitions(
    odd: ODD,
    table: pd.DataFrame | str | Path,
    *,
    count: CountMode = "ticks",
    source: str | None = None,
    batch_rows: int = BATCH_ROWS,
) -> CountedTransitions:
    """Count transitions, vectorised over rows, from a DataFrame or a trace file streamed.

    Consecutive rows of an episode give a transition; a row whose ``failure`` names a failure
    records ``situation -> failure`` and must be the episode's last row. ``ticks`` counts every
    row (self-loops included, as the authors' simulator does); ``changes`` only changes of
    situation (failures always count). Rows outside the ODD break the chain: no transition into
    or out of them is counted, and they are reported in ``out_of_odd_rows``.

    A path (CSV, optionally gzipped, or Parquet) is read ``batch_rows`` rows at a time and only
    in the columns counting needs; each batch becomes four integer columns (episode, step,
    situation, failure), so memory and time are linear in rows plus distinct transitions and
    no row becomes a Python object. Episodes may span batches and rows may come in any order.

    Args:
        odd: The ODD whose situations the rows are classified into.
        table: The trace rows, or the path of a trace file.
        count: ``ticks`` or ``changes``.
        source: Name used in error messages (default: the path, or ``<traces>``).
        batch_rows: Rows per batch when reading a file.

    Returns:
        The counts (dense or CSR by :func:`save_odd.scg.model.storage_layout`) and totals.
    """
    if count not in ("ticks", "changes"):
        raise TraceError(f"count must be 'ticks' or 'changes', got {count!r}")
    if isinstance(table, str | Path):
        path = Path(table)
        where = str(path) if source is None else source
        if not int(batch_rows) >= 1:
            raise TraceError(f"batch_rows must be >= 1, got {batch_rows}")
        src = _open(odd, path, int(batch_rows))
    else:
        where = "<traces>" if source is None else source
        src = _Source([str(c) for c in table.columns], iter([table]), text=False)
    for column in ("episode", "step"):
        if column not in src.columns:
            raise TraceError(f"{where}: missing column {column!r} (columns: {src.columns})")

    n_sit = odd.n_situations
    n_states = n_sit + len(odd.failures)
    episodes = _Episodes(text=src.text)
    parts: list[tuple[npt.NDArray[np.int64], ...]] = []
    offset = 0
    for batch in src.batches:
        if len(batch) == 0:
            continue
        batch.columns = [str(c) for c in batch.columns]
        step = _steps(batch["step"], where, offset)
        episode = episodes.encode(batch["episode"], where, offset)
        fail = _failure_index(batch, odd, where, offset)
        sit = _situation_index(odd, batch, where, offset)
        parts.append((episode, step, sit, fail))
        offset += len(batch)
    if not parts:
        return CountedTransitions(_counts_matrix(np.zeros(0, np.int64), n_states), 0, 0, 0, 0)
    episode, step, sit, fail = (np.concatenate(cols) for cols in zip(*parts, strict=True))
    del parts
    keys = _transition_keys(episode, step, sit, fail, n_states, count, where, episodes.values)
    return CountedTransitions(
        counts=_counts_matrix(keys, n_states),
        rows=offset,
        episodes=len(episodes.values),
        out_of_odd_rows=int((sit < 0).sum()),
        failures=int(((fail >= 0) & (sit >= 0)).sum()),
    )


def _transition_keys(
    episode: npt.NDArray[np.int64],
    step: npt.NDArray[np.int64],
    sit: npt.NDArray[np.int64],
    fail: npt.NDArray[np.int64],
    n_states: int,
    count: CountMode,
    source: str,
    episode_values: list[object],
) -> npt.NDArray[np.int64]:
    """Every counted transition as ``src * n_states + dst``, rows put in episode/step order."""
    n = episode.size
    ordered = (episode[1:] > episode[:-1]) | (
        (episode[1:] == episode[:-1]) & (step[1:] > step[:-1])
    )
    order = np.arange(n) if ordered.all() else np.lexsort((step, episode))
    ep, st = episode[order], step[order]
    same_ep = ep[1:] == ep[:-1]
    dup = same_ep & (st[1:] == st[:-1])
    if dup.any():
        row = int(order[np.flatnonzero(dup)[0] + 1])
        raise TraceError(
            f"{_where(source, row)}: duplicate step {step[row]} in episode "
            f"{episode_values[episode[row]]!r}"
        )
    sit, fail_s = sit[order], fail[order]
    after_failure = same_ep & (fail_s[:-1] >= 0)
    if after_failure.any():
        row = int(order[np.flatnonzero(after_failure)[0] + 1])
        raise TraceError(
            f"{_where(source, row)}: row after a failure in episode "
            f"{episode_values[episode[row]]!r} (a failure ends the episode's chain)"
        )
    src, dst = sit[:-1], sit[1:]
    ok = same_ep & (src >= 0) & (dst >= 0)
    if count == "changes":
        ok &= src != dst
    fail_ok = (fail_s >= 0) & (sit >= 0)
    return np.concatenate(
        [src[ok] * n_states + dst[ok], sit[fail_ok] * n_states + fail_s[fail_ok]]
    ).astype(np.int64)


def learn_scg(
    odd: ODD,
    traces: str | Path | pd.DataFrame,
    *,
    estimator: EstimatorName = "bayes",
    alpha: float = 1.0,
    count: CountMode = "ticks",
    unseen: UnseenPolicy = "self-loop",
    prior: AugmentedSCG | None = None,
    prior_weight: float | None = None,
    prior_support: PriorSupport = "all",
) -> AugmentedSCG:
    """Learn the augmented SCG of ``odd`` from trace rows (CSV, Parquet or a DataFrame).

    Files are streamed (:func:`count_transitions`); the counts become a model by
    :meth:`AugmentedSCG.from_counts`, whose arguments these are (``prior_support`` too).

    Args:
        odd: The ODD whose situations the traces visit.
        traces: A trace file or table.
        estimator: ``bayes`` (Dirichlet, ``alpha`` per entry) or ``mle``.
        alpha: The Dirichlet pseudo-count.
        count: ``ticks`` (every row) or ``changes`` (changes of situation only).
        unseen: What an unvisited situation's row becomes.
        prior: A model whose rows act as prior knowledge.
        prior_weight: The prior's weight, in pseudo-observations per row.
        prior_support: Where the Dirichlet pseudo-counts go.

    Returns:
        The learned model.
    """
    source = str(traces) if isinstance(traces, str | Path) else "<DataFrame>"
    counted = count_transitions(odd, traces, count=count, source=source)
    return AugmentedSCG.from_counts(
        counted.counts,
        situations=GridStates(odd.grid, "id"),
        failures=odd.failures,
        estimator=estimator,
        alpha=alpha,
        unseen=unseen,
        prior=prior,
        prior_weight=prior_weight,
        names=GridStates(odd.grid, "name"),
        odd=odd,
        out_of_odd_rows=counted.out_of_odd_rows,
        prior_support=prior_support,
    )


register_io(learn_scg)
