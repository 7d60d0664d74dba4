from __future__ import annotations

from pathlib import Path

import numpy as np

from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.pictures import animate_episode, plot_trajectories, record_episode
from save_odd.maritime.scenario import Scenario


def test_png_and_gif(short_scenario: Scenario, tmp_path: Path) -> None:
    rec = record_episode(short_scenario, ControllerDesign(0.0, 0.0, 3.0), seed=0, steps=60)
    assert rec.x.shape == (60, 1, 19) and rec.encounter.shape == (60, 1, 19)
    assert rec.active[:, 0, 0].all() and np.isfinite(rec.x[:, 0, 0]).all()
    assert (rec.encounter > 0).any()
    png = plot_trajectories(rec, tmp_path / "a" / "traj.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    gif = animate_episode(rec, tmp_path / "ep.gif", every=20, perception_m=1500.0)
    assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
