"""The report's answer first: a campaign's failure rates with intervals, the sweep, the config."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from save_odd.report.checks import read_png
from save_odd.report.figures import agent_of, png_bytes, rq2_figure, sweep_figure
from save_odd.report.html import Figure, Section, Table

__all__ = ["config_table", "rq2_answer", "rq2_section", "single_run_lead", "sweep_section"]


def config_table(config: Mapping[str, Any], caption: str = "configuration") -> Table:
    """A two-column table of ``config`` (nested values as compact JSON)."""
    return Table(
        caption,
        ("setting", "value"),
        tuple(
            (k, v if isinstance(v, str | int | float | bool) or v is None else json.dumps(v))
            for k, v in config.items()
        ),
    )


def _ci(value: float, ci: list[float] | None) -> str:
    if ci is None:
        return f"{value:.3g} (one replicate: no interval)"
    return f"{value:.3g} (95 % CI {ci[0]:.3g} to {ci[1]:.3g})"


def rq2_answer(summary: Mapping[str, Any]) -> str:
    """One paragraph: both arms' failure rates with intervals, the difference and its p-value."""
    arms = summary["arms"]
    who = agent_of(summary)
    if "baseline" not in arms or "save" not in arms:
        return (
            f"The campaign ran the arms {', '.join(arms)} only: without both the baseline and "
            "SAVE there is no paired difference. "
            + "; ".join(f"{arm} {_ci(a['rate'], a['ci95'])}" for arm, a in arms.items())
            + f" failures (f1 + f2) per {who}-episode."
        )
    b, s = arms["baseline"], arms["save"]
    d = summary["difference"]
    p = summary.get("p_value")
    ci = d.get("ci95")
    if ci is None or p is None:
        verdict = "With one replicate there is no interval and no test: run more replicates."
    elif ci[1] < 0:
        verdict = (
            f"SAVE fails less often than the baseline: the interval of the difference lies "
            f"below zero (p = {p:.3g})."
        )
    elif ci[0] > 0:
        verdict = (
            f"SAVE fails more often than the baseline: the interval of the difference lies "
            f"above zero (p = {p:.3g})."
        )
    else:
        verdict = (
            f"The interval of the difference contains zero (p = {p:.3g}): at this sample size "
            "the campaign cannot tell SAVE from the baseline."
        )
    others = [
        f"{arm} {_ci(a['rate'], a['ci95'])}"
        for arm, a in arms.items()
        if arm not in ("baseline", "save", "cautious")
    ]
    cautious = arms.get("cautious")
    extra = ""
    if cautious is not None:
        extra += (
            f" The most cautious safe design ({summary.get('cautious_controller') or 'cautious'},"
            f" never adapted) had {_ci(cautious['rate'], cautious['ci95'])}."
        )
    eff = {a: arms[a].get("efficiency") for a in ("baseline", "cautious", "save") if a in arms}
    if all(v is not None for v in eff.values()) and eff:
        extra += (
            f" Efficiency (progress to goal per {who}-hour): "
            + ", ".join(f"{a} {v:.4g}" for a, v in eff.items())
            + "."
        )
    first = s.get("first_adaptation_s")
    if isinstance(first, Mapping):
        median = first.get("median")
        extra += (
            f" SAVE adapted in {first.get('replicates_adapted')} of {summary['replicates']}"
            " replicates"
            + ("" if median is None else f" (median first adaptation at {median:.4g} s)")
            + f", with {s.get('failures_after_adaptation')} failures after its first adaptation."
        )
    return (
        f"Does SAVE keep the {who} safer? Over {summary['replicates']} independent replicates "
        f"of {summary['ships']} {who}s each ({b['episodes']} {who}-episodes per arm, campaign "
        f"seed {summary['seed']}, perturbations {', '.join(summary['perturbations']) or 'none'}"
        f"), the baseline had {_ci(b['rate'], b['ci95'])} failures (f1 + f2) per {who}-episode "
        f"({b['failures']} in all) and SAVE {_ci(s['rate'], s['ci95'])} ({s['failures']} in "
        f"all); the paired difference SAVE minus baseline is {_ci(d['value'], ci)}"
        + (f"; p = {p:.3g} (paired t-test over replicates)" if p is not None else "")
        + ". "
        + verdict
        + extra
        + (" Other mitigations: " + "; ".join(others) + "." if others else "")
    )


