"""Two COLREGs judges on the same encounters, and where they disagree.

Ours is :mod:`save_odd.maritime.judge`, the independent one commonocean-rules
(:mod:`save_odd.maritime.judge_commonocean`).

The unit compared is an encounter: own ship and one target in one case (a trial case, or a
pair of real AIS vessels). Each judge says which of rules 13, 14, 15, 17 own ship broke
towards that target; they *agree* on the encounter when both find a breach or both find none,
and agree *on the rule* when the sets are equal. Run it as
``python -m save_odd.experiments.judges OUT.json [FILES...] [--ais FILE] [--scenario YAML]
[--one-target]``; ``--one-target`` judges each trial case of two or more targets on own ship
and one target at a time (:func:`one_target`), the others left out of the tracks but not of
the run, so a verdict that changes says a judge mixes targets.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from save_odd.maritime.judge import EncounterTracks, judge_tracks

__all__ = [
    "JudgeRow",
    "agreement",
    "compare_judges",
    "main",
    "one_target",
    "trimmed",
    "wilson_interval",
]

BEFORE_RISK_S = 60.0
"""Tracks are judged from this long before the first target could be a risk (an onset needs
a step without one)."""
AFTER_CLOSEST_S = 300.0
"""A trial's tracks are judged up to this long after the last target's closest approach."""


@dataclass(frozen=True)
class JudgeRow:
    """Both verdicts on one encounter (own ship and one target of one case)."""

    case: str
    target: str
    ours: tuple[tuple[str, float], ...]
    theirs: tuple[str, ...]
    encounters: tuple[tuple[str, str, float, float], ...]

    @property
    def agree(self) -> bool:
        """Both find a breach, or both find none."""
        return bool(self.ours) == bool(self.theirs)

    @property
    def agree_rule(self) -> bool:
        """Both find the same rules broken."""
        return {r for r, _ in self.ours} == set(self.theirs)

    def to_dict(self) -> dict[str, object]:
        """JSON form."""
        return {
            "case": self.case,
            "target": self.target,
            "ours": [{"rule": r, "time_s": round(t, 1)} for r, t in self.ours],
            "commonocean": list(self.theirs),
            "encounters": [
                {"kind": k, "role": r, "start_s": round(a, 1), "end_s": round(b, 1)}
                for k, r, a, b in self.encounters
            ],
            "agree": self.agree,
            "agree_rule": self.agree_rule,
        }


def trimmed(tracks: EncounterTracks, after_s: float = AFTER_CLOSEST_S) -> EncounterTracks:
    """The part of the tracks either judge can see an encounter in.

    From :data:`BEFORE_RISK_S` before any target could be a risk (its range within
    :data:`~save_odd.maritime.judge.RISK_TCPA_S` of closing at the pair's top relative speed)
    to ``after_s`` past the last target's closest approach: both judges need a risk within a
    7-minute horizon.
    """
    from save_odd.maritime.judge import RISK_TCPA_S

    dx, dy = tracks.x[:, 1:] - tracks.x[:, :1], tracks.y[:, 1:] - tracks.y[:, :1]
    d = np.hypot(dx, dy)
    last = float(tracks.t[np.argmin(d, axis=0)].max()) if d.size else float(tracks.t[-1])
    top = tracks.speed[:, :1].max() + tracks.speed[:, 1:].max(axis=0)
    near = (d <= RISK_TCPA_S * top).any(axis=1)
    first = float(tracks.t[np.argmax(near)]) if near.any() else float(tracks.t[0])
    keep = (tracks.t <= last + after_s) & (tracks.t >= first - BEFORE_RISK_S)
    valid = None if tracks.valid is None else tracks.valid[keep]
    return EncounterTracks(tracks.t[keep], tracks.x[keep], tracks.y[keep], tracks.heading[keep],
                           tracks.speed[keep], tracks.length, tracks.names, valid)  # fmt: skip


def one_target(tracks: EncounterTracks) -> list[EncounterTracks]:
    """Own ship with each target alone: one set of tracks per target, in the targets' order.

    >>> t = np.arange(3.0)
    >>> xy = np.zeros((3, 3))
    >>> tr = EncounterTracks(t, xy, xy, xy, xy, np.array([30.0, 50.0, 70.0]), ("o", "a", "b"))
    >>> [(one.names, one.length.tolist()) for one in one_target(tr)]
    [(('o', 'a'), [30.0, 50.0]), (('o', 'b'), [30.0, 70.0])]
    """
    out = []
    for j in range(1, len(tracks.names)):
        cols = [0, j]
        valid = None if tracks.valid is None else tracks.valid[:, cols]
        out.append(
            EncounterTracks(
                tracks.t,
                tracks.x[:, cols],
                tracks.y[:, cols],
                tracks.heading[:, cols],
                tracks.speed[:, cols],
                tracks.length[cols],
                (tracks.names[0], tracks.names[j]),
                valid,
            )
        )
    return out


def compare_judges(
    items: Sequence[tuple[str, EncounterTracks]],
    *,
    progress: Callable[[str], None] | None = None,
) -> list[JudgeRow]:
    """Judge each (case name, tracks) with both judges; one row per target."""
    from save_odd.maritime.judge_commonocean import judge_commonocean

    rows = []
    for name, tracks in items:
        ours = judge_tracks(tracks)
        theirs = judge_commonocean(tracks)
        if progress is not None:
            progress(name)
        for target in tracks.names[1:]:
            rows.append(
                JudgeRow(
                    case=name,
                    target=target,
                    ours=tuple((v.rule, v.time_s) for v in ours.violations if v.target == target),
                    theirs=theirs.broken.get(target, ()),
                    encounters=tuple(
                        (e.kind, e.role, e.start_s, e.end_s)
                        for e in ours.encounters
                        if e.target == target
                    ),
                )
            )
    return rows


def wilson_interval(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n`` (95 % by default)."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, float(centre - half)), min(1.0, float(centre + half))


def agreement(rows: Sequence[JudgeRow]) -> dict[str, object]:
    """Counts and shares of agreement, with a Wilson 95 % interval on the encounter share."""
    n = len(rows)
    k = sum(r.agree for r in rows)
    lo, hi = wilson_interval(k, n) if n else (float("nan"), float("nan"))
    return {
        "encounters": n,
        "agree": k,
        "agree_share": k / n if n else float("nan"),
        "agree_ci95": [lo, hi],
        "agree_rule": sum(r.agree_rule for r in rows),
        "ours_breach": sum(bool(r.ours) for r in rows),
        "commonocean_breach": sum(bool(r.theirs) for r in rows),
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Compare the judges on trial files (design 1,1,1) and AIS encounters; write JSON."""
    args = list(sys.argv[1:] if argv is None else argv)
    out, rest = args[0], args[1:]
    ais = scenario = None
    if "--ais" in rest:
        i = rest.index("--ais")
        ais, rest = rest[i + 1], rest[:i] + rest[i + 2 :]
    alone = "--one-target" in rest
    rest = [a for a in rest if a != "--one-target"]
    if "--scenario" in rest:
        i = rest.index("--scenario")
        scenario, rest = rest[i + 1], rest[:i] + rest[i + 2 :]
    items: list[tuple[str, EncounterTracks]] = []
    if rest:
        from save_odd.maritime.controller import ControllerDesign
        from save_odd.maritime.encounters import encounter_files, run_case
        from save_odd.maritime.scenario import read_scenario

        sc = None if scenario is None else read_scenario(scenario)
        for case in encounter_files(rest):
            run = run_case(
                case,
                ControllerDesign(1.0, 1.0, 1.0),
                mass=None if sc is None else sc.mass,
                thresholds=None if sc is None else sc.thresholds,
            )
            tracks = run.tracks()
            if not alone:
                items.append((case.name, trimmed(tracks)))
            elif len(tracks.names) > 2:
                items += [(case.name, trimmed(one)) for one in one_target(tracks)]
    n_trial = len(items)
    if ais is not None:
        from save_odd.maritime.ais.pipeline import resampled_steps
        from save_odd.maritime.ais.readers import read_ais
        from save_odd.maritime.encounters.ais import ais_encounters

        steps = resampled_steps(read_ais(ais), step_s=10.0).steps
        items += [(e.name, trimmed(e.tracks)) for e in ais_encounters(steps)]
    names_trial = {n for n, _ in items[:n_trial]}

    def write(rows: list[JudgeRow]) -> dict[str, object]:
        trial_rows = [r for r in rows if r.case in names_trial]
        ais_rows = [r for r in rows if r.case not in names_trial]
        report: dict[str, object] = {
            "trial": agreement(trial_rows),
            "ais": agreement(ais_rows),
            "all": agreement(rows),
            "rows": [r.to_dict() for r in rows],
        }
        Path(out).write_text(json.dumps(report, indent=1), encoding="utf-8")
        return report

    rows: list[JudgeRow] = []
    for item in items:  # written after each item: a long comparison keeps what it has done
        rows += compare_judges([item])
        print(item[0], file=sys.stderr, flush=True)
        report = write(rows)
    report = write(rows)
    print(json.dumps({k: report[k] for k in ("trial", "ais", "all")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
