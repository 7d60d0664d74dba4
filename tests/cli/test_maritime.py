from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from save_odd.cli.app import run_app
from save_odd.maritime.domain import MARITIME
from save_odd.odd import ODD
from save_odd.scg import AugmentedSCG

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "maritime"
SCENARIO = EXAMPLES / "scenario.yaml"


@pytest.fixture
def quick_scenario(tmp_path: Path) -> Path:
    """The example scenario with a 2-minute horizon, as a file."""
    text = SCENARIO.read_text(encoding="utf-8")
    text = text.replace("horizon_s: 600", "horizon_s: 120")
    text = text.replace("odd: odd.yaml", f"odd: {SCENARIO.parent / 'odd.yaml'}")
    path = tmp_path / "quick.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_simulate_writes_learnable_traces(
    quick_scenario: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "traces.parquet"
    argv = ["simulate", str(quick_scenario), "--controller", "0.5,0.5,2", "--episodes", "20",
            "--seed", "3", "-o", str(out), "--perturb", "speedup:1.5@60", "--json"]  # fmt: skip
    assert run_app(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["rows"] == 20 * 120 and summary["perturbations"] == ["speedup:1.5@60"]
    frame = pd.read_parquet(out)
    assert list(frame.columns) == [
        *("episode", "step", "count_a", "count_b", "ttc_s", "closing_kn", "giveway_ok", "failure")
    ]
    AugmentedSCG.from_traces(ODD.from_yaml(SCENARIO.parent / "odd.yaml"), out)
    # same seed, same file
    out2 = tmp_path / "again.parquet"
    assert run_app([*argv[:-3], "-o", str(out2), *argv[-3:]]) == 0
    capsys.readouterr()
    pd.testing.assert_frame_equal(frame, pd.read_parquet(out2))


def test_simulate_bad_inputs_exit_2(quick_scenario: Path, tmp_path: Path) -> None:
    out = str(tmp_path / "t.parquet")
    assert run_app(["simulate", str(quick_scenario), "--perturb", "warp:2@1", "-o", out]) == 2
    assert run_app(["simulate", str(quick_scenario), "--controller", "1,2", "-o", out]) == 2
    assert run_app(["simulate", str(tmp_path / "none.yaml"), "-o", out]) == 2


def test_design_report(
    quick_scenario: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "designs"
    argv = ["design", str(quick_scenario), "--controllers", "3", "--seed", "0",
            "--episodes", "16", "-o", str(out), "--json"]  # fmt: skip
    assert run_app(argv) == 0
    report = json.loads(capsys.readouterr().out)
    assert len(report["designs"]) == 3 and len(report["situations"]) == 17
    for d in report["designs"]:
        assert 0 <= d["w_a"] <= 3 and 0 <= d["w_b"] <= 3 and 0 <= d["w_goal"] <= 3
        assert sorted(d["by_risk"]) == sorted(report["situations"])
        assert d["safe"] == (not d["violated"])
        scg = AugmentedSCG.load(out / d["scg"])
        assert scg.n_situations == 17
    assert report["safe_designs"] == [d["index"] for d in report["designs"] if d["safe"]]
    assert json.loads((out / "report.json").read_text()) == report
    assert "| # | w_a" in (out / "report.md").read_text()
    # a strict property makes some design unsafe
    strict = ["design", str(quick_scenario), "--controllers", "2", "--episodes", "16",
              "-o", str(tmp_path / "strict"), "--property", 'P<0.0001 [ F<=50 "f1" ]']  # fmt: skip
    assert run_app(strict) == 0
    assert "safe designs: none" in capsys.readouterr().out


def test_design_with_stress_worlds(
    quick_scenario: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--stress``: each design is also studied in the domain's held-out worlds, as recorded."""
    argv = ["design", str(quick_scenario), "--controllers", "1", "--seed", "0",
            "--episodes", "4", "--json"]  # fmt: skip
    reports = []
    for extra in ([], ["--stress"]):
        assert run_app([*argv, "-o", str(tmp_path / f"d{len(extra)}"), *extra]) == 0
        reports.append(json.loads(capsys.readouterr().out)["designs"][0])
    plain, stressed = reports
    assert plain["stress_worlds"] == [] and plain["controller"] == stressed["controller"]
    assert stressed["stress_worlds"] == [list(w) for w in MARITIME.stress_worlds]
    assert stressed["rows"] > plain["rows"] and stressed["episodes"] >= 4 * 4
