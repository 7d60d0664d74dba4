from __future__ import annotations

import json
from pathlib import Path

import pytest

from save_odd.experiments.case_study import run_case_study

ROOT = Path(__file__).resolve().parents[2]


def test_case_study_end_to_end_small(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(ROOT)
    stages: list[str] = []
    study = run_case_study(
        out=tmp_path / "demo",
        designs=2,
        episodes=4,
        seeds=2,
        rq3_max=10,
        deploy_steps=200,
        progress=lambda s, d, t: stages.append(s),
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
    assert study.summary()["designs"] == 2
