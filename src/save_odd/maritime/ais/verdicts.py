"""Per situation, the simulator beside real traffic: occupancy and the SCGs' verdicts.

An augmented SCG is learnt from the AIS own-ship traces and one from simulated traces, and
each situation's DTMC is checked against the scenario's properties on both, so a reader sees
where the simulator's verdicts would differ from what the AIS traffic says. The two are put on
one clock: the simulated traces are thinned to the AIS step (every row of a failure kept), and
a property's step bound, written in the scenario's time steps, is converted to AIS steps.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from save_odd.lazy import pyplot
from save_odd.odd import ODD
from save_odd.pctl import Property, parse_property

__all__ = ["SituationVerdict", "VerdictComparison", "compare_verdicts", "on_clock", "thin"]


@dataclass(frozen=True)
class SituationVerdict:
    """One situation on both sides.

    Attributes:
        situation: The situation id.
        rows: Trace rows in it: ``(AIS, simulator)``.
        share: Its share of the in-ODD rows: ``(AIS, simulator)``.
        values: Per property, its value from this situation: ``(AIS, simulator)``.
        violated: Per property, whether it is violated: ``(AIS, simulator)``.
    """

    situation: str
    rows: tuple[int, int]
    share: tuple[float, float]
    values: tuple[tuple[float, float], ...]
    violated: tuple[tuple[bool, bool], ...]

    def as_dict(self) -> dict[str, object]:
        """Plain data for JSON."""
        return {
            "situation": self.situation,
            "rows": list(self.rows),
            "share": list(self.share),
            "values": [list(v) for v in self.values],
            "violated": [list(v) for v in self.violated],
        }


@dataclass(frozen=True)
class VerdictComparison:
    """Every situation's :class:`SituationVerdict`, the properties as checked, the agreement.

    Attributes:
        properties: The properties on the AIS clock (as checked on both SCGs).
        step_s: The common step (the AIS traces').
        situations: One entry per situation of the ODD.
    """

    properties: tuple[str, ...]
    step_s: float
    situations: tuple[SituationVerdict, ...]

    @property
    def agreement(self) -> tuple[int, int]:
        """``(verdicts the two sides agree on, verdicts)`` over situations seen on both."""
        pairs = [v for s in self.situations if s.rows[0] > 0 and s.rows[1] > 0 for v in s.violated]
        return sum(a == b for a, b in pairs), len(pairs)

    def as_dict(self) -> dict[str, object]:
        """Plain data for JSON."""
        agree, total = self.agreement
        return {
            "properties": list(self.properties),
            "step_s": self.step_s,
            "agree": agree,
            "verdicts_seen_on_both": total,
            "situations": [s.as_dict() for s in self.situations],
        }


def thin(traces: pd.DataFrame, every: int) -> pd.DataFrame:
    """Every ``every``-th row of each episode (from its first), and every failure row.

    >>> t = pd.DataFrame({"episode": [0] * 6, "step": range(6), "failure": [""] * 5 + ["f1"]})
    >>> kept = thin(t, 2)
    >>> kept["step"].tolist(), kept["failure"].tolist()
    ([0, 1, 2, 3], ['', '', '', 'f1'])
    """
    if every <= 1:
        return traces.reset_index(drop=True)
    first = traces.groupby("episode", sort=False)["step"].transform("min")
    offset = traces["step"].to_numpy() - first.to_numpy()
    failed = traces["failure"].astype(str).to_numpy() != ""
    kept = traces.loc[(offset % every == 0) | failed].copy()
    kept["step"] = kept.groupby("episode", sort=False).cumcount()
    out: pd.DataFrame = kept.reset_index(drop=True)
    return out


def on_clock(prop: str, ratio: float) -> Property:
    """``prop`` with each path bound of ``k`` steps made ``ceil(k * ratio)`` steps (at least 1).

    ``ratio`` is the scenario's step over the common one (1 s / 60 s: 1/60). A next-step or
    unbounded path is kept as written.

    >>> str(on_clock('P<=0.15 [ F<=120 "f1" ]', 1 / 60))
    'P<=0.15 [ F<=2 "f1" ]'
    """
    parsed = parse_property(prop)
    path = parsed.path
    bound: int | None = getattr(path, "bound", None)
    if bound is None:
        return parsed
    steps = max(1, math.ceil(bound * ratio - 1e-9))
    return dataclasses.replace(parsed, path=dataclasses.replace(path, bound=steps))  # type: ignore[arg-type]


def compare_verdicts(
    odd: ODD,
    ais: pd.DataFrame,
    simulated: pd.DataFrame,
    properties: Sequence[str],
    *,
    ais_step_s: float,
    sim_step_s: float,
) -> VerdictComparison:
    """Learn an augmented SCG from each side and check ``properties`` on both, per situation.

    Args:
        odd: The ODD both sides are classified in.
        ais: Own-ship traces of ``save-odd ais``.
        simulated: Traces of the simulator (``simulate_traces``).
        properties: PCTL properties, their step bounds in the simulator's steps.
        ais_step_s: The AIS traces' step (the common clock).
        sim_step_s: The simulator's time step.
    """
    from save_odd.engine import check
    from save_odd.maritime.ais.occupancy import occupancy
    from save_odd.scg import AugmentedSCG

    every = max(1, round(ais_step_s / sim_step_s))
    sim = thin(simulated, every)
    props = [on_clock(p, sim_step_s / ais_step_s) for p in properties]
    sides = [AugmentedSCG.from_traces(odd, t) for t in (ais, sim)]
    results = [check(scg, props) for scg in sides]
    occ = [occupancy(t, odd) for t in (ais, sim)]
    inside = [max(sum(o.rows), 1) for o in occ]
    where = [{sid: i for i, sid in enumerate(r.situations)} for r in results]
    rows = []
    for k, s in enumerate(odd.situations):
        idx = [w[s.id] for w in where]
        values = np.array([r.values[i] for r, i in zip(results, idx, strict=True)])
        bad = np.array([r.violated[i] for r, i in zip(results, idx, strict=True)], dtype=bool)
        rows.append(
            SituationVerdict(
                situation=s.id,
                rows=(occ[0].rows[k], occ[1].rows[k]),
                share=(occ[0].rows[k] / inside[0], occ[1].rows[k] / inside[1]),
                values=tuple((float(a), float(b)) for a, b in values.T),
                violated=tuple((bool(a), bool(b)) for a, b in bad.T),
            )
        )
    return VerdictComparison(tuple(str(p) for p in props), float(ais_step_s), tuple(rows))


def plot_verdicts(comparison: VerdictComparison, path: Path) -> None:
    """Occupancy and each property's value per situation, AIS beside the simulator (PNG)."""
    plt = pyplot()
    sits = comparison.situations
    x = np.arange(len(sits))
    n = 1 + len(comparison.properties)
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.4 * n), sharex=True)
    axes = np.atleast_1d(axes)
    for k, (label, colour) in enumerate((("AIS", "tab:blue"), ("simulator", "tab:orange"))):
        axes[0].bar(x + (k - 0.5) * 0.4, [s.share[k] for s in sits], 0.4, label=label, color=colour)
        for j in range(len(comparison.properties)):
            vals = [s.values[j][k] for s in sits]
            seen = [s.rows[k] > 0 for s in sits]
            axes[1 + j].scatter(
                x[seen], np.asarray(vals)[seen], label=label, color=colour, marker="os"[k]
            )
    axes[0].set_ylabel("share of in-ODD rows")
    axes[0].legend(frameon=False)
    for j, prop in enumerate(comparison.properties):
        axes[1 + j].set_ylabel("value")
        axes[1 + j].set_title(prop, fontsize=9)
        bound = parse_property(prop).bound
        if bound is not None:
            axes[1 + j].axhline(bound, color="grey", lw=0.8, ls="--")
    axes[-1].set_xticks(x, [s.situation for s in sits], rotation=90)
    agree, total = comparison.agreement
    fig.suptitle(
        f"AIS vs calibrated simulator, {comparison.step_s:g} s steps: "
        f"{agree} of {total} verdicts agree (situations seen on both)",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120, format="png")
    plt.close(fig)
