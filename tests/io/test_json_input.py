from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.errors import ScgFormatError
from save_odd.io.json_input import MAX_JSON_DEPTH, json_depth, load_json, read_json_file


@pytest.mark.parametrize(
    ("text", "depth"),
    [("{}", 1), ("[[1], [2, [3]]]", 3), ('{"a": "[[[[[["}', 1), (r'["\"[[["]', 1), ("1", 0)],
)
def test_depth_ignores_brackets_in_strings(text: str, depth: int) -> None:
    assert json_depth(text) == depth


def test_deep_nesting_names_the_limit(tmp_path: Path) -> None:
    path = tmp_path / "deep.json"
    path.write_text("[" * 50_000 + "]" * 50_000)
    with pytest.raises(ScgFormatError) as info:
        read_json_file(path, error=ScgFormatError)
    assert str(info.value) == (
        f"{path}: JSON nested 50000 levels deep, more than the limit of {MAX_JSON_DEPTH}"
    )


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('{"a": 1,\n "b": }', r"^f, line 2: not valid JSON at column 7 \(Expecting value\)$"),
        ("", r"^f, line 1: not valid JSON at column 1"),
        ("[" * (MAX_JSON_DEPTH + 1), r"^f: JSON nested 65 levels deep"),
    ],
)
def test_bad_json_is_one_line(text: str, expected: str) -> None:
    with pytest.raises(ScgFormatError, match=expected):
        load_json(text, source="f", error=ScgFormatError)


@settings(deadline=None, max_examples=100)
@given(
    st.recursive(
        st.none() | st.booleans() | st.integers() | st.text(alphabet='[]{}"\\ab'),
        lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(), inner, max_size=3),
        max_leaves=20,
    )
)
def test_depth_matches_the_parsed_value(value: object) -> None:
    import json

    def depth(v: object) -> int:
        if isinstance(v, list):
            return 1 + max((depth(x) for x in v), default=0)
        if isinstance(v, dict):
            return 1 + max((depth(x) for x in v.values()), default=0)
        return 0

    text = json.dumps(value)
    assert json_depth(text) == depth(value)
    assert load_json(text, source="f") == value
