"""The one reader of user files: regular files only, and never more than a stated limit.

Every file SAVE-ODD reads goes through here, so a symbolic link to ``/dev/zero``, a FIFO
nobody writes to or a file larger than its kind allows is one line naming the file and the
limit, before a byte is read (and without blocking: the type is checked before opening, and
again on the opened descriptor, which is opened non-blocking).

Limits are by kind of file, not by caller: a configuration (ODD, scenario, properties, token,
campaign and run folder JSON) is small; a model, AIS log or whole trace table may be large;
images embedded in a report sit in between. Streaming readers (trace batches, ``.npz``
members) bound their own memory and only need :func:`regular_file`.
"""

from __future__ import annotations

import os
import stat
import zlib
from pathlib import Path
from typing import BinaryIO

from save_odd.errors import SaveOddError
from save_odd.io.memory import format_bytes

__all__ = [
    "CONFIG_LIMIT",
    "DATA_LIMIT",
    "IMAGE_LIMIT",
    "gunzip",
    "open_regular",
    "read_bytes",
    "regular_file",
]

CONFIG_LIMIT = 16 * 1024 * 1024
"""Largest configuration file read (ODD, scenario, properties, token, campaign and run JSON):
ours are kilobytes; 16 MiB leaves room for a generated ODD of thousands of values."""

DATA_LIMIT = 2 * 1024 * 1024 * 1024
"""Largest data file read whole (a model, an AIS log, a trace table): a JSON or CSV file of
2 GiB already expands to several times that in memory as Python objects or a DataFrame."""

IMAGE_LIMIT = 32 * 1024 * 1024
"""Largest image embedded in a report (our figures are about 100 KiB)."""

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISSOCK, "a socket"),
)


def _kind(mode: int) -> str:
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def _check(
    path: Path, st: os.stat_result, what: str, limit: int | None, error: type[SaveOddError]
) -> int:
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path}: cannot read {what}: it is {_kind(st.st_mode)}, not a regular file")
    if limit is not None and st.st_size > limit:
        raise error(
            f"{path}: {what} is {format_bytes(st.st_size)}, more than the limit of "
            f"{format_bytes(limit)}"
        )
    return int(st.st_size)


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def regular_file(
    path: str | Path,
    *,
    what: str = "file",
    limit: int | None = None,
    error: type[SaveOddError] = SaveOddError,
) -> int:
    """Check, without opening it, that ``path`` is a regular file of at most ``limit`` bytes.

    Symbolic links are followed (a link to a device is refused as the device).

    Args:
        path: The file.
        what: What the file is (``ODD file``, ``trace file``), as named in messages.
        limit: Most bytes allowed; None for streaming readers that bound their own memory.
        error: The exception raised.

    Returns:
        The file's size in bytes.

    Raises:
        SaveOddError: (of class ``error``) It is missing, not a regular file or too large.
    """
    p = Path(path)
    try:
        st = p.stat()
    except OSError as exc:
        raise error(f"{p}: cannot read {what} ({_reason(exc)})") from None
    return _check(p, st, what, limit, error)


def open_regular(
    path: str | Path,
    *,
    what: str = "file",
    limit: int | None = CONFIG_LIMIT,
    error: type[SaveOddError] = SaveOddError,
) -> BinaryIO:
    """Open a regular file of at most ``limit`` bytes for binary reading.

    The type is checked before opening and again on the open descriptor (opened
    non-blocking, so a FIFO swapped in between cannot block).

    Raises:
        SaveOddError: (of class ``error``) It is missing, not a regular file or too large.
    """
    p = Path(path)
    regular_file(p, what=what, limit=limit, error=error)
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise error(f"{p}: cannot read {what} ({_reason(exc)})") from None
    try:
        _check(p, os.fstat(fd), what, limit, error)
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return os.fdopen(fd, "rb")


def read_bytes(
    path: str | Path,
    *,
    what: str = "file",
    limit: int = CONFIG_LIMIT,
    error: type[SaveOddError] = SaveOddError,
) -> bytes:
    """All bytes of a regular file of at most ``limit`` bytes.

    At most ``limit + 1`` bytes are read, so a file that grows while read is refused too.

    Args:
        path: The file.
        what: What the file is, as named in messages.
        limit: Most bytes allowed (:data:`CONFIG_LIMIT`, :data:`DATA_LIMIT`, :data:`IMAGE_LIMIT`).
        error: The exception raised.

    Returns:
        The file's bytes.

    Raises:
        SaveOddError: (of class ``error``) It is missing, unreadable, not a regular file or
            larger than ``limit``.

    Example:
        >>> import tempfile
        >>> with tempfile.NamedTemporaryFile() as f:
        ...     _ = f.write(b"abc"); f.flush()
        ...     read_bytes(f.name)
        b'abc'
    """
    p = Path(path)
    with open_regular(p, what=what, limit=limit, error=error) as fh:
        try:
            data = fh.read(limit + 1)
        except OSError as exc:
            raise error(f"{p}: cannot read {what} ({_reason(exc)})") from None
    if len(data) > limit:
        raise error(f"{p}: {what} is more than the limit of {format_bytes(limit)}")
    return data


def gunzip(
    data: bytes,
    *,
    source: str | Path,
    what: str = "file",
    limit: int = DATA_LIMIT,
    error: type[SaveOddError] = SaveOddError,
) -> bytes:
    """Decompress gzip ``data`` (all members) to at most ``limit`` bytes.

    A gzip bomb stops at the limit instead of filling memory.

    Raises:
        SaveOddError: (of class ``error``) It is not gzip or expands past ``limit``.
    """
    out: list[bytes] = []
    size = 0
    rest = data
    try:
        while rest:
            inflater = zlib.decompressobj(wbits=16 + zlib.MAX_WBITS)
            chunk = inflater.decompress(rest, limit + 1 - size)
            size += len(chunk)
            out.append(chunk)
            if size > limit or inflater.unconsumed_tail:
                raise error(
                    f"{source}: {what} expands to more than the limit of {format_bytes(limit)}"
                )
            if not inflater.eof:
                raise error(f"{source}: not a readable gzip file (it ends early)")
            rest = inflater.unused_data.lstrip(b"\0")
    except zlib.error as exc:
        raise error(f"{source}: not a readable gzip file ({exc})") from None
    return b"".join(out)
