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


def _few_traces(path: Path) -> Path:
    """Three rows out of one situation and many out of another: alpha |S| = 19 > 2."""
    rows = {"episode": [], "step": [], "count_a": [], "count_b": [], "ttc_s": [], "failure": []}
    for step in range(3):
        for key, value in zip(rows, [0, step, 0, 1, 500, ""], strict=True):
            rows[key].append(value)
    for step in range(40):
        for key, value in zip(rows, [1, step, 2, 2, 500, ""], strict=True):
            rows[key].append(value)
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


@pytest.mark.parametrize("support", ["all", "observed", "possible"])
def test_learn_with_a_prior_support_warns_of_prior_dominated_rows(
    tmp_path: Path, maritime_odd_path: Path, capsys: pytest.CaptureFixture[str], support: str
) -> None:
    traces = _few_traces(tmp_path / "t.csv")
    out = tmp_path / "scg.json"
    argv = ["learn", str(maritime_odd_path), str(traces), "-o", str(out)]
    assert run_app([*argv, "--prior-support", support]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    warnings = [line for line in lines if line.startswith("warning:")]
    if support == "all":  # 19 states of pseudo-count 1 against 2 transitions out of s3
        assert len(warnings) == 1
        assert "the prior outweighs the data in 1 of 17 situations (s3)" in warnings[0]
        assert "--prior-support all" in warnings[0]
    else:  # observed: alpha on s3 and the two failures, 3 > 2; possible: any change, 19
        assert len(warnings) == 1 and "(s3)" in warnings[0]
    assert run_app([*argv, "--prior-support", support, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["prior_support"] == support and summary["prior_dominated"] == 1


def test_show_warns_of_prior_dominated_rows(
    tmp_path: Path, maritime_odd_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    traces = _few_traces(tmp_path / "t.csv")
    out = tmp_path / "scg.json"
    assert run_app(["learn", str(maritime_odd_path), str(traces), "-o", str(out), "--json"]) == 0
    capsys.readouterr()
    assert run_app(["show", str(out)]) == 0
    shown = capsys.readouterr().out
    warnings = [line for line in shown.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and "1 of 17 situations (s3)" in warnings[0]
    assert (
        run_app(["learn", str(maritime_odd_path), str(traces), "-o", str(out), "--alpha", "0.01"])
        == 0
    )
    assert "warning:" not in capsys.readouterr().out


def test_learn_rejects_an_unknown_prior_support(
    tmp_path: Path, maritime_odd_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    traces = _few_traces(tmp_path / "t.csv")
    argv = ["learn", str(maritime_odd_path), str(traces), "-o", str(tmp_path / "x.json")]
    assert run_app([*argv, "--prior-support", "near"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--prior-support must be one of all, possible, observed" in err
    assert run_app([*argv, "--estimator", "mle", "--prior-support", "observed"]) == 2
    assert "needs the bayes estimator" in capsys.readouterr().err