def rq2_section(path: Path, data: Any) -> Section:
    """The report's lead: the answer in one paragraph and one figure; tables and config below."""
    png = path.with_suffix(".png")
    figure = read_png(png) if png.exists() else png_bytes(rq2_figure(data))
    who = agent_of(data)
    rows = tuple(
        (
            arm,
            a["replicates"],
            a["episodes"],
            a["f1"],
            a["f2"],
            a["failures"],
            a["rate"],
            a["ci95"],
            a["per_ship_hour"],
            a["per_ship_hour_ci95"],
            a.get("efficiency"),
        )
        for arm, a in data["arms"].items()
    )
    table = Table(
        f"per arm: failures per {who}-episode and per {who}-hour, 95 % t intervals over replicates",
        (
            "arm",
            "replicates",
            f"{who}-episodes",
            "f1",
            "f2",
            "failures",
            f"per {who}-episode",
            "95 % CI",
            f"per {who}-hour",
            "95 % CI",
            f"efficiency (progress per {who}-hour)",
        ),
        rows,
    )
    diffs = Table(
        f"paired differences (arm minus baseline, per {who}-episode)",
        ("arm", "difference", "95 % CI", "paired t-test p", "Wilcoxon p"),
        tuple(
            (arm, d["value"], d["ci95"], d["p_value"], d.get("wilcoxon_p"))
            for arm, d in data.get("differences", {}).items()
        ),
    )
    return Section(
        f"Answer: does SAVE keep the {who} safer? ({path.parent.name})",
        rq2_answer(data),
        (),
        (
            Figure(
                f"failures per {who}-episode with 95 % intervals; right: SAVE - baseline", figure
            ),
        ),
        details=(table, diffs, config_table(data.get("spec", {}), "campaign configuration")),
        details_title="tables and configuration",
    )


def sweep_section(path: Path, data: Any) -> Section:
    """Failure rate against drift, baseline and SAVE with bands; the points in a table."""
    png = path.with_suffix(".png")
    figure = read_png(png) if png.exists() else png_bytes(sweep_figure(data))
    points = data["points"]
    arms = list(points[0]["arms"]) if points else []
    who = agent_of(points[0] if points else {})
    table = Table(
        f"per strength: failures per {who}-episode (95 % CI) and the paired difference",
        ("factor", *arms, "SAVE - baseline", "p"),
        tuple(
            (
                p["strength"],
                *(_ci(p["arms"][a]["rate"], p["arms"][a]["ci95"]) for a in arms),
                _ci(p["difference"]["value"], p["difference"]["ci95"]),
                p["p_value"],
            )
            for p in points
        ),
    )
    reps = data.get("replicates")
    text = (
        f"The campaign at each strength of {data['perturbation']} (from t = {data['at_s']:g} s, "
        f"replacing the scenario's own): {reps} replicates per strength. Bands are 95 % t "
        "intervals over replicates."
    )
    return Section(
        f"Failure rate against drift ({path.parent.name})",
        text,
        (),
        (Figure(f"failures per {who}-episode against perturbation strength", figure),),
        details=(table, config_table(data.get("spec", {}), "sweep configuration")),
        details_title="table and configuration",
    )


def single_run_lead(path: Path, data: Any) -> Section:
    """The lead of a run folder without a campaign: one deployment's counts, no intervals."""
    b, s = data.get("baseline", {}), data.get("save", {})
    text = (
        f"This run folder holds one deployment ({data.get('seeds')} ship-episodes sharing one "
        f"knowledge base, seed {data.get('seed')}), not a campaign: it is a single sample, so "
        f"no interval or test can be given. Baseline f1 {b.get('f1')}, f2 {b.get('f2')}; SAVE "
        f"f1 {s.get('f1')}, f2 {s.get('f2')} with {s.get('adaptations')} adaptations. For "
        "failure rates with 95 % intervals and a paired test, run `save-odd experiment rq2 "
        "--replicates R`."
    )
    return Section(f"Summary ({path.parent.name})", text)
