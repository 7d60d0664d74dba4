from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from save_odd.cli.app import run_app


def test_situations_json(maritime_odd_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_app(["situations", str(maritime_odd_path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["situations"]) == 17 and out["situations"][5]["id"] == "s6"


def test_learn_and_show(
    tmp_path: Path, maritime_odd_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    traces = tmp_path / "t.csv"
    pd.DataFrame(
        {
            "episode": [0, 0, 0],
            "step": [0, 1, 2],
            "count_a": [0, 1, 1],
            "count_b": [1, 1, 1],
            "ttc_s": [500, 50, 20],
            "failure": ["", "", "f1"],
        }
    ).to_csv(traces, index=False)
    out = tmp_path / "scg.json"
    assert (
        run_app(
            [
                "learn",
                str(maritime_odd_path),
                str(traces),
                "-o",
                str(out),
                "--estimator",
                "mle",
                "--json",
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["observed_transitions"] == 3 and summary["failures_observed"] == 1
    assert run_app(["show", str(out), "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    row = next(r for r in shown["rows"] if r["id"] == "s8")  # low, low, short
    assert row["top"] == [{"to": "s8", "p": 0.5}, {"to": "f1", "p": 0.5}]


@pytest.mark.parametrize(
    "argv",
    [
        ["situations", "missing.yaml"],
        ["learn", "examples/maritime/odd.yaml", "missing.csv", "-o", "x.json"],
        ["learn", "examples/maritime/odd.yaml", "missing.csv", "-o", "x.json", "--estimator", "x"],
        ["show", "missing.json"],
    ],
)
def test_bad_input_is_one_line_exit_2(
    argv: list[str], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(Path(__file__).resolve().parents[2])
    assert run_app(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "Traceback" not in err
    assert len(err.splitlines()) == 1


def test_bad_trace_row_from_cli(
    tmp_path: Path, maritime_odd_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    traces = tmp_path / "t.csv"
    traces.write_text("episode,step,situation,failure\n0,0,s1,\n0,1,s99,\n")
    assert run_app(["learn", str(maritime_odd_path), str(traces), "-o", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "line 3: unknown situation 's99'" in err.replace("\n", "")


def test_learn_with_prior(
    tmp_path: Path, maritime_odd_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    traces = tmp_path / "t.csv"
    pd.DataFrame(
        {
            "episode": [0, 0],
            "step": [0, 1],
            "count_a": [0, 0],
            "count_b": [1, 1],
            "ttc_s": [500, 500],
            "failure": ["", "f1"],
        }
    ).to_csv(traces, index=False)
    first, second = tmp_path / "a.json", tmp_path / "b.json"
    assert run_app(["learn", str(maritime_odd_path), str(traces), "-o", str(first)]) == 0
    assert (
        run_app(
            [
                "learn",
                str(maritime_odd_path),
                str(traces),
                "-o",
                str(second),
                "--prior",
                str(first),
                "--prior-weight",
                "5",
            ]
        )
        == 0
    )
    capsys.readouterr()
    from save_odd import AugmentedSCG

    a, b = AugmentedSCG.load(first), AugmentedSCG.load(second)
    i, f1 = a.index("s3"), a.index("f1")  # s3: none, low, long
    # posterior mean (c + 5 * prior) / (n + 5)
    assert b.dense_matrix()[i, f1] == pytest.approx((1 + 5 * a.dense_matrix()[i, f1]) / (2 + 5))
