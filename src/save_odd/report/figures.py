"""Figures a person wants to look at: criticality heatmaps, SCG graphs, RQ1, RQ2 and RQ3 plots."""

from __future__ import annotations

import io
import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from save_odd.engine import CheckResult
from save_odd.scg import AugmentedSCG

__all__ = [
    "agent_of",
    "criticality_heatmap",
    "png_bytes",
    "rq1_figure",
    "rq2_figure",
    "rq3_figure",
    "scg_graph",
    "sweep_figure",
]

_ARM_COLOURS = {"baseline": "tab:red", "cautious": "tab:green", "save": "tab:blue"}


def agent_of(summary: Mapping[str, Any]) -> str:
    """What a campaign summary calls one system: its ``agent``, else ``ship``.

    Summaries made before they named it were all maritime.

    >>> agent_of({"agent": "vehicle"}), agent_of({})
    ('vehicle', 'ship')
    """
    return str(summary.get("agent", "ship"))


def png_bytes(fig: Figure, *, dpi: int = 110) -> bytes:
    """Render a figure to PNG bytes and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def criticality_heatmap(scg: AugmentedSCG, result: CheckResult, *, title: str = "") -> Figure:
    """Criticality over the ODD's attributes, one panel per combination of the others.

    The first two attributes are rows and columns; cells outside the grid (excluded) are
    blank. Without an ODD, one bar per situation.
    """
    crit = result.criticality
    odd = scg.odd
    if odd is None or len(odd.attributes) < 2 or len(odd.situations) != scg.n_situations:
        fig, ax = plt.subplots(figsize=(max(4.0, 0.4 * scg.n_situations), 3))
        ax.bar(
            range(scg.n_situations), crit, color=["tab:red" if c > 0 else "tab:gray" for c in crit]
        )
        ax.set_xticks(range(scg.n_situations), scg.situations, rotation=90)
        ax.set_ylabel("criticality")
        ax.set_title(title or "criticality per situation")
        return fig
    rows_attr, cols_attr, *rest = odd.attributes
    panels = list(itertools.product(*(a.values for a in rest))) or [()]
    vmax = max(float(crit.max()), 0.01)
    ncol = min(len(panels), 3)
    nrow = math.ceil(len(panels) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 3.0 * nrow), squeeze=False)
    lookup = {s.values: s for s in odd.situations}
    image = None
    for k, panel in enumerate(panels):
        ax = axes[k // ncol][k % ncol]
        grid = np.full((len(rows_attr.values), len(cols_attr.values)), np.nan)
        for i, rv in enumerate(rows_attr.values):
            for j, cv in enumerate(cols_attr.values):
                s = lookup.get((rv, cv, *panel))
                if s is not None:
                    grid[i, j] = crit[s.index]
                    sunk = s.id in scg.sinks
                    ax.text(
                        j,
                        i,
                        f"{s.id}{' (sink)' if sunk else ''}\n{crit[s.index]:.3g}",
                        ha="center",
                        va="center",
                        fontsize=7,
                        color="white" if crit[s.index] > 0.6 * vmax else "black",
                    )
        image = ax.imshow(grid, cmap="Reds", vmin=0, vmax=vmax)
        ax.set_xticks(range(len(cols_attr.values)), cols_attr.values)
        ax.set_yticks(range(len(rows_attr.values)), rows_attr.values)
        ax.set_xlabel(cols_attr.name)
        if k % ncol == 0:
            ax.set_ylabel(rows_attr.name)
        ax.set_title(
            ", ".join(f"{a.name}={v}" for a, v in zip(rest, panel, strict=True)), fontsize=9
        )
    for k in range(len(panels), nrow * ncol):
        axes[k // ncol][k % ncol].axis("off")
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.8, label="criticality")
    fig.suptitle(title or "criticality over the ODD")
    return fig


def scg_graph(
    scg: AugmentedSCG,
    result: CheckResult | None = None,
    *,
    title: str = "",
    min_probability: float = 0.02,
) -> Figure:
    """The augmented SCG as a graph: situations on a circle, failures on the right.

    Edges of at least ``min_probability``, width by probability; critical situations red,
    sinks black squares.
    """
    n, k = scg.n_situations, len(scg.failures)
    angle = np.linspace(0.5 * np.pi, -1.5 * np.pi, n, endpoint=False)  # clockwise from top
    pos = np.zeros((n + k, 2))
    pos[:n, 0], pos[:n, 1] = np.cos(angle), np.sin(angle)
    pos[n:, 0] = 1.9
    pos[n:, 1] = np.linspace(0.6, -0.6, k) if k > 1 else 0.0
    P = scg.dense_matrix()
    fig, ax = plt.subplots(figsize=(7, 5.5))
    for i in range(n):
        for j in (int(t) for t in np.flatnonzero(P[i] >= min_probability)):
            if i == j:
                continue
            color = "tab:red" if j >= n else "tab:blue"
            ax.annotate(
                "",
                xy=pos[j],
                xytext=pos[i],
                arrowprops={
                    "arrowstyle": "-|>",
                    "lw": 0.3 + 3 * P[i, j],
                    "color": color,
                    "alpha": 0.25 + 0.6 * P[i, j],
                    "shrinkA": 9,
                    "shrinkB": 9,
                    "connectionstyle": "arc3,rad=0.12",
                },
            )
    crit = result.criticality if result is not None else np.zeros(n)
    for i, s in enumerate(scg.situations):
        sunk = s in scg.sinks
        face = "black" if sunk else ("tab:red" if crit[i] > 0 else "white")
        ax.scatter(
            [pos[i, 0]],
            [pos[i, 1]],
            s=420,
            c=face,
            edgecolors="black",
            marker="s" if sunk else "o",
            zorder=3,
        )
        ax.text(
            pos[i, 0],
            pos[i, 1],
            s,
            ha="center",
            va="center",
            fontsize=7,
            zorder=4,
            color="white" if sunk or crit[i] > 0 else "black",
        )
    for j, f in enumerate(scg.failures):
        x, y = pos[n + j]
        ax.scatter([x], [y], s=520, c="gold", edgecolors="black", marker="D", zorder=3)
        ax.text(x, y, f, ha="center", va="center", fontsize=8, zorder=4)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(
        title or "augmented SCG (red: critical, black square: sink, diamond: failure)", fontsize=9
    )
    return fig


def rq1_figure(rows: Sequence[Mapping[str, Any]], *, title: str = "RQ1") -> Figure:
    """Worst criticality per variant, coloured by whether SAVE recovered safety."""
    ids = [int(r["id"]) for r in rows]
    worst = [float(r["worst_criticality"]) for r in rows]
    colours = [
        "tab:gray" if r.get("vacuous") else ("tab:green" if r["success"] else "tab:red")
        for r in rows
    ]
    fig, ax = plt.subplots(figsize=(max(5.0, 0.35 * len(rows)), 3.2))
    ax.bar(ids, worst, color=colours)
    for x, r in zip(ids, rows, strict=True):
        ax.text(x, 0, str(len(r["avoided"])), ha="center", va="bottom", fontsize=7, color="white")
    ax.set_xlabel("variant (number in bar: situations sunk)")
    ax.set_ylabel("worst criticality before SAVE")
    ax.set_title(
        f"{title}: green = safe again, red = not within the sink limit, gray = vacuous", fontsize=9
    )
    return fig


def rq3_figure(rows: Sequence[Mapping[str, Any]], *, title: str = "RQ3") -> Figure:
    """Seconds against situations, log-log, one line per (engine, task, variant)."""
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    groups: dict[tuple[str, str, str], list[tuple[int, float, bool]]] = {}
    for r in rows:
        key = (str(r["engine"]), str(r["task"]), str(r["variant"]))
        groups.setdefault(key, []).append(
            (int(r["situations"]), float(r["seconds"]), bool(r.get("extrapolated", False)))
        )
    for (engine, task, variant), pts in sorted(groups.items()):
        pts.sort()
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        label = f"{engine} {task} ({variant})"
        if engine == "prism-authors":
            label = "authors' PRISM, once per situation (their machine)"
        style = "--" if variant == "sparse" else "-"
        ax.plot(xs, ys, style, marker="o", ms=3, label=label)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("situations")
    ax.set_ylabel("seconds")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    ax.set_title(title, fontsize=9)
    return fig


def _err(value: float, ci: Sequence[float] | None) -> tuple[float, float]:
    return (0.0, 0.0) if ci is None else (value - float(ci[0]), float(ci[1]) - value)


def rq2_figure(summary: Mapping[str, Any]) -> Figure:
    """Failures per ship-episode of each arm with its 95 % interval, and SAVE minus baseline.

    Where the SAVE arm recorded it (``in_force``), a third panel: the share of SAVE's
    ship-steps under each controller, with its failures and their rate per 1,000 ship-steps.
    """
    arms = list(summary["arms"])
    who = agent_of(summary)
    record = summary["arms"].get("save", {}).get("in_force")
    ratios = [max(2, len(arms)), 1.3, *([2.4] if record else [])]
    fig, axes = plt.subplots(
        1,
        len(ratios),
        figsize=(7.5 + (3.6 if record else 0.0), 3.2),
        gridspec_kw={"width_ratios": ratios},
    )
    ax, bx = axes[0], axes[1]
    for k, arm in enumerate(arms):
        a = summary["arms"][arm]
        lo, hi = _err(float(a["rate"]), a.get("ci95"))
        ax.errorbar(
            [k],
            [a["rate"]],
            yerr=[[lo], [hi]],
            fmt="o",
            capsize=6,
            color=_ARM_COLOURS.get(arm, f"C{k + 2}"),
        )
    ax.set_xticks(range(len(arms)), arms)
    ax.set_xlim(-0.6, len(arms) - 0.4)
    ax.set_ylim(bottom=0)
    ax.set_ylabel(f"failures (f1 + f2) per {who}-episode")
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_title(
        f"{summary['replicates']} replicates x {summary['ships']} {who}s, 95 % t intervals",
        fontsize=9,
    )
    d = summary["difference"]
    if d.get("value") is not None:
        lo, hi = _err(float(d["value"]), d.get("ci95"))
        bx.errorbar([0], [d["value"]], yerr=[[lo], [hi]], fmt="s", capsize=6, color="black")
    bx.axhline(0.0, color="gray", lw=0.8)
    bx.set_xticks([0], ["SAVE - baseline"])
    bx.set_xlim(-0.8, 0.8)
    p = summary.get("p_value")
    bx.set_title("paired difference" + ("" if p is None else f", p = {p:.3g}"), fontsize=9)
    bx.grid(True, axis="y", alpha=0.3)
    if record:
        _in_force_panel(axes[2], record, who)
    fig.tight_layout()
    return fig


def _in_force_panel(cx: Any, record: Mapping[str, Mapping[str, Any]], who: str) -> None:
    """Bars: each controller's share of SAVE's ``who``-steps; labels: failures, rate per 1,000."""
    names = sorted(record, key=lambda n: -int(record[n]["ship_steps"]))
    total = sum(int(record[n]["ship_steps"]) for n in names) or 1
    shares = [int(record[n]["ship_steps"]) / total for n in names]
    cx.barh(range(len(names)), shares, color=_ARM_COLOURS.get("save", "C0"), alpha=0.7)
    for k, name in enumerate(names):
        rate = record[name].get("per_1000_ship_steps")
        label = f" {record[name]['failures']}" + ("" if rate is None else f" ({rate:.2f}/1k)")
        cx.text(shares[k], k, label, va="center", fontsize=7)
    cx.set_yticks(range(len(names)), [str(n) for n in names], fontsize=7)
    cx.invert_yaxis()
    cx.set_xlim(0, 1.35)
    cx.set_xlabel(f"share of SAVE's {who}-steps", fontsize=8)
    cx.set_title("SAVE: controller in force, failures", fontsize=9)


def sweep_figure(data: Mapping[str, Any]) -> Figure:
    """Failure rate against perturbation strength, baseline and SAVE, with 95 % bands."""
    points = data["points"]
    xs = [float(p["strength"]) for p in points]
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    arms = list(points[0]["arms"]) if points else []
    who = agent_of(points[0] if points else {})
    for k, arm in enumerate(arms):
        ys = [float(p["arms"][arm]["rate"]) for p in points]
        color = _ARM_COLOURS.get(arm, f"C{k + 2}")
        ax.plot(xs, ys, marker="o", color=color, label=arm)
        cis = [p["arms"][arm].get("ci95") for p in points]
        if all(c is not None for c in cis):
            ax.fill_between(
                xs, [c[0] for c in cis], [c[1] for c in cis], color=color, alpha=0.2, lw=0
            )
    ax.set_xlabel(f"{data['perturbation']} factor (from t = {data['at_s']:g} s)")
    ax.set_ylabel(f"failures (f1 + f2) per {who}-episode")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    reps = points[0]["replicates"] if points else 0
    ships = points[0]["ships"] if points else 0
    ax.set_title(
        f"failure rate against drift ({reps} replicates x {ships} {who}s per point, 95 % bands)",
        fontsize=9,
    )
    return fig
