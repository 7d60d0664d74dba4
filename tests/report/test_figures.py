"""The RQ2 figure: arms, the paired difference, and what SAVE ran where it was recorded."""

from __future__ import annotations

from typing import Any

from save_odd.report.figures import rq2_figure


def summary(in_force: dict[str, Any] | None) -> dict[str, Any]:
    save: dict[str, Any] = {"rate": 0.05, "ci95": [0.03, 0.07]}
    if in_force is not None:
        save["in_force"] = in_force
    return {
        "replicates": 3,
        "ships": 4,
        "arms": {"baseline": {"rate": 0.08, "ci95": [0.05, 0.11]}, "save": save},
        "difference": {"value": -0.03, "ci95": [-0.05, -0.01]},
        "p_value": 0.02,
    }


def test_without_a_record_two_panels() -> None:
    assert len(rq2_figure(summary(None)).axes) == 2


def test_the_record_is_drawn_largest_share_first_with_its_failures() -> None:
    record = {
        "d0": {"ship_steps": 100, "failures": 3, "per_1000_ship_steps": 30.0},
        "d1": {"ship_steps": 300, "failures": 1, "per_1000_ship_steps": 1000 / 300},
    }
    fig = rq2_figure(summary(record))
    assert len(fig.axes) == 3
    panel = fig.axes[2]
    assert [t.get_text() for t in panel.get_yticklabels()] == ["d1", "d0"]
    widths = [bar.get_width() for bar in panel.patches]
    assert widths == [0.75, 0.25]
    labels = [t.get_text() for t in panel.texts]
    assert labels == [" 1 (3.33/1k)", " 3 (30.00/1k)"]
