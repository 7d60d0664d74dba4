"""Fuzz every file-reading command with corrupted valid inputs (hostile-input issue).

Each case starts from a valid file of the command, corrupts it (truncation, bytes, encodings,
nesting, numbers at the edges, index and count corruption) and runs the CLI in process. The
contract: exit 0 or 1 (a correct run), or exit 2 with exactly one line ``error: ...`` on stderr;
never exit 3 (a bug), never a traceback, never past :data:`TIME_LIMIT_S` (a SIGALRM ends it).
A crash of the process fails the whole run. Seeds are fixed (``derandomize``), so CI runs the
same :data:`CASES` cases every time.
"""

from __future__ import annotations

import contextlib
import gzip
import json
import re
import signal
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from save_odd.cli.app import run_app
from save_odd.scg import write_json
from save_odd.scg.synthetic import random_scg

ROOT = Path(__file__).resolve().parents[2]
ODD = ROOT / "examples" / "maritime" / "odd.yaml"
PAPER = ROOT / "src" / "save_odd" / "data" / "paper"
SCENARIO = ROOT / "examples" / "maritime" / "scenario.yaml"
AIS = ROOT / "data" / "ais" / "noaa-marinecadastre-2022-01-03-sample.csv.gz"
TIME_LIMIT_S = 30
EXAMPLES = 40
"""Hypothesis examples per target (fixed seed): the suite runs targets x EXAMPLES cases."""

EDGE_NUMBERS = (
    "inf",
    "-inf",
    ".inf",
    "nan",
    "1e308",
    "-1",
    "0",
    "-0.0",
    "1e-300",
    "9223372036854775808",
    "18446744073709551616",
    "1e30",
    "99999999999999999999999",
)


class TimeLimit(Exception):
    """A case ran past the time limit (a hang)."""


