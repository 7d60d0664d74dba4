"""Hostile copies of the authors' results file: each bad line is one error naming it."""

from __future__ import annotations

from pathlib import Path

import pytest

from save_odd import SaveOddError
from save_odd.experiments import parse_authors_rq1, reproduce_authors

GOOD = "[f2]  0.0388  True  ['s2', 's3']\n[f2,f1]  0.0348  False  []\n"


def test_good_lines_parse(tmp_path: Path) -> None:
    path = tmp_path / "r.txt"
    path.write_text(GOOD)
    assert parse_authors_rq1(path) == [
        {"violated": ["f2"], "worst": 0.0388, "success": True, "sinks": ["s2", "s3"]},
        {"violated": ["f2", "f1"], "worst": 0.0348, "success": False, "sinks": []},
    ]


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ("[f2] 0.1 True", r"line 3: expected 4 fields, got 3"),
        ("f2 0.1 True []", r"line 3: violated properties 'f2' must look like"),
        ("[f2] x True []", r"line 3: worst value 'x' is not a number"),
        ("[f2] nan True []", r"line 3: worst value 'nan' is not finite"),
        ("[f2] 0.1 yes []", r"line 3: success 'yes' must be True or False"),
        ("[f2] 0.1 True 5", r"line 3: sinks '5' must be a list of situation names"),
        ("[f2] 0.1 True [1, 2]", r"line 3: sinks '\[1, 2\]' must be a list of situation"),
        ("[f2] 0.1 True __import__('os')", r"line 3: sinks .* are not a list literal"),
        ("[f2] 0.1 True " + "[" * 100_000, r"line 3: sinks .* are not a list literal"),
    ],
)
def test_bad_line_is_named(tmp_path: Path, line: str, expected: str) -> None:
    path = tmp_path / "r.txt"
    path.write_text(GOOD + line + "\n")
    with pytest.raises(SaveOddError, match=expected) as info:
        parse_authors_rq1(path)
    assert str(info.value).startswith(f"{path}, line 3: ")


def test_not_utf8_and_too_few_lines(tmp_path: Path) -> None:
    path = tmp_path / "rq1-authors-results.txt"
    path.write_bytes(GOOD.encode() + b"\xff\n")
    with pytest.raises(SaveOddError, match=r"line 3: authors' results file is not UTF-8 text"):
        parse_authors_rq1(path)
    path.write_text(GOOD)
    with pytest.raises(SaveOddError, match=r"expected 20 result lines \(one per variant\), got 2"):
        reproduce_authors(tmp_path)
