from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from save_odd.experiments.campaign import CampaignSpec
from save_odd.experiments.rq2 import summarise_replicates, write_rq2
from save_odd.report import build_report
from save_odd.report.campaign import rq2_answer

SPEC = CampaignSpec(scenario="deployment.yaml", designs="designs", ships=2)


def reps(base: list[int], save: list[int]) -> list[dict[str, Any]]:
    return [
        {
            "index": i,
            "ships": 2,
            "steps": 600,
            "ship_hours": 2 * 600 / 3600,
            "perturbations": ["speedup:2@150"],
            "arms": {
                "baseline": {"f1": b, "f2": 0, "failures": b},
                "save": {"f1": s, "f2": 0, "failures": s},
            },
        }
        for i, (b, s) in enumerate(zip(base, save, strict=True))
    ]


@pytest.mark.parametrize(
    ("base", "save", "verdict"),
    [
        ([3, 4, 3, 5], [1, 1, 0, 1], "SAVE fails less often"),
        ([1, 1, 0, 1], [3, 4, 3, 5], "SAVE fails more often"),
        ([1, 2, 1, 2], [2, 1, 2, 1], "cannot tell SAVE from the baseline"),
    ],
)
def test_answer_states_rates_intervals_and_verdict(
    base: list[int], save: list[int], verdict: str
) -> None:
    summary = summarise_replicates(SPEC, reps(base, save))
    text = rq2_answer(summary)
    assert verdict in text
    assert "4 independent replicates of 2 ships" in text and "8 ship-episodes per arm" in text
    assert "95 % CI" in text and "p = " in text


def test_report_leads_with_the_answer_and_hides_the_configuration(tmp_path: Path) -> None:
    write_rq2(tmp_path, summarise_replicates(SPEC, reps([3, 4, 3, 5], [1, 1, 0, 1])))
    (tmp_path / "timeline.json").write_text(
        json.dumps({"requirements": [], "adaptations": [], "seeds": [], "perturbations": ["x"]})
    )
    text = build_report(tmp_path).read_text()
    body = text[text.index("<section") :]
    first = body[: body.index("</section>")]
    assert "Does SAVE keep the ship safer?" in first
    assert first.count("<p>") == 1 and first.count("<img") == 1
    assert "<details><summary>tables and configuration</summary>" in first
    titles = re.findall(r"<h2>(.*?)</h2>", text)
    assert titles[0].startswith("Answer") and titles[1].startswith("Deployment timeline")


def test_an_old_run_folder_without_a_campaign_says_so(tmp_path: Path) -> None:
    metrics = {
        "seeds": 20,
        "seed": 1,
        "perturbations": ["speedup:2@150"],
        "mitigation": "slow-down",
        "config": {"forgetting": 0.995},
        "baseline": {"f1": 4, "f2": 1},
        "save": {"f1": 2, "f2": 1, "adaptations": 3},
    }
    (tmp_path / "metrics.json").write_text(json.dumps(metrics))
    text = build_report(tmp_path).read_text()
    first = text[text.index("<section") :]
    first = first[: first.index("</section>")]
    assert "not a campaign" in first and "single sample" in first and "Baseline f1 4" in first
    assert "experiment rq2 --replicates R" in first
    assert "<details><summary>configuration</summary>" in text
    assert "forgetting" not in first  # the configuration is not dumped at the top


def test_a_road_campaign_counts_vehicles_not_ships(tmp_path: Path) -> None:
    summary = summarise_replicates(SPEC, reps([3, 4, 3, 5], [1, 1, 0, 1]), agent="vehicle")
    assert summary["agent"] == "vehicle" and "per vehicle-episode" in summary["unit"]
    text = rq2_answer(summary)
    assert "keep the vehicle safer" in text and "2 vehicles each" in text
    assert "8 vehicle-episodes per arm" in text and "ship" not in text
    write_rq2(tmp_path, summary)
    html = build_report(tmp_path).read_text()
    lead = html[html.index("<section") :]
    lead = lead[: lead.index("</section>")]
    assert "vehicle-episode" in lead and "ship-episode" not in lead
