from __future__ import annotations

import codecs
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.errors import OddSpecError, SaveOddError
from save_odd.io.text import decode_text, read_text


def test_utf8_with_and_without_bom(tmp_path: Path) -> None:
    plain, marked = tmp_path / "a.txt", tmp_path / "b.txt"
    plain.write_bytes("größe: 1\n".encode())
    marked.write_bytes(codecs.BOM_UTF8 + "größe: 1\n".encode())
    assert read_text(plain) == read_text(marked) == "größe: 1\n"


@pytest.mark.parametrize(
    ("data", "offset", "line"),
    [
        (b"\xff\xfeh\x00i\x00", 0, 1),  # UTF-16 is not accepted outside YAML
        (b"name: x\nvalue: caf\xe9\n", 18, 2),  # Latin-1
        (b"ok\nok\n\x80", 6, 3),
        (b"\xef\xbb\xbfab\xff", 5, 1),  # offsets count the byte-order mark
    ],
)
def test_not_utf8_names_file_line_and_offset(
    tmp_path: Path, data: bytes, offset: int, line: int
) -> None:
    path = tmp_path / "in.txt"
    path.write_bytes(data)
    with pytest.raises(OddSpecError) as info:
        read_text(path, what="ODD file", error=OddSpecError)
    message = str(info.value)
    assert message.startswith(f"{path}, line {line}: ODD file is not UTF-8 text")
    assert f"at offset {offset}" in message and "\n" not in message


@pytest.mark.parametrize("encoding", ["utf-16-le", "utf-16-be", "utf-32-le", "utf-32-be", "utf-8"])
def test_yaml_accepts_byte_order_marked_utf16_and_utf32(encoding: str) -> None:
    bom = {
        "utf-16-le": codecs.BOM_UTF16_LE,
        "utf-16-be": codecs.BOM_UTF16_BE,
        "utf-32-le": codecs.BOM_UTF32_LE,
        "utf-32-be": codecs.BOM_UTF32_BE,
        "utf-8": codecs.BOM_UTF8,
    }[encoding]
    data = bom + "name: Größe\n".encode(encoding)
    assert decode_text(data, source="x", utf16_32=True) == "name: Größe\n"


def test_unreadable_file_is_one_line(tmp_path: Path) -> None:
    with pytest.raises(SaveOddError, match=r"missing\.txt: cannot read bounds file \("):
        read_text(tmp_path / "missing.txt", what="bounds file")
    with pytest.raises(SaveOddError, match="cannot read"):
        read_text(tmp_path)  # a folder


@settings(deadline=None, max_examples=200)
@given(st.binary(max_size=64))
def test_any_bytes_decode_or_raise_the_library_error(data: bytes) -> None:
    try:
        text = decode_text(data, source="f", utf16_32=True)
    except SaveOddError as exc:
        assert "\n" not in str(exc) and str(exc).startswith("f, line ")
    else:
        assert isinstance(text, str)