@contextlib.contextmanager
def time_limit(seconds: int) -> Iterator[None]:
    def on_alarm(signum: int, frame: object) -> None:
        raise TimeLimit(f"past {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def valid_scg_json(*, csr: bool = False) -> bytes:
    """A small SCG file; with ``csr`` its matrix is stored as CSR arrays (index corruption)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scg.json"
        write_json(random_scg(3, 6, density=0.5), path)
        data = json.loads(path.read_text(encoding="utf-8"))
    if csr:
        m = sp.csr_array(np.array(data["matrix"]["dense"]))
        data["matrix"] = {
            "csr": {
                "indptr": m.indptr.tolist(),
                "indices": m.indices.tolist(),
                "data": m.data.tolist(),
            }
        }
    return json.dumps(data).encode()


TRACES = (
    "episode,step,count_a,count_b,ttc_s,failure\n"
    + "".join(
        f"{e},{s},{(s * 3 + e) % 5},{s % 3},{(40 + 7 * s) % 120},"
        f"{'f1' if s == 9 and e % 2 else ''}\n"
        for e in range(4)
        for s in range(10)
    )
).encode()

TARGETS: dict[str, tuple[bytes, str, Callable[[Path], list[str]]]] = {
    "odd": (ODD.read_bytes(), ".yaml", lambda f: ["situations", str(f)]),
    "traces": (TRACES, ".csv", lambda f: ["learn", str(ODD), str(f), "-o", str(f) + ".json"]),
    "scg-json-check": (
        valid_scg_json(),
        ".json",
        lambda f: ["check", str(f), "-p", 'P<0.9 [ F<=5 "f1" ]'],
    ),
    "scg-csr-check": (
        valid_scg_json(csr=True),
        ".json",
        lambda f: ["check", str(f), "-p", 'P<0.9 [ F<=5 "f2" ]'],
    ),
    "scg-json-show": (valid_scg_json(), ".json", lambda f: ["show", str(f)]),
    "scg-json-synthesise": (
        valid_scg_json(),
        ".json",
        lambda f: ["synthesise", str(f), "-p", 'P<0.5 [ F<=5 "f1" ]', "--max-sinks", "2"],
    ),
    "authors-grid": (
        (PAPER / "coverageGrid.csv").read_bytes(),
        ".csv",
        lambda f: ["check", str(f), "-p", 'P<0.99 [ F<=50 "f1" ]'],
    ),
    "authors-counts": (
        (PAPER / "pre-deploy-counts-0.csv").read_bytes(),
        ".csv",
        lambda f: ["check", str(f), "--robust", "-p", 'P<0.95 [ F<=50 "f2" ]'],
    ),
    "props-file": (
        b'P<0.99 [ F<=50 "f1" ]\nP<0.95 [ F<=50 "f2" ]\n',
        ".pctl",
        lambda f: ["check", str(PAPER / "coverageGrid.csv"), "--props", str(f)],
    ),
}


def nmea_log() -> bytes:
    """Tag-block times, a Gatehouse wrapper and comments around real position reports."""
    from pyais.encode import encode_dict

    lines = ["# a recorded log"]
    for k in range(12):
        msg = {
            "type": 1,
            "mmsi": 366000001 + k % 3,
            "lat": 40.0 + 0.001 * k,
            "lon": -70.0 + 0.001 * (k % 3),
            "speed": 10.0,
            "course": 90.0,
        }
        sentence = str(encode_dict(msg, talker_id="AI")[0])
        lines.append(f"\\c:{1641168000 + 10 * k}*00\\{sentence}" if k % 2 else sentence)
        if not k % 2:
            lines.insert(-1, f"$PGHP,1,2022,01,03,00,00,{k:02d},000,,,,*00")
    return ("\n".join(lines) + "\n").encode()


def ais_csv() -> bytes:
    """The first rows of the MarineCadastre sample in data/ais."""
    with gzip.open(AIS, "rt", encoding="utf-8") as fh:
        return "".join(next(fh) for _ in range(80)).encode()


def quick_scenario() -> bytes:
    text = SCENARIO.read_text(encoding="utf-8")
    text = text.replace("odd: odd.yaml", f"odd: {ODD}").replace("horizon_s: 600", "horizon_s: 30")
    return text.encode()


TARGETS.update(
    {
        "property": (
            b'P<0.95 [ F<=50 "f2" ] ',
            ".txt",
            lambda f: [
                "check",
                str(PAPER / "coverageGrid.csv"),
                "-p",
                f.read_bytes().decode("utf-8", "replace").replace("\0", ""),
            ],
        ),
        "scenario": (
            quick_scenario(),
            ".yaml",
            lambda f: ["simulate", str(f), "--episodes", "1", "-o", str(f) + ".parquet"],
        ),
        "ais-csv": (
            ais_csv(),
            ".csv",
            lambda f: ["ais", str(f), "--odd", str(ODD), "-o", str(f) + ".parquet"],
        ),
        "nmea": (
            nmea_log(),
            ".nmea",
            lambda f: ["ais", str(f), "--odd", str(ODD), "-o", str(f) + ".parquet"],
        ),
    }
)
CASES = len(TARGETS) * EXAMPLES


def _numbers(text: str) -> list[re.Match[str]]:
    return list(re.finditer(r"-?\d+(\.\d+)?(e-?\d+)?", text))


@st.composite
def corrupted(draw: st.DrawFn, data: bytes) -> bytes:
    """One corruption of ``data``."""
    kind = draw(
        st.sampled_from(
            ["truncate", "bytes", "utf16", "latin1", "number", "nest", "swap", "empty", "dup"]
        )
    )
    n = len(data)
    if kind == "truncate":
        return data[: draw(st.integers(0, max(n - 1, 0)))]
    if kind == "bytes":
        at = draw(st.integers(0, n))
        return data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]
    if kind == "utf16":
        return data.decode("utf-8").encode("utf-16-le")
    if kind == "latin1":
        return data.replace(b"e", b"\xe9", 1)
    if kind == "empty":
        return b""
    text = data.decode("utf-8")
    if kind == "number":
        spots = _numbers(text)
        if not spots:
            return data
        m = draw(st.sampled_from(spots))
        edge = draw(st.sampled_from(EDGE_NUMBERS))
        return (text[: m.start()] + edge + text[m.end() :]).encode()
    if kind == "nest":
        depth = draw(st.sampled_from([200, 5000, 60000]))
        opener = draw(st.sampled_from(["[", "{", "(", "- "]))
        at = draw(st.integers(0, len(text)))
        return (text[:at] + opener * depth + text[at:]).encode()
    lines = text.splitlines(keepends=True)
    if len(lines) < 2:
        return data
    i = draw(st.integers(0, len(lines) - 1))
    j = draw(st.integers(0, len(lines) - 1))
    if kind == "swap":
        lines[i], lines[j] = lines[j], lines[i]
    else:  # dup
        lines.insert(j, lines[i])
    return "".join(lines).encode()


def run_case(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    capsys.readouterr()
    with time_limit(TIME_LIMIT_S):
        code = run_app(argv)
    return code, capsys.readouterr().err


def assert_contract(code: int, err: str, what: Any) -> None:
    assert code in (0, 1, 2), f"exit {code} for {what}: {err!r}"
    assert "Traceback" not in err, f"traceback for {what}"
    if code == 2:
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1, f"not one line for {what}: {err!r}"
        assert lines[0].startswith("error: "), f"not an error line for {what}: {err!r}"


@pytest.mark.parametrize("target", sorted(TARGETS))
def test_fuzz_command(target: str, capsys: pytest.CaptureFixture[str]) -> None:
    data, suffix, argv_of = TARGETS[target]

    @settings(
        max_examples=EXAMPLES,
        derandomize=True,
        database=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )
    @given(corrupted(data))
    def case(blob: bytes) -> None:
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"input{suffix}"
            path.write_bytes(blob)
            code, err = run_case(argv_of(path), capsys)
        assert_contract(code, err, (target, blob[:200]))

    case()


def test_valid_inputs_succeed(capsys: pytest.CaptureFixture[str]) -> None:
    """The fuzz seeds themselves are valid: each command succeeds on them (exit 0 or 1)."""
    for target, (data, suffix, argv_of) in TARGETS.items():
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"input{suffix}"
            path.write_bytes(data)
            code, err = run_case(argv_of(path), capsys)
        assert code in (0, 1), f"{target}: exit {code}: {err}"


def test_case_count_is_what_the_docs_report() -> None:
    inputs = (ROOT / "docs" / "inputs.md").read_text(encoding="utf-8")
    assert f"{CASES} fuzz cases" in inputs
