"""Pictures of an episode: trajectories with encounters and failures (PNG), an animation (GIF)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from save_odd.maritime.colregs import KIND_CROSSING, KIND_HEAD_ON, KIND_OVERTAKING
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.perturbations import Perturbation
from save_odd.maritime.scenario import Scenario
from save_odd.maritime.simulator import MaritimeSim, Recording
from save_odd.maritime.slots import TYPE_A, TYPE_B

__all__ = ["animate_episode", "plot_trajectories", "record_episode"]

_JUMP_M = 400.0  # a move longer than this in one step is a respawn or scene reset: break the line
_COLOURS = {TYPE_A: "tab:orange", TYPE_B: "tab:green"}
_ENCOUNTER_MARK = {KIND_HEAD_ON: ("o", "head-on"), KIND_CROSSING: ("^", "crossing"),
                   KIND_OVERTAKING: ("s", "overtaking")}  # fmt: skip


def record_episode(
    scenario: Scenario,
    controller: ControllerDesign,
    *,
    seed: int,
    steps: int | None = None,
    perturbations: Sequence[Perturbation] | None = None,
) -> Recording:
    """Simulate one episode and keep every position, encounter and failure.

    Args:
        scenario: The scenario.
        controller: The MASS controller.
        seed: Simulation seed.
        steps: Steps (None: the scenario's horizon).
        perturbations: Perturbations (None: the scenario's own).

    Returns:
        The recording of episode 0.
    """
    sim = MaritimeSim(scenario, controller, 1, seed, perturbations=perturbations)
    rec = sim.run(steps, record=[0]).recording
    assert rec is not None  # record=[0] always records
    return rec


def _broken(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[NDArray[Any], NDArray[Any]]:
    """Copies of a path with NaN where it jumps, so a plot does not draw the jump."""
    jump = np.hypot(np.diff(x), np.diff(y)) > _JUMP_M
    xs, ys = x.astype(float).copy(), y.astype(float).copy()
    xs[1:][jump], ys[1:][jump] = np.nan, np.nan
    return xs, ys


def _episode_axes(
    recording: Recording, episode: int, size: tuple[float, float]
) -> tuple[Any, Any, NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """A figure with one axes for an episode, and its ``x``, ``y``, ``active`` (step, slot)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=100)
    FigureCanvasAgg(fig)
    x, y = recording.x[:, episode], recording.y[:, episode]
    return fig, fig.add_subplot(1, 1, 1), x, y, recording.active[:, episode]


def _save(path: str | Path, write: Callable[[Path], object]) -> Path:
    """``write(path)``, its folder made first if need be; returns the path written."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    write(out)
    return out


def plot_trajectories(
    recording: Recording,
    path: str | Path,
    *,
    episode: int = 0,
    title: str | None = None,
) -> Path:
    """Draw an episode's trajectories, marking COLREGs encounters and failures, as a PNG.

    The MASS is blue, type A vessels orange, type B green. An encounter is marked where the
    MASS first classifies a vessel as head-on (circle), crossing (triangle) or overtaking
    (square); a failure is a red star (``f1``) or a red cross (``f2``).

    Args:
        recording: A recording (see :func:`record_episode`).
        path: The PNG file.
        episode: Which recorded episode (position in ``recording.episodes``).
        title: Figure title.

    Returns:
        The path written.
    """
    fig, ax, x, y, act = _episode_axes(recording, episode, (7.5, 7.0))
    for j in range(1, x.shape[1]):
        if not act[:, j].any():
            continue
        xs, ys = _broken(np.where(act[:, j], x[:, j], np.nan), np.where(act[:, j], y[:, j], np.nan))
        ax.plot(xs, ys, color=_COLOURS[int(recording.kind[j])], lw=0.8, alpha=0.7)
    mx, my = _broken(x[:, 0], y[:, 0])
    ax.plot(mx, my, color="tab:blue", lw=2.0, label="MASS")
    goal = recording.goal[:, episode]
    ax.scatter(goal[:, 0], goal[:, 1], marker="*", s=60, color="tab:blue", alpha=0.3)
    enc = recording.encounter[:, episode]
    started = (enc > 0) & act & np.vstack([np.ones((1, enc.shape[1]), bool), enc[:-1] != enc[1:]])
    for code, (marker, name) in _ENCOUNTER_MARK.items():
        te, je = np.nonzero(started & (enc == code))
        if te.size:
            ax.scatter(x[te, je], y[te, je], marker=marker, s=30, facecolors="none",
                       edgecolors="black", lw=0.8, label=name)  # fmt: skip
    fail = recording.failure[:, episode]
    for code, marker, name in ((1, "*", "f1: TTC too short"), (2, "X", "f2: near collision")):
        t = np.flatnonzero(fail == code)
        if t.size:
            ax.scatter(x[t, 0], y[t, 0], marker=marker, s=140, color="red", label=name, zorder=5)
    ax.plot([], [], color=_COLOURS[TYPE_A], label="type A")
    ax.plot([], [], color=_COLOURS[TYPE_B], label="type B")
    ax.set_aspect("equal")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title or f"episode {recording.episodes[episode]}")
    ax.legend(loc="upper right", fontsize=7)
    return _save(path, lambda out: fig.savefig(out, format="png"))


def animate_episode(
    recording: Recording,
    path: str | Path,
    *,
    episode: int = 0,
    every: int | None = None,
    fps: int = 10,
    perception_m: float | None = None,
) -> Path:
    """Animate an episode as a GIF (one frame every ``every`` steps).

    Args:
        recording: A recording (see :func:`record_episode`).
        path: The GIF file.
        episode: Which recorded episode.
        every: Steps per frame (None: about 100 frames in all).
        fps: Frames per second.
        perception_m: Draw the MASS's perception circle of this radius.

    Returns:
        The path written.
    """
    from matplotlib.animation import FuncAnimation, PillowWriter
    from matplotlib.patches import Circle

    fig, ax, x, y, act = _episode_axes(recording, episode, (6.0, 6.0))
    length = recording.length[:, episode]
    fail = recording.failure[:, episode]
    shown = np.where(act, x, np.nan)
    lo = np.nanmin([np.nanmin(np.where(act, x, np.nan)), np.nanmin(np.where(act, y, np.nan))])
    hi = np.nanmax([np.nanmax(shown), np.nanmax(np.where(act, y, np.nan))])
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_aspect("equal")
    colours = ["tab:blue"] + [_COLOURS[int(k)] for k in recording.kind[1:]]
    dots = ax.scatter(x[0], y[0], c=colours, s=10)
    circle = Circle((x[0, 0], y[0, 0]), perception_m or 0.0, fill=False, ls="--", lw=0.6)
    if perception_m:
        ax.add_patch(circle)
    label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9)
    step = max(1, x.shape[0] // 100) if every is None else max(1, every)
    frames = list(range(0, x.shape[0], step))

    def draw(k: int) -> tuple[Any, ...]:
        t = frames[k]
        xy = np.column_stack([np.where(act[t], x[t], np.nan), np.where(act[t], y[t], np.nan)])
        dots.set_offsets(xy)
        dots.set_sizes(np.clip(length[t] / 6.0, 6.0, 60.0))
        circle.center = (x[t, 0], y[t, 0])
        recent = fail[max(0, t - step + 1) : t + 1]
        hit = recent[recent > 0]
        label.set_text(f"step {t}" + (f"   f{int(hit[-1])}!" if hit.size else ""))
        label.set_color("red" if hit.size else "black")
        return dots, circle, label

    anim = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    return _save(path, lambda out: anim.save(str(out), writer=PillowWriter(fps=fps)))
