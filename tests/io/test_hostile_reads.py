"""Issue 27, item 1: no reader follows a device, blocks on a FIFO or reads past its limit.

Every command that reads a file is run (in a child process, bounded in time) on a link to
``/dev/zero``, on a FIFO nobody writes to and, where the file is a configuration, on a file
past its size limit: each ends in one line naming the file, exit 2, within seconds.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from save_odd.errors import ServiceError
from save_odd.maritime.ais.sinks import read_token
from save_odd.service.auth import load_token

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "maritime"


def save_odd(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return subprocess.run(
        [sys.executable, "-c", "from save_odd.cli import main; main()", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=120,
        check=False,
    )


def hostile(kind: str, path: Path) -> Path:
    if kind == "device":
        path.symlink_to("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(path)
    else:
        with path.open("wb") as fh:  # sparse: size without disk
            fh.truncate(64 << 20)
    return path


def _scenario_with_odd(tmp: Path, odd: Path) -> Path:
    text = (EXAMPLES / "scenario.yaml").read_text()
    scenario = tmp / "scenario.yaml"
    scenario.write_text(text.replace("odd: odd.yaml", f"odd: {odd}", 1))
    return scenario


# (name, hostile file's name, arguments with {f} for the hostile file, what it is)
COMMANDS = [
    ("situations", "odd.yaml", ["situations", "{f}"], "ODD file"),
    ("check", "m.json", ["check", "{f}", "-p", 'P<0.5 [ F<=5 "f1" ]'], "SCG file"),
    ("design", "odd.yaml", ["design", "{s}", "--controllers", "1", "--episodes", "1"], "ODD file"),
    ("simulate", "s.yaml", ["simulate", "{f}", "-o", "t.csv", "--episodes", "1"], "scenario file"),
    ("learn", "t.csv", ["learn", str(EXAMPLES / "odd.yaml"), "{f}", "-o", "m.json"], "trace file"),
    (
        "ais",
        "a.csv",
        ["ais", "{f}", "--odd", str(EXAMPLES / "odd.yaml"), "-o", "t.csv"],
        "AIS file",
    ),
    ("properties", "p.txt", ["check", "{m}", "--props", "{f}"], "properties file"),
]


@pytest.mark.parametrize("kind", ["device", "fifo", "big"])
@pytest.mark.parametrize(("name", "file", "args", "what"), COMMANDS, ids=[c[0] for c in COMMANDS])
def test_every_reader_is_bounded(
    tmp_path: Path, kind: str, name: str, file: str, args: list[str], what: str
) -> None:
    if kind == "big" and what in ("SCG file", "trace file", "AIS file"):
        pytest.skip("data files may be large (DATA_LIMIT, 2 GiB); tested in test_bounded")
    target = hostile(kind, tmp_path / file)
    subs = {"{f}": str(target), "{s}": str(_scenario_with_odd(tmp_path, target)), "{m}": ""}
    if "{m}" in args:
        subs["{m}"] = str(_model(tmp_path))
    argv = [subs.get(a, a) for a in args]
    done = save_odd(*argv, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    line = done.stderr.strip()
    assert "\n" not in line and str(target) in line, done.stderr
    expect = {"device": "is a character device", "fifo": "is a FIFO", "big": "more than the limit"}
    assert expect[kind] in line and what in line, line


def _model(tmp: Path) -> Path:
    import numpy as np

    from save_odd import AugmentedSCG
    from save_odd.scg.formats import write_scg

    P = np.array([[0.9, 0.1], [0.0, 1.0]])
    path = tmp / "model.json"
    write_scg(AugmentedSCG.from_matrix(P, states=["s0", "f1"], failures=["f1"]), path)
    return path


@pytest.mark.parametrize("reader", [load_token, lambda p: read_token({}, p)])
def test_token_files(tmp_path: Path, reader: object) -> None:
    bad = tmp_path / "latin1"
    bad.write_bytes(b"caf\xe9\n")
    with pytest.raises(ServiceError, match=r"latin1, line 1: the token file is not UTF-8 text"):
        reader(bad)  # type: ignore[operator]
    for kind, message in (("device", "character device"), ("fifo", "a FIFO")):
        path = hostile(kind, tmp_path / kind)
        with pytest.raises(ServiceError, match=message):
            reader(path)  # type: ignore[operator]
    good = tmp_path / "good"
    good.write_text("s3cret\n")
    assert reader(good) == "s3cret"  # type: ignore[operator]


def test_serve_with_a_non_utf8_token_file_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "token"
    bad.write_bytes(b"\xff\xfe\x00token")
    deployment = str(EXAMPLES / "deployment.yaml")
    done = save_odd("serve", deployment, "--token-file", str(bad), cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "token file is not UTF-8 text" in done.stderr
