"""Damaged run folders: ``report`` refuses each in one line naming the file (exit 2), never
renders a negative count, a NaN or a garbage image, and never reads past a file's limit."""

from __future__ import annotations

import json
import os
import shutil
import struct
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from save_odd.cli.app import run_app

DATA = Path(__file__).parent / "data"


def tiny_png() -> bytes:
    """A valid 1 x 1 grey PNG."""

    def chunk(kind: bytes, body: bytes) -> bytes:
        return (
            struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
        )

    ihdr = struct.pack(">IIBBBBB", 1, 1, 8, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(b"\x00\x80"))
        + chunk(b"IEND", b"")
    )


def run_folder(root: Path) -> Path:
    """A real deploy run (metrics, timeline and its figure) beside a real RQ2 campaign."""
    run = root / "run"
    (run / "deploy").mkdir(parents=True)
    for name in ("metrics.json", "timeline.json"):
        shutil.copy(DATA / name, run / "deploy" / name)
    (run / "deploy" / "timeline.png").write_bytes(tiny_png())
    shutil.copy(DATA / "rq2.json", run / "rq2.json")
    return run


def report(run: Path, capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = run_app(["report", str(run)])
    return code, capsys.readouterr().err


def test_the_intact_folder_reports(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run = run_folder(tmp_path)
    code, err = report(run, capsys)
    assert code == 0, err
    html = (run / "report.html").read_text()
    assert "Does SAVE keep the ship safer?" in html and "Deployment timeline" in html


def _edit(name: str, change: Callable[[Any], Any]) -> Callable[[Path], Path]:
    def damage(run: Path) -> Path:
        path = next(p for p in sorted(run.rglob(name)))
        path.write_text(json.dumps(change(json.loads(path.read_text()))))
        return path

    return damage


def _raw(name: str, content: bytes) -> Callable[[Path], Path]:
    def damage(run: Path) -> Path:
        path = next(p for p in sorted(run.rglob(name)))
        path.write_bytes(content)
        return path

    return damage


def _link(name: str, target: str) -> Callable[[Path], Path]:
    def damage(run: Path) -> Path:
        path = next(p for p in sorted(run.rglob(name)))
        path.unlink()
        path.symlink_to(target)
        return path

    return damage


def _fifo(name: str) -> Callable[[Path], Path]:
    def damage(run: Path) -> Path:
        path = next(p for p in sorted(run.rglob(name)))
        path.unlink()
        os.mkfifo(path)
        return path

    return damage


def _set(*path: Any) -> Callable[[Any], Any]:
    """Set the field at ``path[:-1]`` to ``path[-1]``."""
    keys, value = path[:-1], path[-1]

    def change(data: Any) -> Any:
        node = data
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
        return data

    return change


def _extra_png(run: Path) -> Path:
    path = run / "garbage.png"
    path.write_bytes(b"<script>alert(1)</script>")
    return path


CASES: list[tuple[str, Callable[[Path], Path], str]] = [
    ("binary metrics", _raw("metrics.json", b"\x00\x9f\xff\x00PK"), r"is not UTF-8 text"),
    ("metrics a list", _edit("metrics.json", lambda d: [1, 2, 3]), r"expected an object, got list"),
    (
        "timeline {t: [1, 2]}",
        _edit("timeline.json", lambda d: {"t": [1, 2]}),
        r"'requirements' is missing",
    ),
    (
        "null intervals",
        _edit("rq2.json", _set("arms", "save", "ci95", [None, None])),
        r"arms\.save\.ci95: \[None, None\] is not an interval",
    ),
    ("empty arms", _edit("rq2.json", _set("arms", {})), r"arms: no arm"),
    (
        "empty arm",
        _edit("rq2.json", _set("arms", "save", {})),
        r"arms\.save: the field 'replicates' is missing",
    ),
    (
        "null difference",
        _edit("rq2.json", _set("difference", None)),
        r"difference: missing, with both baseline and save",
    ),
    ("f1 -5", _edit("metrics.json", _set("save", "f1", -5)), r"save\.f1: -5 is not a count"),
    (
        "rq2 f1 -7",
        _edit("rq2.json", _set("arms", "baseline", "f1", -7)),
        r"arms\.baseline\.f1: -7 is not a count",
    ),
    (
        "nan rate",
        _raw(
            "rq2.json", (DATA / "rq2.json").read_bytes().replace(b'"rate": 0.0', b'"rate": NaN', 1)
        ),
        r"rate: nan is not a finite number",
    ),
    (
        "infinite latency",
        _edit("metrics.json", _set("latency_ms", "p50", 1e400)),
        r"latency_ms\.p50: inf is not a finite",
    ),
    (
        "text time",
        _edit("timeline.json", _set("requirements", 0, "detected_s", "soon")),
        r"requirements\[0\]\.detected_s: 'soon' is not a finite number",
    ),
    (
        "negative time",
        _edit("timeline.json", _set("adaptations", 0, "t_s", -1)),
        r"adaptations\[0\]\.t_s: -1 is not a finite number >= 0",
    ),
    (
        "seed entry a number",
        _edit("timeline.json", _set("seeds", 0, 7)),
        r"seeds\[0\]: expected an object",
    ),
    ("p-value 2", _edit("rq2.json", _set("p_value", 2.0)), r"p_value: 2\.0 is not a probability"),
    (
        "deep rq2",
        _raw("rq2.json", b"[" * 100_000 + b"]" * 100_000),
        r"JSON nested 100000 levels deep",
    ),
    ("not JSON", _raw("timeline.json", b'{"requirements": ['), r"line 1: not valid JSON"),
    (
        "garbage figure",
        _raw("timeline.png", b"GIF89a not a png"),
        r"timeline\.png: not a PNG image",
    ),
    ("garbage picture", _extra_png, r"garbage\.png: not a PNG image"),
    (
        "metrics -> /dev/zero",
        _link("metrics.json", "/dev/zero"),
        r"metrics\.json: cannot read run file: it is a character device",
    ),
    (
        "figure -> /dev/zero",
        _link("timeline.png", "/dev/zero"),
        r"timeline\.png: cannot read image: it is a character device",
    ),
    ("metrics a FIFO", _fifo("metrics.json"), r"metrics\.json: cannot read run file: it is a FIFO"),
    (
        "rq2 a directory",
        lambda run: (
            _raw("rq2.json", b"")(run).unlink(),
            (run / "rq2.json").mkdir(),
            run / "rq2.json",
        )[2],
        r"rq2\.json: cannot read run file: it is a directory",
    ),
]


@pytest.mark.parametrize(("damage", "message"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_a_damaged_folder_is_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    damage: Callable[[Path], Path],
    message: str,
) -> None:
    run = run_folder(tmp_path)
    path = damage(run)
    code, err = report(run, capsys)
    assert code == 2, err
    assert err.count("\n") == 1, err
    assert err.startswith(f"error: {path}"), err
    assert __import__("re").search(message, err), err
    assert not (run / "report.html").exists()


def test_a_big_metrics_file_is_refused_by_its_size(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = run_folder(tmp_path)
    path = run / "deploy" / "metrics.json"
    with path.open("r+b") as fh:  # sparse: 1 GiB of size, no disk
        fh.truncate(1 << 30)
    code, err = report(run, capsys)
    assert code == 2 and "1.0 GiB, more than the limit of 16.0 MiB" in err, err
