"""Hostile trace files: steps that overflow and bytes that are not UTF-8 are named."""

from __future__ import annotations

import gzip
from pathlib import Path

import pytest

from save_odd import ODD, TraceError
from save_odd.scg import count_transitions, read_traces
from save_odd.scg.traces import MAX_STEP

ODD_DATA = {
    "name": "t",
    "attributes": [{"name": "ttc", "values": ["short", "long"]}],
    "failures": {"f1": ""},
}
HEADER = "episode,step,situation,failure\n"


@pytest.mark.parametrize(
    ("steps", "bad_line", "shown"),
    [
        (["0", str(2**63)], 3, str(2**63)),  # past int64: read as uint64
        (["0", str(2**64 + 5)], 3, str(2**64 + 5)),  # past uint64: read as text
        (["0", str(MAX_STEP)], 3, str(MAX_STEP)),  # int64, but floats could not order it
        ([str(-(2**63) - 1), "0"], 2, str(-(2**63) - 1)),
        (["0", "1e300"], 3, "1e+300"),
    ],
)
def test_steps_out_of_range_are_named(
    tmp_path: Path, steps: list[str], bad_line: int, shown: str
) -> None:
    path = tmp_path / "t.csv"
    path.write_text(HEADER + "".join(f"e,{s},s1,\n" for s in steps))
    with pytest.raises(TraceError) as info:
        count_transitions(ODD.from_dict(ODD_DATA), read_traces(path), source=str(path))
    message = str(info.value)
    assert message.startswith(f"{path}, line {bad_line}: step ")
    assert shown in message and "out of range" in message


def test_large_steps_in_range_count_exactly(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    big = MAX_STEP - 2
    path.write_text(HEADER + f"e,{big},s1,\ne,{big + 1},s2,\n")
    counts = count_transitions(ODD.from_dict(ODD_DATA), read_traces(path)).counts
    assert counts[0, 1] == 1 and counts.sum() == 1


@pytest.mark.parametrize("suffix", [".csv", ".csv.gz"])
def test_not_utf8_trace_names_offset(tmp_path: Path, suffix: str) -> None:
    data = (HEADER + "e,0,s1,\ne,1,s2,f\xe91\n").encode("latin-1")
    path = tmp_path / f"t{suffix}"
    path.write_bytes(gzip.compress(data) if suffix.endswith(".gz") else data)
    with pytest.raises(TraceError, match=r"t\.csv(\.gz)?, line 3: trace file is not UTF-8 text"):
        read_traces(path)
