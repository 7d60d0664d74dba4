"""RQ2 as a campaign: baseline, cautious and SAVE over replicates, with intervals and a test."""

from __future__ import annotations

import json
import statistics
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from save_odd.errors import ExperimentError
from save_odd.experiments.campaign import CampaignSpec, run_campaigns
from save_odd.experiments.executor import Executor
from save_odd.experiments.stats import mean_interval, paired_test

__all__ = ["RQ2_FILE", "campaign_agent", "run_rq2", "summarise_replicates", "write_rq2"]

RQ2_FILE = "rq2.json"
"""The campaign summary in the run folder (the report leads with it)."""


def _arm_stats(reps: Sequence[Mapping[str, Any]], arm: str) -> dict[str, Any]:
    f1 = [int(r["arms"][arm]["f1"]) for r in reps]
    f2 = [int(r["arms"][arm]["f2"]) for r in reps]
    ships = [int(r["ships"]) for r in reps]
    hours = [float(r["ship_hours"]) for r in reps]
    fails = [a + b for a, b in zip(f1, f2, strict=True)]
    rate = mean_interval([f / s for f, s in zip(fails, ships, strict=True)])
    per_hour = mean_interval([f / h for f, h in zip(fails, hours, strict=True)])
    per_episode = {
        k: mean_interval([c / s for c, s in zip(v, ships, strict=True)])
        for k, v in (("f1", f1), ("f2", f2))
    }
    return {
        "replicates": len(reps),
        "episodes": sum(ships),
        "ship_hours": round(sum(hours), 6),
        "f1": sum(f1),
        "f2": sum(f2),
        "failures": sum(fails),
        "rate": rate.value,
        "ci95": rate.ci,
        "sd": rate.sd,
        "f1_rate": per_episode["f1"].value,
        "f1_ci95": per_episode["f1"].ci,
        "f2_rate": per_episode["f2"].value,
        "f2_ci95": per_episode["f2"].ci,
        "per_ship_hour": per_hour.value,
        "per_ship_hour_ci95": per_hour.ci,
        "adaptations": sum(int(r["arms"][arm].get("adaptations") or 0) for r in reps),
        "controller_switches": sum(
            int(r["arms"][arm].get("controller_switches") or 0) for r in reps
        ),
        **_efficiency(reps, arm),
        **(_adaptation(reps, arm) if arm == "save" or arm.startswith("save-") else {}),
        **_in_force(reps, arm),
    }


def _in_force(reps: Sequence[Mapping[str, Any]], arm: str) -> dict[str, Any]:
    """Ship-steps each controller drove over the replicates and its failures per 1,000 of them.

    Absent when the replicates did not record it (campaigns run before it was recorded).
    """
    records = [r["arms"][arm].get("in_force") for r in reps]
    if not records or any(rec is None for rec in records):
        return {}
    totals: dict[str, list[int]] = {}
    for rec, r in zip(records, reps, strict=True):
        for name, row in rec.items():
            t = totals.setdefault(name, [0, 0])
            t[0] += int(row["steps"]) * int(r["ships"])
            t[1] += int(row["failures"])
    return {
        "in_force": {
            name: {
                "ship_steps": steps,
                "failures": failures,
                "per_1000_ship_steps": 1000.0 * failures / steps if steps else None,
            }
            for name, (steps, failures) in sorted(totals.items())
        }
    }


def _efficiency(reps: Sequence[Mapping[str, Any]], arm: str) -> dict[str, Any]:
    """Mean progress to goal per ship-hour over replicates (null when the domain has none)."""
    progress = [r["arms"][arm].get("progress") for r in reps]
    if any(p is None for p in progress):
        return {"efficiency": None, "efficiency_ci95": None}
    per_hour = mean_interval(
        [float(p) / float(r["ship_hours"]) for p, r in zip(progress, reps, strict=True)]
    )
    return {"efficiency": per_hour.value, "efficiency_ci95": per_hour.ci}


def _adaptation(reps: Sequence[Mapping[str, Any]], arm: str) -> dict[str, Any]:
    """When SAVE first adapted (median over the replicates that did) and failures after it."""
    firsts = [r["arms"][arm].get("first_adaptation_s") for r in reps]
    adapted = [float(t) for t in firsts if t is not None]
    after = [r["arms"][arm].get("failures_after_adaptation") for r in reps]
    return {
        "first_adaptation_s": {
            "median": statistics.median(adapted) if adapted else None,
            "replicates_adapted": len(adapted),
            "per_replicate": firsts,
        },
        "failures_after_adaptation": sum(int(a) for a in after if a is not None),
        "failures_after_adaptation_per_replicate": after,
    }


