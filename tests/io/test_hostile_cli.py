"""The issue's hostile inputs through the CLI: exit 2 and one line naming the file, no crash."""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from save_odd import AugmentedSCG
from save_odd.cli.app import run_app
from save_odd.scg.formats import scg_to_dict

PROP = 'P<0.99 [ F<=5 "f1" ]'
BOMB = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + "".join(
    f"{b}: &{b} [{','.join(['*' + a] * 9)}]\n" for a, b in zip("abcdefgh", "bcdefghi", strict=True)
)
ODD_YAML = "name: t\nattributes:\n  - name: ttc\n    values: [short, long]\nfailures: [f1]\n"


def model_json(edit: Callable[[dict[str, Any]], None] | None = None) -> str:
    P = np.array([[0.5, 0.499, 0.001], [0.0, 0.9, 0.1], [0.0, 0.0, 1.0]])
    data = scg_to_dict(AugmentedSCG.from_matrix(P, states=["s1", "s2", "f1"], failures=["f1"]))
    rows, cols = np.nonzero(P)
    data["matrix"] = {
        "csr": {
            "indptr": [0, *np.cumsum(np.bincount(rows, minlength=3)).tolist()],
            "indices": cols.tolist(),
            "data": P[rows, cols].tolist(),
        }
    }
    if edit is not None:
        edit(data)
    return json.dumps(data)


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def edit(data: dict[str, Any]) -> None:
        *head, last = path.split(".")
        node: Any = data
        for key in head:
            node = node[int(key)] if isinstance(node, list) else node[key]
        node[int(last) if isinstance(node, list) else last] = value

    return edit


def _odd(data: dict[str, Any]) -> None:
    data["failures"] = ["ttc=short"]
    data["odd"] = {
        "name": "t",
        "attributes": [{"name": "ttc", "values": ["short", "long"]}],
        "failures": {"f9": ""},
    }


CASES: list[tuple[str, str | bytes, list[str], str]] = [
    ("m.json", model_json(_set("matrix.csr.indices.0", -1)), ["check"], r"indices\[0\]: -1 is"),
    ("m.json", model_json(_set("matrix.csr.indices.1", 3)), ["check"], r"indices\[1\]: 3 is not"),
    ("m.json", model_json(_set("matrix.csr.indptr.1", 9)), ["check"], r"indptr\[2\]: \d+ is less"),
    ("m.json", model_json(_set("matrix.csr.data.0", 1e400)), ["check"], r"inf is not a finite"),
    ("m.json", model_json(_set("sinks", ["s2"])), ["check"], r"sink 's2' is not absorbing"),
    ("m.json", model_json(_odd), ["check"], r"ODD attribute label|clash"),
    ("m.json", "[" * 50_000, ["check"], r"JSON nested 50000 levels deep"),
    ("m.json", b'{"format": "\xff"}', ["check"], r"line 1: SCG file is not UTF-8 text"),
    ("m.csv", ",f1,s0\nf1,0,0\ns0,1,inf\n", ["check"], r"line 3, column 's0': count 'inf'"),
    ("m.csv", ",f1,s0\nf1,0,0\ns0,1e308,1e308\n", ["check"], r"line 3: the counts of row 's0'"),
    ("m.csv", ",f1,s0\nf1,0,0\ns0,1,-1\n", ["check"], r"count '-1' must be finite and >= 0"),
    ("m.csv", ",f1,s0,s0\nf1,0,0,0\ns0,1,1,1\n", ["check"], r"line 1: state 's0' is given twice"),
    ("m.csv", ",f1,s0\nf1,0,0\ns0,1,\xe91\n".encode("latin-1"), ["check"], r"not UTF-8 text"),
    ("odd.yaml", BOMB, ["situations"], r"aliases expand the document past the limit"),
    ("odd.yaml", "name: " + "[" * 50_000, ["situations"], r"nested deeper than the limit of"),
    ("odd.yaml", "name: t\n  x: [\n", ["situations"], r"line 2: not valid YAML at column"),
    ("odd.yaml", b"name: caf\xe9\n", ["situations"], r"line 1: ODD file is not UTF-8 text"),
    ("s.yaml", BOMB, ["simulate"], r"aliases expand the document past the limit"),
    ("s.yaml", b"vessels: \xff\n", ["simulate"], r"line 1: scenario file is not UTF-8 text"),
]


@pytest.mark.parametrize(("name", "content", "command", "expected"), CASES)
def test_hostile_file_is_one_line_exit_2(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    name: str,
    content: str | bytes,
    command: list[str],
    expected: str,
) -> None:
    path = tmp_path / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content, encoding="utf-8")
    extra = ["-p", PROP] if command == ["check"] else []
    if command == ["simulate"]:
        extra = ["-o", str(tmp_path / "t.csv"), "--episodes", "1"]
    assert run_app([*command, str(path), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"error: {path}")
    assert re.search(expected, err), err


@pytest.mark.parametrize("option", ["--props", "--bounds"])
def test_props_and_bounds_files_must_be_utf8(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str
) -> None:
    scg = tmp_path / "m.json"
    scg.write_text(model_json())
    bad = tmp_path / "p.txt"
    bad.write_bytes(
        b"<0.99 // caf\xe9\n" if option == "--bounds" else b'P<0.99 [ F "f1" ] //\xe9\n'
    )
    argv = ["check", str(scg), option, str(bad)]
    if option == "--bounds":
        argv += ["-p", 'P=? [ F "f1" ]']
    assert run_app(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith(f"error: {bad}, line 1: ") and "file is not UTF-8 text" in err


def test_trace_steps_past_int64_and_bad_prior(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    odd = tmp_path / "odd.yaml"
    odd.write_text(ODD_YAML)
    traces = tmp_path / "t.csv"
    traces.write_text(f"episode,step,situation,failure\n0,0,s1,\n0,{2**63},s2,\n")
    assert run_app(["learn", str(odd), str(traces), "-o", str(tmp_path / "m.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{traces}, line 3: step {2**63} is out of range" in err
    traces.write_text("episode,step,situation,failure\n0,0,s1,\n0,1,s2,\n")
    prior = tmp_path / "prior.json"
    prior.write_text(model_json(_set("matrix.csr.indices.0", -1)))
    argv = ["learn", str(odd), str(traces), "-o", str(tmp_path / "m.json"), "--prior", str(prior)]
    assert run_app(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"error: {prior}, matrix.csr.indices[0]")
