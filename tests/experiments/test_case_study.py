from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from save_odd.experiments.case_study import run_case_study
from save_odd.maritime.domain import MARITIME

ROOT = Path(__file__).resolve().parents[2]
SMALL = {"designs": 2, "episodes": 4, "seeds": 2, "rq3_max": 10, "deploy_steps": 200}
"""Every stage on little data."""


def test_case_study_end_to_end_small(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    stages: list[str] = []
    study = run_case_study(
        out=tmp_path / "demo", **SMALL, progress=lambda s, d, t: stages.append(s)
    )
    out = tmp_path / "demo"
    for name in (
        "designs/report.json",
        "deploy/metrics.json",
        "deploy/timeline.json",
        "deploy/timeline.png",
        "deploy/trajectories.png",
        "deploy/knowledge.sqlite",
        "deploy/events.jsonl",
        "rq1.json",
        "rq1-simulator.json",
        "rq3.json",
        "report.html",
    ):
        assert (out / name).is_file(), name
    metrics = json.loads((out / "deploy/metrics.json").read_text())
    assert {"f1", "f2", "violations"} <= set(metrics["baseline"]) and "save" in metrics
    html = study.report.read_text()
    heads = html.index("<h2>Deployment"), html.index("<h2>Pre-deployment"), html.index("<h2>RQ1")
    assert heads == tuple(sorted(heads))  # deployment first, then design, then the RQs
    assert stages[-1] == "done" and any(s.startswith("designs") for s in stages)
    assert study.summary()["designs"] == 2 and study.summary()["agent"] == "ship"
    report = json.loads((out / "designs/report.json").read_text())
    worlds = [list(w) for w in MARITIME.stress_worlds]  # studied in the held-out worlds too
    assert worlds and all(d["stress_worlds"] == worlds for d in report["designs"])
    assert all(d["episodes"] >= 4 * (1 + len(worlds)) for d in report["designs"])


def test_case_study_without_stormpy_says_what_it_skipped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A plain ``pip install`` (no [storm] extra): the demo runs, and names what it left out."""
    monkeypatch.chdir(ROOT)
    monkeypatch.setitem(sys.modules, "stormpy", None)  # import stormpy -> ImportError
    study = run_case_study(out=tmp_path / "demo", **SMALL, stress=False)
    report = json.loads((tmp_path / "demo" / "designs/report.json").read_text())
    assert all(d["stress_worlds"] == [] for d in report["designs"])  # the scenario's world only
    assert len(study.skipped) == 1
    assert "Storm" in study.skipped[0] and "pip install 'save-odd[storm]'" in study.skipped[0]
    rq3 = json.loads((tmp_path / "demo" / "rq3.json").read_text())
    assert rq3["skipped"] == list(study.skipped)
    assert {r["engine"] for r in rq3["rows"] if r["measured_here"]} == {"native"}
    assert "save-odd[storm]" in study.report.read_text()
