"""The one bounded reader: devices, FIFOs, directories and oversized files are one line."""

from __future__ import annotations

import gzip
import os
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from save_odd.errors import SaveOddError, ScgFormatError
from save_odd.io.bounded import gunzip, open_regular, read_bytes, regular_file
from save_odd.io.json_input import read_json_file
from save_odd.io.text import read_text


def bounded(fn: Callable[[], Any], seconds: float = 10.0) -> Any:
    """Run ``fn`` in a thread; fail (instead of hanging the suite) if it blocks."""
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:
            box["error"] = exc

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), "the reader blocked"
    if "error" in box:
        raise box["error"]
    return box.get("value")


def fifo(tmp_path: Path, name: str = "pipe") -> Path:
    path = tmp_path / name
    os.mkfifo(path)
    return path


def test_reads_a_regular_file(tmp_path: Path) -> None:
    f = tmp_path / "a.txt"
    f.write_bytes(b"hello")
    assert read_bytes(f) == b"hello"
    assert regular_file(f) == 5
    with open_regular(f) as fh:
        assert fh.read() == b"hello"


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda d: Path("/dev/zero"),
            r"/dev/zero: cannot read model: it is a character device, not a",
        ),
        (lambda d: Path("/dev/null"), r"model: it is a character device"),
        (lambda d: d, r"model: it is a directory, not a regular file"),
        (lambda d: fifo(d), r"pipe: cannot read model: it is a FIFO, not a regular file"),
        (lambda d: d / "missing", r"missing: cannot read model \(No such file"),
    ],
)
def test_refuses_what_is_no_regular_file(
    tmp_path: Path, make: Callable[[Path], Path], message: str
) -> None:
    path = make(tmp_path)
    with pytest.raises(ScgFormatError, match=message) as info:
        bounded(lambda: read_bytes(path, what="model", error=ScgFormatError))
    assert "\n" not in str(info.value)


def test_follows_a_link_to_a_device(tmp_path: Path) -> None:
    link = tmp_path / "metrics.json"
    link.symlink_to("/dev/zero")
    message = r"metrics\.json: cannot read JSON file: it is a character device"
    with pytest.raises(SaveOddError, match=message):
        bounded(lambda: read_json_file(link))


def test_a_fifo_with_a_writer_waiting_does_not_block(tmp_path: Path) -> None:
    path = fifo(tmp_path)
    with pytest.raises(SaveOddError, match="is a FIFO"):
        bounded(lambda: read_text(path, what="ODD file"))
    with pytest.raises(SaveOddError, match="is a FIFO"):
        bounded(lambda: open_regular(path))


def test_refuses_a_file_larger_than_its_limit(tmp_path: Path) -> None:
    f = tmp_path / "big.yaml"
    f.write_bytes(b"x" * 2049)
    with pytest.raises(SaveOddError, match=r"big\.yaml: ODD file is 2\.0 KiB, more than the limit"):
        read_text(f, what="ODD file", limit=2048)
    assert read_text(f, limit=4096) == "x" * 2049


def test_config_files_are_limited_by_default(tmp_path: Path) -> None:
    f = tmp_path / "huge.json"
    with f.open("wb") as fh:  # sparse: 17 MiB of size, no disk
        fh.truncate(17 * 1024 * 1024)
    with pytest.raises(SaveOddError, match=r"17\.0 MiB, more than the limit of 16\.0 MiB"):
        read_json_file(f)


def test_gunzip_is_bounded() -> None:
    bomb = gzip.compress(b"\0" * (1 << 20))
    with pytest.raises(SaveOddError, match=r"t\.gz: AIS file expands to more than the limit"):
        gunzip(bomb, source="t.gz", what="AIS file", limit=1000)
    assert gunzip(bomb, source="t.gz", limit=1 << 20) == b"\0" * (1 << 20)
    two = gzip.compress(b"ab") + gzip.compress(b"cd")
    assert gunzip(two, source="t.gz") == b"abcd"
    with pytest.raises(SaveOddError, match="not a readable gzip file"):
        gunzip(b"\x1f\x8bgarbage", source="t.gz")
    with pytest.raises(SaveOddError, match="ends early"):
        gunzip(bomb[:20], source="t.gz")
