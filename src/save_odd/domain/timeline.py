"""The deployment timeline (like the paper's Table 2) as data and as a matplotlib figure."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.lazy import pyplot
from save_odd.runtime import Decision

__all__ = ["build_timeline", "plot_timeline"]


def _first(decisions: Sequence[Decision], prop: str, what: str) -> float | None:
    for d in decisions:
        if (what == "violated" and prop in d.violated) or (what == "held" and prop in d.held_again):
            return d.t
    return None


def build_timeline(
    baseline_failures: NDArray[np.int8],
    save_failures: NDArray[np.int8],
    baseline_decisions: Sequence[Decision],
    save_decisions: Sequence[Decision],
    *,
    dt: float,
    properties: Sequence[str],
    perturbations: Sequence[str],
    failure_names: Sequence[str] = ("", "f1", "f2"),
) -> dict[str, Any]:
    """When each requirement was violated, adapted to and held again; failures per seed.

    Args:
        baseline_failures: ``(steps, seeds)`` failure codes of the baseline.
        save_failures: The same for SAVE.
        baseline_decisions: The baseline's (monitor-only) decisions.
        save_decisions: SAVE's decisions.
        dt: Seconds per step.
        properties: The requirements.
        perturbations: Perturbation specs, for the record.
        failure_names: The domain's failure names by code (``failure_names[0] == ""``);
            property ``j`` guards failure code ``j + 1``, and the last code is the collision
            (the seeds' ``*_collision``).

    Returns:
        ``{"requirements": [...], "adaptations": [...], "seeds": [...], ...}``.
    """
    adaptations = [
        {
            "t_s": d.t,
            "seq": d.seq,
            "situation": d.situation,
            "controller": d.controller,
            "blocked": list(d.blocked),
            "violated": list(d.violated),
        }
        for d in save_decisions
        if d.kind == "adapt"
    ]
    requirements = _requirements(
        baseline_failures, save_failures, baseline_decisions, save_decisions, properties
    )
    codes = [(c, name) for c, name in enumerate(failure_names) if c]
    worst = len(failure_names) - 1
    steps = baseline_failures.shape[0]
    return {
        "dt_s": dt,
        "steps": steps,
        "perturbations": list(perturbations),
        "requirements": requirements,
        "adaptations": adaptations,
        "seeds": _seed_rows(baseline_failures, save_failures, codes, worst),
        "worst_failure": failure_names[worst],
        "cumulative": {
            arm: {n: np.cumsum((fails == c).sum(axis=1)).tolist() for c, n in codes}
            for arm, fails in (("baseline", baseline_failures), ("save", save_failures))
        },
    }


def _requirements(
    baseline_failures: NDArray[np.int8],
    save_failures: NDArray[np.int8],
    baseline_decisions: Sequence[Decision],
    save_decisions: Sequence[Decision],
    properties: Sequence[str],
) -> list[dict[str, Any]]:
    """Per requirement: when it was detected, adapted to and held again; failures per arm."""
    adapt_times = [d.t for d in save_decisions if d.kind == "adapt"]
    requirements = []
    for j, prop in enumerate(properties):
        code = j + 1  # property j guards failure code j + 1 (f1, f2 in the maritime case)
        detected = _first(save_decisions, prop, "violated")
        adapted = next(
            (a for a in adapt_times if detected is not None and a >= detected),
            None,
        )
        requirements.append(
            {
                "property": prop,
                "detected_s": detected,
                "adapted_s": adapted,
                "held_again_s": _first(save_decisions, prop, "held"),
                "baseline_detected_s": _first(baseline_decisions, prop, "violated"),
                "baseline_failures": int((baseline_failures == code).sum()),
                "save_failures": int((save_failures == code).sum()),
            }
        )
    return requirements


def _seed_rows(
    baseline_failures: NDArray[np.int8],
    save_failures: NDArray[np.int8],
    codes: Sequence[tuple[int, str]],
    worst: int,
) -> list[dict[str, Any]]:
    """Per seed: each failure's count in both arms, and whether the worst one happened."""
    return [
        {
            "seed": e,
            **{f"baseline_{n}": int((baseline_failures[:, e] == c).sum()) for c, n in codes},
            **{f"save_{n}": int((save_failures[:, e] == c).sum()) for c, n in codes},
            "baseline_collision": bool((baseline_failures[:, e] == worst).any()),
            "save_collision": bool((save_failures[:, e] == worst).any()),
        }
        for e in range(baseline_failures.shape[1])
    ]


def plot_timeline(timeline: Mapping[str, Any], path: str | Path) -> Path:
    """Draw cumulative failures of both arms with detection, adaptation and recovery marks."""
    plt = pyplot()
    out = Path(path)
    dt = float(timeline["dt_s"])
    t = np.arange(int(timeline["steps"])) * dt
    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=110)
    styles = {"baseline": "--", "save": "-"}
    palette = ("tab:orange", "tab:red", "tab:purple", "tab:brown", "tab:olive")
    for arm, series in timeline["cumulative"].items():
        for k, (f, values) in enumerate(series.items()):
            colour = palette[k % len(palette)]
            ax.plot(t, values, styles[arm], color=colour, label=f"{arm} {f}")
    by_time: dict[float, list[str]] = {}
    for spec in timeline["perturbations"]:  # NAME...@TIME: a line at TIME
        try:
            at = float(spec.rsplit("@", 1)[1].rstrip("s"))
        except (IndexError, ValueError):
            continue
        by_time.setdefault(at, []).append(spec)
    for at, specs in by_time.items():  # one line and one label per perturbation time
        ax.axvline(at, color="grey", lw=0.8, ls=":")
        ax.annotate(
            ", ".join(specs),
            (at, 0),
            rotation=90,
            fontsize=7,
            color="grey",
            va="bottom",
            xytext=(-9, 2),
            textcoords="offset points",
        )
    marks = {
        "detected_s": ("v", "detected"),
        "adapted_s": ("o", "adapted"),
        "held_again_s": ("^", "holds again"),
    }
    ymax = max([1, *(max(v[-1] for v in s.values()) for s in timeline["cumulative"].values() if s)])
    for k, req in enumerate(timeline["requirements"]):
        y = ymax * (1.04 + 0.08 * k)
        name = req["property"].split("[", 1)[-1].split('"')[1] if '"' in req["property"] else ""
        events: dict[float, list[str]] = {}
        for key, (marker, text) in marks.items():
            if req[key] is not None:
                ax.plot(req[key], y, marker, color="tab:blue", ms=6, alpha=0.8)
                events.setdefault(float(req[key]), []).append(text)
        for when, texts in events.items():  # events at the same time share one label
            ax.annotate(
                f"{name}: {' + '.join(texts)}",
                (when, y),
                fontsize=7,
                xytext=(5, 3),
                textcoords="offset points",
            )
    ax.set_ylim(top=ymax * (1.15 + 0.08 * len(timeline["requirements"])))
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("failures (cumulative, all seeds)")
    ax.set_title("Deployment: baseline vs SAVE")
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return out
