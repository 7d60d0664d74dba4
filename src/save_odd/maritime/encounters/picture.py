"""A picture of one encounter run: every ship's track, the closest point, breaches and failures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from save_odd.maritime.encounters.run import CaseRun
from save_odd.maritime.judge import Verdict

__all__ = ["plot_case"]


def plot_case(run: CaseRun, verdict: Verdict | None, path: str | Path) -> Path:
    """Draw the tracks of ``run`` as a PNG (own ship blue, targets grey, a dot every minute).

    The closest approach is joined by a dashed line; ``f2`` steps are red crosses; each
    COLREGs breach of ``verdict`` is a black square where own ship was at that time.

    Returns:
        The path written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.5, 6.5), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    minute = max(1, round(60.0 / run.dt))
    for j in range(1, run.x.shape[1]):
        ax.plot(run.x[:, j], run.y[:, j], color="0.45", lw=1.0)
        ax.plot(run.x[::minute, j], run.y[::minute, j], ".", color="0.45", ms=3)
        ax.annotate(run.case.targets[j - 1].name, (run.x[0, j], run.y[0, j]), fontsize=7)
    ax.plot(run.x[:, 0], run.y[:, 0], color="tab:blue", lw=2.0, label=f"MASS {run.design.label}")
    ax.plot(run.x[::minute, 0], run.y[::minute, 0], ".", color="tab:blue", ms=3)
    gx, gy = run.case.goal
    ax.scatter([gx], [gy], marker="*", s=80, color="tab:blue", alpha=0.4, label="goal")
    if run.x.shape[1] > 1:
        d = run.distance_m
        k, c = (int(i) for i in np.unravel_index(int(np.argmin(d)), d.shape))
        ax.plot([run.x[k, 0], run.x[k, c + 1]], [run.y[k, 0], run.y[k, c + 1]], "k--", lw=0.8,
                label=f"closest {d[k, c]:.0f} m at {run.t[k]:.0f} s")  # fmt: skip
    f2 = np.flatnonzero(run.failure == 2)
    if f2.size:
        ax.scatter(run.x[f2, 0], run.y[f2, 0], marker="x", color="red", s=30, label="f2")
    if verdict is not None and verdict.violations:
        idx = [int(np.searchsorted(run.t, v.time_s)) for v in verdict.violations]
        idx = [min(i, run.t.size - 1) for i in idx]
        ax.scatter(run.x[idx, 0], run.y[idx, 0], marker="s", facecolors="none", edgecolors="k",
                   s=60, label="COLREGs breach")  # fmt: skip
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(f"{run.case.name} ({run.case.format})", fontsize=9)
    ax.legend(loc="best", fontsize=7)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format="png")
    return out
