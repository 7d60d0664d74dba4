from __future__ import annotations

import codecs
import itertools
from pathlib import Path

import pytest

from save_odd.errors import OddSpecError, SaveOddError, ScenarioError
from save_odd.io.yaml_lines import (
    MAX_YAML_ALIASES,
    MAX_YAML_DEPTH,
    load_located_yaml,
    read_located_yaml,
)

# A few hundred bytes: nine levels of nine aliases, 9^9 strings once expanded.
BOMB = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + "".join(
    f"{b}: &{b} [{','.join(['*' + a] * 9)}]\n" for a, b in itertools.pairwise("abcdefghi")
)


def test_the_alias_bomb_is_refused_quickly() -> None:
    assert len(BOMB) < 400 and BOMB.count("*") < MAX_YAML_ALIASES
    with pytest.raises(OddSpecError, match=r"^odd\.yaml, line \d+: aliases expand the document"):
        load_located_yaml(BOMB, source="odd.yaml", error=OddSpecError)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            "a: &x 1\nb: [" + ", ".join(["*x"] * (MAX_YAML_ALIASES + 1)) + "]\n",
            rf"^f, line 2: more than {MAX_YAML_ALIASES} aliases \(\*name\), the limit$",
        ),
        ("[" * 50_000, rf"^f, line 1: nested deeper than the limit of {MAX_YAML_DEPTH}$"),
        ("- " * (MAX_YAML_DEPTH + 1) + "x\n", rf"nested deeper than the limit of {MAX_YAML_DEPTH}"),
        (
            "a: &x " + "[" * 40 + "]" * 40 + "\nb: " + "[" * 30 + "*x" + "]" * 30 + "\n",
            rf"^f, line 1: aliases nest the document deeper than the limit of {MAX_YAML_DEPTH}$",
        ),
        ("a: &x [*x]\n", r"^f, line 1: an alias refers to a node that contains it$"),
        ("a: 1\nb: 2\na: 3\n", r"^f, line 3, a: key given twice$"),
        ("a: *nowhere\n", r"^f, line 1: not valid YAML at column 4 \(found undefined alias"),
        (
            "name: t\nattributes:\n  - name: d\n   values: [a]\n",
            r"^f, line 4: not valid YAML at column 4 \(expected <block end>, but found",
        ),
        ("a: \x07\n", r"^f, character 4: not valid YAML \(special characters"),
    ],
)
def test_bad_yaml_is_one_line(text: str, expected: str) -> None:
    with pytest.raises(ScenarioError, match=expected) as info:
        load_located_yaml(text, source="f", error=ScenarioError)
    assert "\n" not in str(info.value)


def test_lines_are_recorded_and_small_aliases_work() -> None:
    located = load_located_yaml("a: &v [1, 2]\nb:\n  c: *v\n")
    assert located.data == {"a": [1, 2], "b": {"c": [1, 2]}}
    assert located.line_of(("b", "c")) == 3 and located.line_of(("a", 1)) == 1


def test_read_located_yaml_accepts_utf16_with_bom(tmp_path: Path) -> None:
    path = tmp_path / "x.yaml"
    path.write_bytes(codecs.BOM_UTF16_LE + "a: größe\n".encode("utf-16-le"))
    assert read_located_yaml(path).data == {"a": "größe"}


def test_read_located_yaml_rejects_latin1(tmp_path: Path) -> None:
    path = tmp_path / "x.yaml"
    path.write_bytes(b"a: gr\xf6\xdfe\n")
    with pytest.raises(SaveOddError, match=r"x\.yaml, line 1: ODD file is not UTF-8 text"):
        read_located_yaml(path, what="ODD file")
