from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from save_odd.errors import ExperimentError
from save_odd.experiments.campaign import CampaignSpec
from save_odd.experiments.rq2 import summarise_replicates

SPEC = CampaignSpec(scenario="s.yaml", designs="d", ships=4, mitigations=("slow-down", "starboard"))


def rep(
    index: int, base: tuple[int, int], save: tuple[int, int], star: tuple[int, int]
) -> dict[str, Any]:
    def arm(f: tuple[int, int]) -> dict[str, Any]:
        return {
            "f1": f[0],
            "f2": f[1],
            "failures": sum(f),
            "adaptations": 1,
            "controller_switches": 0,
        }

    return {
        "index": index,
        "seed": index,
        "ships": 4,
        "steps": 600,
        "ship_hours": 4 * 600 / 3600,
        "perturbations": ["speedup:2@150"],
        "arms": {"baseline": arm(base), "save": arm(save), "save-starboard": arm(star)},
    }


REPS = [
    rep(0, (2, 1), (1, 0), (2, 2)),
    rep(1, (1, 1), (0, 1), (1, 1)),
    rep(2, (3, 0), (1, 1), (2, 0)),
]


def test_summary_has_the_documented_shape_and_numbers() -> None:
    s = summarise_replicates(SPEC, REPS)
    assert s["replicates"] == 3 and set(s["arms"]) == {"baseline", "save", "save-starboard"}
    b = s["arms"]["baseline"]
    assert {"replicates", "episodes", "f1", "f2", "failures", "rate", "ci95"} <= set(b)
    assert (b["replicates"], b["episodes"], b["f1"], b["f2"], b["failures"]) == (3, 12, 6, 2, 8)
    assert b["rate"] == pytest.approx(8 / 12)  # failures per ship-episode
    rates = [3 / 4, 2 / 4, 3 / 4]
    lo, hi = stats.t.interval(0.95, 2, loc=sum(rates) / 3, scale=stats.sem(rates))
    assert b["ci95"] == pytest.approx([lo, hi], abs=1e-12)
    assert b["per_ship_hour"] == pytest.approx(8 / (3 * 4 * 600 / 3600))
    save = [1 / 4, 1 / 4, 2 / 4]
    d = s["difference"]
    assert d["value"] == pytest.approx(sum(x - y for x, y in zip(save, rates, strict=True)) / 3)
    assert s["p_value"] == pytest.approx(stats.ttest_rel(save, rates).pvalue, abs=1e-12)
    assert set(s["differences"]) == {"save", "save-starboard"}


@settings(deadline=None, max_examples=30)
@given(st.permutations(REPS))
def test_summary_does_not_depend_on_completion_order(order: list[dict[str, Any]]) -> None:
    assert summarise_replicates(SPEC, order) == summarise_replicates(SPEC, REPS)


def test_one_replicate_has_no_interval() -> None:
    s = summarise_replicates(SPEC, REPS[:1])
    assert s["arms"]["save"]["ci95"] is None and s["p_value"] is None


def test_no_replicates() -> None:
    with pytest.raises(ExperimentError, match="no finished replicates"):
        summarise_replicates(SPEC, [])


def test_in_force_sums_ship_steps_and_failures_per_controller() -> None:
    reps = [dict(r, arms={k: dict(v) for k, v in r["arms"].items()}) for r in REPS]
    for i, r in enumerate(reps):
        r["arms"]["save"]["in_force"] = {
            "d0": {"steps": 100 + i, "failures": i},
            "d1": {"steps": 500 - i, "failures": 1},
        }
    s = summarise_replicates(SPEC, reps)
    d0, d1 = s["arms"]["save"]["in_force"]["d0"], s["arms"]["save"]["in_force"]["d1"]
    assert (d0["ship_steps"], d0["failures"]) == (4 * 303, 3)  # 4 ships a replicate
    assert (d1["ship_steps"], d1["failures"]) == (4 * 1497, 3)
    assert d1["per_1000_ship_steps"] == pytest.approx(1000 * 3 / (4 * 1497))
    assert "in_force" not in s["arms"]["baseline"]  # not recorded there: left out


def test_a_campaign_names_its_domain_s_agent() -> None:
    from pathlib import Path

    from save_odd.experiments.rq2 import campaign_agent

    examples = Path(__file__).resolve().parents[2] / "examples"
    sea = CampaignSpec(scenario=str(examples / "maritime" / "scenario.yaml"), designs="d", ships=1)
    road = CampaignSpec(
        scenario=str(examples / "driving" / "deployment.yaml"), designs="d", ships=1
    )
    assert (campaign_agent(sea), campaign_agent(road)) == ("ship", "vehicle")
    assert summarise_replicates(SPEC, REPS)["agent"] == "ship"  # the default
