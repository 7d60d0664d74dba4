from __future__ import annotations

from pathlib import Path

import pytest

from save_odd import ODD, OddSpecError

GOOD = """\
name: t
attributes:
  - name: a
    values: [none, low, high]
    bins: {observe: count_a, edges: [1, 4]}
  - name: ttc
    values: [short, long]
failures:
  f1: crash
"""


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "odd.yaml"
    p.write_text(text)
    return p


def test_good_spec_loads(tmp_path: Path) -> None:
    odd = ODD.from_yaml(write(tmp_path, GOOD))
    assert len(odd.situations) == 6
    assert odd.failures == ("f1",)


@pytest.mark.parametrize(
    ("replace", "by", "expected"),
    [
        ("edges: [1, 4]", "edges: [4, 1]", r"line 5, attributes\[0\]\.bins\.edges: .*increase"),
        ("edges: [1, 4]", "edges: [1]", r"line 3, attributes\[0\].*needs 2 edges"),
        ("values: [short, long]", "values: [short, short]", r"attributes\[1\].*listed twice"),
        ("name: t\n", "", r"line 1, name: Field required"),
        ("  f1: crash", "  s3: crash", r"clashes"),
        ("bins: {observe", "binz: {observe", r"line 5, attributes\[0\]\.binz: Extra inputs"),
        ("observe: count_a", "observe: a", r"attribute 'a': bins observe 'a', the name of an"),
        ("observe: count_a", "observe: ttc", r"bins observe 'ttc', the name of an attribute"),
    ],
)
def test_bad_spec_names_file_line_and_field(
    tmp_path: Path, replace: str, by: str, expected: str
) -> None:
    path = write(tmp_path, GOOD.replace(replace, by))
    with pytest.raises(OddSpecError, match=expected) as info:
        ODD.from_yaml(path)
    assert str(path) in str(info.value)


def test_exclude_unknown_value_is_named(tmp_path: Path) -> None:
    path = write(tmp_path, GOOD + "exclude:\n  - {a: medium}\n")
    with pytest.raises(OddSpecError, match=r"exclude\[0\]\.a = 'medium' is not one of"):
        ODD.from_yaml(path)


def test_invalid_yaml_names_line(tmp_path: Path) -> None:
    path = write(tmp_path, "name: [unclosed\nattributes: 3\n")
    with pytest.raises(OddSpecError, match=r"line \d+: not valid YAML"):
        ODD.from_yaml(path)


def test_missing_file() -> None:
    with pytest.raises(OddSpecError, match="cannot read ODD file"):
        ODD.from_yaml("/nonexistent/odd.yaml")


def test_everything_excluded_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(OddSpecError, match="every combination is excluded"):
        ODD.from_yaml(write(tmp_path, GOOD + "exclude:\n  - {ttc: short}\n  - {ttc: long}\n"))


def test_yes_no_values_stay_words(tmp_path: Path) -> None:
    text = GOOD.replace("values: [short, long]", "values: [on, off]")
    odd = ODD.from_yaml(write(tmp_path, text))
    assert odd.attributes[1].values == ("on", "off")
