"""Test or simulation traces to transition counts between situations and into failures."""

from __future__ import annotations

import gzip
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from save_odd.errors import TraceError
from save_odd.io.text import decode_text
from save_odd.odd import ODD

if TYPE_CHECKING:  # pandas costs 0.2 s to import: each function that reads a table loads it
    import pandas as pd

__all__ = ["MAX_STEP", "CountMode", "CountedTransitions", "count_transitions", "read_traces"]

CountMode = Literal["ticks", "changes"]


@dataclass(frozen=True)
class CountedTransitions:
    """Counts over the augmented SCG's states plus what was seen while counting.

    Attributes:
        counts: (states x states) transition counts, situations then failures.
        rows: trace rows read.
        episodes: distinct episodes.
        out_of_odd_rows: rows outside the ODD (their transitions are not counted).
        failures: failure rows counted.
    """

    counts: npt.NDArray[np.float64]
    rows: int
    episodes: int
    out_of_odd_rows: int
    failures: int


def read_traces(path: str | Path) -> pd.DataFrame:
    """Read a trace table from CSV (optionally gzipped) or Parquet, by extension."""
    import pandas as pd

    p = Path(path)
    if not p.exists():
        raise TraceError(f"{p}: no such trace file")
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
    data = path.read_bytes()
    if path.suffix.lower() == ".gz":
        data = gzip.decompress(data)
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
    odd: ODD, table: pd.DataFrame, source: str
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.bool_]]:
    """Situation index per row (-1 = out of the ODD) and whether the row is usable at all."""
    import pandas as pd

    if "situation" in table.columns:
        codes, uniques = pd.factorize(table["situation"], sort=False, use_na_sentinel=False)
        lookup = np.empty(len(uniques), dtype=np.int64)
        for u, key in enumerate(uniques):
            try:
                lookup[u] = odd.situation(str(key)).index
            except KeyError:
                row = int(np.flatnonzero(codes == u)[0])
                raise TraceError(
                    f"{_where(source, row)}: unknown situation {key!r} "
                    f"(expected an id s1..s{len(odd.situations)} or a name)"
                ) from None
        return lookup[codes], np.ones(len(table), dtype=bool)
    columns: dict[str, npt.NDArray[np.generic]] = {}
    for a in odd.attributes:
        if a.name in table.columns:
            columns[a.name] = table[a.name].to_numpy()
        elif a.bins is not None and a.bins.observe in table.columns:
            columns[a.bins.observe] = _numeric(table, a.bins.observe, source)
        else:
            alt = f" or {a.bins.observe!r}" if a.bins else ""
            raise TraceError(
                f"{source}: missing column {a.name!r}{alt} (columns: {list(table.columns)})"
            )
    for key in odd.spec.out_of_odd:
        if key in table.columns and key not in columns:
            columns[key] = _numeric(table, key, source)
    classified = odd.classify_columns(columns)
    return classified.index, np.ones(len(table), dtype=bool)


def _numeric(table: pd.DataFrame, column: str, source: str) -> npt.NDArray[np.float64]:
    import pandas as pd

    raw = table[column]
    if pd.api.types.is_numeric_dtype(raw.dtype) and not pd.api.types.is_bool_dtype(raw.dtype):
        return raw.to_numpy(dtype=float)
    values = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
    bad = np.isnan(values) & raw.notna().to_numpy() & (raw.astype(str) != "nan").to_numpy()
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise TraceError(
            f"{_where(source, row)}: column {column!r} value {_plain(raw.iloc[row])!r} "
            "is not a number"
        )
    return values


MAX_STEP = 2**53
"""Steps must lie in ``(-MAX_STEP, MAX_STEP)``: beyond, floats cannot tell neighbours apart."""