def _rates(reps: Sequence[Mapping[str, Any]], arm: str) -> list[float]:
    return [(int(r["arms"][arm]["f1"]) + int(r["arms"][arm]["f2"])) / int(r["ships"]) for r in reps]


def summarise_replicates(
    spec: CampaignSpec, reps: Sequence[Mapping[str, Any]], *, agent: str = "ship"
) -> dict[str, Any]:
    """The RQ2 summary of a campaign's replicates (sorted by index first: order-independent).

    ``agent`` names one system in the text (``ship``, ``vehicle``: the domain's
    :func:`~save_odd.domain.defaults.agent_noun`); the keys keep ``ships`` whatever it is.
    Rates are failures (f1 + f2 events) per ship-episode; intervals are 95 % Student-t
    intervals over replicates (the replicate is the independent unit, its ships share one
    knowledge base); ``difference`` is SAVE minus baseline paired by replicate (same seeds),
    with a paired t-test's ``p_value`` (and a Wilcoxon signed-rank p for comparison);
    ``differences`` has every arm against the baseline. ``efficiency`` is progress to goal
    per ship-hour (null when the domain reports no progress). SAVE arms add when they first
    adapted (``first_adaptation_s``: median over the replicates that adapted, and how many
    did) and ``failures_after_adaptation`` (summed over replicates). Without a baseline or a
    SAVE arm, ``difference`` and ``p_value`` are null.

    Raises:
        ExperimentError: No replicates.
    """
    if not reps:
        raise ExperimentError("no finished replicates to summarise")
    reps = sorted(reps, key=lambda r: int(r["index"]))
    # the arms every replicate has (a replicate made before an arm existed lacks it)
    arms = tuple(a for a in spec.arm_names() if all(a in r["arms"] for r in reps))
    differences: dict[str, Any] = {}
    base = _rates(reps, "baseline") if "baseline" in arms else None
    for arm in arms:
        if base is None or arm == "baseline":
            continue
        test = paired_test(base, _rates(reps, arm))
        differences[arm] = {
            "value": test.difference.value,
            "ci95": test.difference.ci,
            "p_value": test.p_value,
            "wilcoxon_p": test.wilcoxon_p,
        }
    ships = int(reps[0]["ships"])
    return {
        "replicates": len(reps),
        "ships": ships,
        "steps": int(reps[0]["steps"]),
        "seed": spec.seed,
        "scenario": spec.scenario,
        "perturbations": list(reps[0].get("perturbations", [])),
        "mitigations": list(spec.mitigations),
        "agent": agent,
        "unit": f"rate = failures (f1 + f2 events) per {agent}-episode; intervals over replicates",
        "test": "paired t-test over replicates (scipy.stats.ttest_rel), two-sided",
        "arms": {arm: _arm_stats(reps, arm) for arm in arms},
        "initial_controller": reps[0].get("initial_controller"),
        "cautious_controller": reps[0].get("cautious_controller"),
        "difference": (
            {k: differences["save"][k] for k in ("value", "ci95")}
            if "save" in differences
            else {"value": None, "ci95": None}
        ),
        "p_value": differences["save"]["p_value"] if "save" in differences else None,
        "differences": differences,
        "spec": spec.to_dict(),
    }


def campaign_agent(spec: CampaignSpec) -> str:
    """What one system of the campaign's domain is called (read from its scenario file)."""
    from save_odd.domain.defaults import agent_noun
    from save_odd.domain.registry import read_domain_scenario

    return agent_noun(read_domain_scenario(spec.scenario)[0])


def write_rq2(out: Path, summary: Mapping[str, Any], name: str = RQ2_FILE) -> Path:
    """Write the summary (``rq2.json``) and its figure (``rq2.png``) together, atomically."""
    from save_odd.io.atomic import atomic_outputs
    from save_odd.report.figures import png_bytes, rq2_figure

    path = out / name
    with atomic_outputs() as outputs:
        outputs.file(path, parents=True).write_text(
            json.dumps(summary, indent=2) + "\n", encoding="utf-8"
        )
        outputs.file(path.with_suffix(".png")).write_bytes(png_bytes(rq2_figure(summary)))
    return path


def run_rq2(
    spec: CampaignSpec,
    out: Path,
    replicates: int,
    *,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Run (or resume) the campaign in ``out`` and write ``rq2.json`` and ``rq2.png``.

    Returns:
        The summary (:func:`summarise_replicates`).
    """
    (reps,) = run_campaigns([(spec, out)], replicates, executor=executor, progress=progress)
    summary = summarise_replicates(spec, reps, agent=campaign_agent(spec))
    write_rq2(out, summary)
    return summary
