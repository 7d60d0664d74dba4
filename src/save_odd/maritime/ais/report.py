"""Figures of the AIS pipeline: track map, situations seen, critical situations, row support."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from save_odd.domain.defaults import AIS_PROPERTIES
from save_odd.lazy import pyplot
from save_odd.odd import ODD

if TYPE_CHECKING:
    from save_odd.scg import AugmentedSCG

__all__ = [
    "DEFAULT_PROPERTIES",
    "THIN_ROW",
    "Criticality",
    "ReportFiles",
    "check_criticality",
    "plot_criticality",
    "plot_row_support",
    "plot_situation_distribution",
    "plot_track_map",
    "situation_counts",
    "write_report",
]

THIN_ROW = 30
"""Rows resting on fewer observed transitions than this are thin: their intervals are drawn."""
DEFAULT_PROPERTIES: tuple[str, ...] = AIS_PROPERTIES
"""Per-situation property checked for the criticality figure
(:data:`~save_odd.domain.defaults.AIS_PROPERTIES`)."""


@dataclass(frozen=True)
class Criticality:
    """Per-situation values of a checked property, most critical first.

    Attributes:
        property: The property checked.
        ranking: ``(situation id, name, value, criticality)`` from the most critical down.
        message: Why there are no values (``engine.check`` missing or failing), else ``""``.
    """

    property: str
    ranking: tuple[tuple[str, str, float, float], ...]
    message: str = ""


@dataclass(frozen=True)
class ReportFiles:
    """The figures written and what the criticality check said."""

    files: tuple[Path, ...]
    criticality: Criticality | None


def plot_track_map(steps: pd.DataFrame | None, traces: pd.DataFrame, path: Path) -> Path:
    """All resampled tracks on plain lon/lat axes; own ships coloured, failures marked.

    Without ``steps`` (every vessel's resampled positions) only the own ships of the traces
    are drawn.
    """
    plt = pyplot()
    from matplotlib.collections import LineCollection

    fig, ax = plt.subplots(figsize=(11, 6.5))
    if steps is None:
        s = traces.sort_values(["track", "episode", "step"], kind="stable")
    else:
        s = steps.sort_values(["track", "k"], kind="stable")
    tr = s["track"].to_numpy()
    lon, lat = s["lon"].to_numpy(), s["lat"].to_numpy()
    same = (tr[1:] == tr[:-1]) & (np.abs(lon[1:] - lon[:-1]) < 180)
    seg = np.stack(
        [np.column_stack([lon[:-1], lat[:-1]]), np.column_stack([lon[1:], lat[1:]])], axis=1
    )[same]
    own = np.isin(tr[:-1][same], traces["track"].unique()) if len(traces) else np.zeros(0, bool)
    ax.scatter(
        lon,
        lat,
        s=0.3,
        c="0.75",
        lw=0,
        label="all vessels (resampled)" if steps is not None else "own-ship positions",
    )
    ax.add_collection(LineCollection(seg[~own], colors="0.6", linewidths=0.4))
    ax.add_collection(
        LineCollection(seg[own], colors="tab:blue", linewidths=0.8, label="own-ship tracks")
    )
    fail = traces[traces["failure"].astype(str) != ""] if len(traces) else traces
    for name, colour in (("f1", "tab:orange"), ("f2", "tab:red")):
        f = fail[fail["failure"] == name] if len(fail) else fail
        if len(f):
            ax.scatter(f["lon"], f["lat"], s=14, c=colour, marker="x", label=f"{name} ({len(f)})")
    ax.set_xlabel("longitude (°)")
    ax.set_ylabel("latitude (°)")
    ax.set_title(f"AIS tracks: {s['mmsi'].nunique():,} vessels, {s['track'].nunique():,} tracks")
    ax.autoscale()
    ax.legend(loc="lower left", fontsize=8, markerscale=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def situation_counts(traces: pd.DataFrame, odd: ODD) -> pd.DataFrame:
    """Rows and failures per situation (``out of ODD`` last), indexed by situation id."""
    idx = odd.classify_columns(
        {c: traces[c].to_numpy() for c in ("count_a", "count_b", "ttc_s")}
    ).index
    ids = [s.id for s in odd.situations] + ["out of ODD"]
    names = [s.name for s in odd.situations] + ["out of ODD"]
    pos = np.where(idx < 0, len(odd.situations), idx)
    n = len(ids)
    fail = traces["failure"].astype(str).to_numpy()
    data = {"name": names, "rows": np.bincount(pos, minlength=n)}
    for f in odd.failures:
        data[f] = np.bincount(pos[fail == f], minlength=n)
    return pd.DataFrame(data, index=pd.Index(ids, name="situation"))


def plot_situation_distribution(traces: pd.DataFrame, odd: ODD, path: Path) -> Path:
    """How often each situation was seen, and where the failures happened."""
    plt = pyplot()
    table = situation_counts(traces, odd)
    fig, ax = plt.subplots(figsize=(11, 5))
    x = np.arange(len(table))
    ax.bar(x, table["rows"], color="tab:blue", label="rows")
    bottom = np.zeros(len(table))
    for f, colour in zip(odd.failures, ("tab:orange", "tab:red", "tab:purple"), strict=False):
        ax.bar(x, table[f], bottom=bottom, color=colour, label=f"{f} rows")
        bottom += table[f].to_numpy()
    ax.set_yscale("symlog", linthresh=10)
    short = {"none": "0", "low": "lo", "high": "hi", "short": "S", "long": "L"}
    labels = [
        f"{i}\n" + "/".join(short.get(v.split("=")[-1], v.split("=")[-1]) for v in n.split(","))
        if i != n
        else "out of\nODD"
        for i, n in zip(table.index, table["name"], strict=True)
    ]
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_xlabel(
        "situation: density A / density B / TTC (0 none, lo low, hi high; S short, L long)"
    )
    ax.set_ylabel("trace rows")
    ax.set_title(f"Situations seen ({len(traces):,} own-ship steps)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def check_criticality(scg: AugmentedSCG, prop: str = DEFAULT_PROPERTIES[0]) -> Criticality:
    """Check ``prop`` in every situation with ``save_odd.engine.check``, most critical first.

    Situations are ranked by criticality (the violation degree of a bounded property), then by
    the property's value. Never raises: when the engine is not available, or the check fails,
    the result carries an empty ranking and a message saying why.
    """
    try:
        from save_odd.engine import check
    except ImportError as exc:
        return Criticality(prop, (), f"save_odd.engine.check is not available ({exc})")
    try:
        result = check(scg, [prop])
        values = np.asarray(result.values, dtype=np.float64).reshape(scg.n_situations, -1)[:, 0]
        crit = np.asarray(result.criticality, dtype=np.float64).reshape(-1)
        if crit.shape != values.shape:
            crit = np.zeros_like(values)
    except Exception as exc:  # the engine's own errors are reported, not fatal to the report
        return Criticality(prop, (), f"check failed: {type(exc).__name__}: {exc}")
    order = np.lexsort((-values, -crit))
    return Criticality(
        prop,
        tuple((scg.situations[i], scg.names[i], float(values[i]), float(crit[i])) for i in order),
    )


def plot_criticality(criticality: Criticality, path: Path, top: int = 17) -> Path:
    """Bar chart of the checked property per situation, most critical first."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(10, 5))
    if criticality.ranking:
        rank = criticality.ranking[:top]
        y = np.arange(len(rank))[::-1]
        ax.barh(y, [r[2] for r in rank], color="0.8", label="value")
        ax.barh(y, [r[3] for r in rank], height=0.4, color="tab:red", label="criticality")
        ax.set_yticks(y, [f"{r[0]}: {r[1]}" for r in rank], fontsize=7)
        ax.set_xlabel(criticality.property)
        ax.legend(loc="lower right")
        ax.set_title("Critical situations of the learned SCG")
    else:
        ax.text(
            0.5,
            0.5,
            f"no criticality values:\n{criticality.message}",
            ha="center",
            va="center",
            wrap=True,
        )
        ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def plot_row_support(scg: AugmentedSCG, path: Path, confidence: float = 0.95) -> Path:
    """Transitions each row rests on, and each row's failure probabilities with intervals.

    Rows resting on fewer than :data:`THIN_ROW` transitions are drawn in orange; the lower
    panel shows the point estimate and the ``confidence`` interval of ``s -> failure``.
    """
    plt = pyplot()
    totals = scg.row_totals()
    lo, hi = scg.intervals(confidence)
    n = scg.n_situations
    x = np.arange(n)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
    thin = totals < THIN_ROW
    ax1.bar(x, np.maximum(totals, 0.5), color=np.where(thin, "tab:orange", "tab:blue"))
    ax1.set_yscale("log")
    ax1.axhline(THIN_ROW, color="0.4", ls="--", lw=0.8)
    ax1.set_ylabel("observed transitions")
    ax1.set_title(f"Row support (orange: fewer than {THIN_ROW} transitions)")
    width = 0.8 / max(len(scg.failures), 1)
    for m, f in enumerate(scg.failures):
        j = scg.index(f)
        est = _column(scg.matrix, j)[:n]  # every storage, no dense copy
        err = np.vstack([est - _column(lo, j)[:n], _column(hi, j)[:n] - est]).clip(min=0)
        ax2.errorbar(
            x - 0.4 + width * (m + 0.5),
            est,
            yerr=err,
            fmt="o",
            ms=3,
            capsize=2,
            label=f"P(s → {f})",
        )
    ax2.set_ylabel(f"probability ({confidence:.0%} interval)")
    ax2.set_xticks(x, list(scg.situations), fontsize=7)
    ax2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def write_report(
    traces: pd.DataFrame,
    steps: pd.DataFrame | None,
    odd: ODD,
    out_dir: Path,
    *,
    scg: AugmentedSCG | None = None,
    properties: Sequence[str] = DEFAULT_PROPERTIES,
) -> ReportFiles:
    """Write the four figures (PNG) into ``out_dir``; learn the SCG from ``traces`` if not given.

    Returns:
        The files written and the criticality of the first property (with a message instead
        of values when ``save_odd.engine.check`` is not available).
    """
    from save_odd.scg import AugmentedSCG

    out_dir.mkdir(parents=True, exist_ok=True)
    model = scg if scg is not None else AugmentedSCG.from_traces(odd, traces)
    crit = check_criticality(model, properties[0]) if properties else None
    files = [
        plot_track_map(steps, traces, out_dir / "ais_tracks.png"),
        plot_situation_distribution(traces, odd, out_dir / "ais_situations.png"),
        plot_row_support(model, out_dir / "ais_row_support.png"),
    ]
    if crit is not None:
        files.append(plot_criticality(crit, out_dir / "ais_critical.png"))
    return ReportFiles(tuple(files), crit)


def _column(matrix: Any, j: int) -> NDArray[np.float64]:
    """Column ``j`` of a dense, CSR, rank-one or :class:`SparseBound` matrix."""
    if isinstance(matrix, np.ndarray):
        return np.asarray(matrix[:, j], dtype=np.float64)
    if hasattr(matrix, "column"):
        return np.asarray(matrix.column(j), dtype=np.float64)
    unit = np.zeros(matrix.shape[0])
    unit[j] = 1.0
    return np.asarray(matrix @ unit, dtype=np.float64)
