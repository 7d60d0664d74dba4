"""Hostile ODD files: bombs, deep nesting, bad bytes and clashing names are one-line errors."""

from __future__ import annotations

import codecs
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd import ODD, OddSpecError
from save_odd.io.yaml_lines import MAX_YAML_DEPTH

GOOD = """\
name: t
attributes:
  - name: a
    values: [none, low, high]
  - name: ttc
    values: [short, long]
failures:
  f1: crash
"""

BOMB = (
    'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    "b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]\n"
    "d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]\ne: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]\n"
    "f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]\ng: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]\n"
    "h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]\ni: &i [*h,*h,*h,*h,*h,*h,*h,*h,*h]\n"
    "name: *i\n"
)


def write(tmp_path: Path, text: str | bytes) -> Path:
    p = tmp_path / "odd.yaml"
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8")
    return p


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (BOMB, r"line \d+: aliases expand the document past the limit of \d+ nodes"),
        ("name: " + "[" * 50_000, rf"line 1: nested deeper than the limit of {MAX_YAML_DEPTH}$"),
        (GOOD + "name: u\n", r"line 9, name: key given twice$"),
        (GOOD.replace("f1: crash", "ttc=short: crash"), r"failure name 'ttc=short' must be"),
        (GOOD.replace("f1: crash", "'a,b': crash"), r"failure name 'a,b' must be"),
        (GOOD.replace("  - name: ttc", "  - name: ttc\n values: x"), r"line 6: not valid YAML at"),
        (GOOD.encode("latin-1") + b"# \xe9\n", r"line 9: ODD file is not UTF-8 text \(byte 0xe9"),
    ],
)
def test_hostile_odd_is_one_line(tmp_path: Path, text: str | bytes, expected: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(OddSpecError, match=expected) as info:
        ODD.from_yaml(path)
    message = str(info.value)
    assert message.startswith(str(path)) and "\n" not in message


def test_syntax_error_names_file_line_and_column(tmp_path: Path) -> None:
    path = write(tmp_path, "name: t\nattributes:\n  - name: a\n   values: [x]\n")
    with pytest.raises(OddSpecError) as info:
        ODD.from_yaml(path)
    assert str(info.value).startswith(f"{path}, line 4: not valid YAML at column 4 (")


@pytest.mark.parametrize(
    "bom,encoding", [(codecs.BOM_UTF16_LE, "utf-16-le"), (codecs.BOM_UTF8, "utf-8")]
)
def test_byte_order_marked_odd_loads(tmp_path: Path, bom: bytes, encoding: str) -> None:
    odd = ODD.from_yaml(write(tmp_path, bom + GOOD.encode(encoding)))
    assert len(odd.situations) == 6


def test_from_yaml_string_errors_are_the_odd_error() -> None:
    with pytest.raises(OddSpecError, match=r"^<string>, line 2: not valid YAML at column 1 \("):
        ODD.from_yaml_string("name: [unclosed\n")


@settings(deadline=None, max_examples=300)
@given(
    st.text(
        alphabet=st.sampled_from(list("ab:-[]{}&*!|>'\"#%@`,? \n\t0.=\x00\x85\ufeff")), max_size=80
    )
)
def test_any_text_gives_an_odd_or_one_odd_error(text: str) -> None:
    try:
        ODD.from_yaml_string(GOOD + text)
    except OddSpecError as exc:
        assert "\n" not in str(exc)


@pytest.mark.parametrize(
    "extra",
    [
        "x: !!python/object:os.system {}\n",
        "x: !!binary '%%%'\n",
        "x: !!timestamp nope\n",
        "? [a]\n",
    ],
)
def test_unsafe_or_odd_tags_are_one_line(extra: str) -> None:
    with pytest.raises(OddSpecError) as info:
        ODD.from_yaml_string(GOOD + extra)
    assert "\n" not in str(info.value)