def _steps(step_raw: pd.Series[Any], source: str) -> npt.NDArray[np.int64]:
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
                f"{_where(source, row)}: step {_plain(step_raw.iloc[row])!r} is not an integer"
            )
        big = np.abs(step_num) >= MAX_STEP
        step = np.where(big, 0, step_num).astype(np.int64)
    if big.any():
        row = int(np.flatnonzero(big)[0])
        raise TraceError(
            f"{_where(source, row)}: step {_plain(step_raw.iloc[row])!r} is out of range "
            "(steps must lie strictly between -2^53 and 2^53)"
        )
    return step


def count_transitions(
    odd: ODD,
    table: pd.DataFrame,
    *,
    count: CountMode = "ticks",
    source: str = "<traces>",
) -> CountedTransitions:
    """Count transitions, vectorised over rows.

    Consecutive rows of an episode give a transition; a row whose ``failure`` names a failure
    records ``situation -> failure`` and must be the episode's last row. ``ticks`` counts every
    row (self-loops included, as the authors' simulator does); ``changes`` only changes of
    situation (failures always count). Rows outside the ODD break the chain: no transition into
    or out of them is counted, and they are reported in ``out_of_odd_rows``.
    """
    import pandas as pd

    if count not in ("ticks", "changes"):
        raise TraceError(f"count must be 'ticks' or 'changes', got {count!r}")
    for column in ("episode", "step"):
        if column not in table.columns:
            raise TraceError(
                f"{source}: missing column {column!r} (columns: {list(table.columns)})"
            )
    n = len(table)
    n_sit, failures = len(odd.situations), odd.failures
    n_states = n_sit + len(failures)
    if n == 0:
        return CountedTransitions(np.zeros((n_states, n_states)), 0, 0, 0, 0)

    step = _steps(table["step"], source)
    episode, _ = pd.factorize(table["episode"], sort=False)
    if (episode < 0).any():
        row = int(np.flatnonzero(episode < 0)[0])
        raise TraceError(f"{_where(source, row)}: missing episode")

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
            f"{_plain(table['episode'].iloc[row])!r}"
        )

    # failure column: empty or a failure name
    fail_idx = np.full(n, -1, dtype=np.int64)
    if "failure" in table.columns:
        codes, uniques = pd.factorize(table["failure"], sort=False, use_na_sentinel=False)
        mapping = np.empty(len(uniques), dtype=np.int64)
        for u, value in enumerate(uniques):
            name = "" if pd.isna(value) else str(value).strip()
            if name in ("", "nan", "None"):
                mapping[u] = -1
            elif name in failures:
                mapping[u] = n_sit + failures.index(name)
            else:
                row = int(np.flatnonzero(codes == u)[0])
                raise TraceError(
                    f"{_where(source, row)}: unknown failure {name!r} (known: {list(failures)})"
                )
        fail_idx = mapping[codes]

    sit, _ = _situation_index(odd, table, source)
    sit, fail_s = sit[order], fail_idx[order]
    after_failure = same_ep & (fail_s[:-1] >= 0)
    if after_failure.any():
        row = int(order[np.flatnonzero(after_failure)[0] + 1])
        raise TraceError(
            f"{_where(source, row)}: row after a failure in episode "
            f"{table['episode'].iloc[row]!r} (a failure ends the episode's chain)"
        )

    src, dst = sit[:-1], sit[1:]
    ok = same_ep & (src >= 0) & (dst >= 0)
    if count == "changes":
        ok &= src != dst
    fail_ok = (fail_s >= 0) & (sit >= 0)
    flat = np.concatenate([src[ok] * n_states + dst[ok], sit[fail_ok] * n_states + fail_s[fail_ok]])
    counts = np.bincount(flat, minlength=n_states * n_states).astype(np.float64)
    return CountedTransitions(
        counts=counts.reshape(n_states, n_states),
        rows=n,
        episodes=int(episode.max()) + 1,
        out_of_odd_rows=int((sit < 0).sum()),
        failures=int(fail_ok.sum()),
    )
