"""Reading user files as text: UTF-8 only, and a bad byte is one line naming file and offset."""

from __future__ import annotations

import codecs
from pathlib import Path

from save_odd.errors import SaveOddError
from save_odd.io.bounded import CONFIG_LIMIT, read_bytes

__all__ = ["decode_text", "read_text"]

# Longest first: the UTF-32-LE mark begins with the UTF-16-LE one.
_YAML_BOMS = (
    (codecs.BOM_UTF32_LE, "utf-32"),
    (codecs.BOM_UTF32_BE, "utf-32"),
    (codecs.BOM_UTF16_LE, "utf-16"),
    (codecs.BOM_UTF16_BE, "utf-16"),
)


def decode_text(
    data: bytes,
    *,
    source: str,
    what: str = "file",
    error: type[SaveOddError] = SaveOddError,
    utf16_32: bool = False,
) -> str:
    """Decode a user file's bytes as UTF-8 (a leading UTF-8 byte-order mark is dropped).

    Args:
        data: The file's bytes.
        source: The file, as named in messages.
        what: What the file is (``ODD file``, ``properties file``), as named in messages.
        error: The exception raised for bytes that are not text.
        utf16_32: Accept UTF-16 and UTF-32 text that starts with its byte-order mark (YAML).

    Returns:
        The text.

    Raises:
        SaveOddError: (of class ``error``) The bytes are not UTF-8; the message names the
            byte offset and line of the first bad byte.
    """
    encoding, skip = "utf-8", len(codecs.BOM_UTF8) if data.startswith(codecs.BOM_UTF8) else 0
    if utf16_32 and not skip:
        encoding = next((enc for bom, enc in _YAML_BOMS if data.startswith(bom)), encoding)
    try:
        return data[skip:].decode(encoding)
    except UnicodeDecodeError as exc:
        at = exc.start + skip
        line = data[skip:at].decode(encoding, "replace").count("\n") + 1
        raise error(
            f"{source}, line {line}: {what} is not {encoding.upper()} text "
            f"(byte 0x{data[at : at + 1].hex()} at offset {at}: {exc.reason})"
        ) from None


def read_text(
    path: str | Path,
    *,
    what: str = "file",
    error: type[SaveOddError] = SaveOddError,
    utf16_32: bool = False,
    limit: int = CONFIG_LIMIT,
) -> str:
    """Read a user file as text; unreadable, unbounded or undecodable files are one-line errors.

    Args:
        path: The file.
        what: What the file is (``ODD file``, ``properties file``), as named in messages.
        error: The exception raised when the file cannot be read or decoded.
        utf16_32: Accept byte-order-marked UTF-16 and UTF-32 too (YAML allows them).
        limit: Most bytes read (see :mod:`save_odd.io.bounded`); a device, FIFO or larger
            file is refused before it is read.

    Returns:
        The text, with a leading byte-order mark removed.

    Raises:
        SaveOddError: (of class ``error``) The file cannot be read, is not a regular file,
            is larger than ``limit`` or is not text.
    """
    p = Path(path)
    data = read_bytes(p, what=what, limit=limit, error=error)
    return decode_text(data, source=str(p), what=what, error=error, utf16_32=utf16_32)
