"""Hostile authors' CSV files: counts finite, >= 0, rows that sum, names given once."""

from __future__ import annotations

import codecs
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd import load_any
from save_odd.errors import NotStochasticError, SaveOddError, ScgFormatError

COUNTS = ",f1,s0,s1\nf1,0,0,0\ns0,1,2,3\ns1,0,4,4\n"
TRIPLES = "Situation,Next,Probability\ns1,s1,0.5\ns1,f1,0.5\n"


def write(tmp_path: Path, text: str | bytes) -> Path:
    path = tmp_path / "m.csv"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def test_good_files_load(tmp_path: Path) -> None:
    scg = load_any(write(tmp_path, COUNTS))
    assert scg.dense_matrix()[0].tolist() == [2 / 6, 3 / 6, 1 / 6]
    assert load_any(write(tmp_path, TRIPLES)).dense_matrix()[0].tolist() == [0.5, 0.5]


@pytest.mark.parametrize(
    ("replace", "by", "expected"),
    [
        ("s0,1,2,3", "s0,1,inf,3", r"line 3, column 's0': count 'inf' must be finite and >= 0"),
        ("s0,1,2,3", "s0,1,nan,3", r"line 3, column 's0': count 'nan' must be finite"),
        ("s0,1,2,3", "s0,1,-2,3", r"line 3, column 's0': count '-2' must be finite and >= 0"),
        ("s0,1,2,3", "s0,1,1e308,1e308", r"line 3: the counts of row 's0' overflow"),
        ("s0,1,2,3", "s0,1,x,3", r"line 3, column 's0': count 'x' is not a number"),
        (",f1,s0,s1", ",f1,s0,s0", r"line 1: state 's0' is given twice"),
        ("s1,0,4,4", "s0,0,4,4", r"line 4: row 's0' is already given on line 3"),
        ("f1,0,0,0", "f1,0,1,0", r"line 2: failure 'f1' is absorbing, it cannot have counts"),
        ("s1,0,4,4\n", "", r"row names do not match the header \(rows missing: \['s1'\]"),
        (",f1,s0,s1", ",f1,s0,", r"line 1: a state name is empty"),
    ],
)
def test_bad_count_matrix(tmp_path: Path, replace: str, by: str, expected: str) -> None:
    assert replace in COUNTS
    p = write(tmp_path, COUNTS.replace(replace, by))
    with pytest.raises(ScgFormatError, match=expected) as info:
        load_any(p)
    assert str(info.value).startswith(str(p)) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (TRIPLES + "s1,f1,0.0\n", r"line 4: transition s1 -> f1 is already given on line 3"),
        (TRIPLES.replace("0.5\ns1,f1", "inf\ns1,f1"), r"line 2: probability 'inf' must be in"),
        (TRIPLES.replace("s1,s1,0.5", "s1,s1,-0.5"), r"probability '-0.5' must be in \[0, 1\]"),
        (TRIPLES + "f1,s1,1.0\n", r"line 4: failure 'f1' is absorbing, it cannot move to 's1'"),
        (TRIPLES + "f1,f1,0.5\n", r"line 4: failure 'f1' is absorbing"),
        (TRIPLES.replace("s1,s1", "sink,sink").replace("s1,f1", "sink,f1"), r"built-in label"),
    ],
)
def test_bad_triples(tmp_path: Path, text: str, expected: str) -> None:
    p = write(tmp_path, text)
    with pytest.raises((ScgFormatError, NotStochasticError, SaveOddError), match=expected) as info:
        load_any(p)
    assert str(info.value).startswith(str(p)) and "\n" not in str(info.value)


def test_absorbing_failure_row_may_be_given(tmp_path: Path) -> None:
    scg = load_any(write(tmp_path, TRIPLES + "f1,f1,1.0\n"))
    assert scg.dense_matrix()[1].tolist() == [0.0, 1.0]


def test_encoding(tmp_path: Path) -> None:
    scg = load_any(write(tmp_path, codecs.BOM_UTF8 + COUNTS.encode()))  # as Excel writes it
    assert scg.states == ("s0", "s1", "f1")
    p = write(tmp_path, COUNTS.replace("s1,0,4,4", "s1,0,4,4 \xb5").encode("latin-1"))
    with pytest.raises(ScgFormatError, match=r"m\.csv, line 4: SCG file is not UTF-8 text"):
        load_any(p)


@settings(deadline=None, max_examples=300)
@given(
    st.sampled_from(["", "Situation,Next,Probability\n", ",f1,s0,s1\n", ",s0\n"]),
    st.text(alphabet=st.sampled_from(list(',sf012.\n-einaSNxtPob"')), max_size=60),
)
def test_any_csv_text_loads_or_is_one_library_error(header: str, text: str) -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.csv"
        p.write_text(header + text)
        try:
            load_any(p)
        except SaveOddError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(str(p))
