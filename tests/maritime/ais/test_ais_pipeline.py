"""The pipeline's step checks: a tiny or infinite step is refused before resampling."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest

from save_odd.errors import AisError
from save_odd.maritime.ais.pipeline import (
    MAX_RESAMPLED_STEPS,
    ais_to_traces,
    resampled_positions,
)
from save_odd.maritime.ais.readers import read_ais


def raw(kit: SimpleNamespace, tmp_path: Path) -> object:
    ships = [kit.Ship(366000001, 70.0, 0.0, 0.0, 10.0, 0.0, duration_s=3600.0)]
    return read_ais(kit.write_csv(ships, tmp_path / "ships.csv"))


@pytest.mark.parametrize(
    ("step", "message"),
    [
        (0.001, r"a step of 0\.001 s resamples the tracks into about 3\.6e\+06 positions"),
        (1e-9, "above the limit of 20000000 .MAX_RESAMPLED_STEPS"),
        (math.inf, "step must be a finite number of seconds, got inf"),
        (0.0, "step must be > 0 seconds"),
        (math.nan, "step must be > 0 seconds"),
    ],
)
def test_bad_steps_are_refused_before_resampling(
    kit: SimpleNamespace, tmp_path: Path, step: float, message: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    import save_odd.maritime.ais.pipeline as pipeline

    if step == 0.001:
        monkeypatch.setattr(pipeline, "MAX_RESAMPLED_STEPS", 1_000_000)
    with pytest.raises(AisError, match=message):
        ais_to_traces(raw(kit, tmp_path), step_s=step)  # type: ignore[arg-type]


def test_a_fine_step_within_the_limit_resamples(kit: SimpleNamespace, tmp_path: Path) -> None:
    result = ais_to_traces(raw(kit, tmp_path), step_s=1.0)  # type: ignore[arg-type]
    assert (
        3600
        <= len(result.steps)
        <= resampled_positions(pd.DataFrame({"track": [0, 0], "t_s": [0.0, 3600.0]}), 1.0)
    )
    assert MAX_RESAMPLED_STEPS >= 10**7


def test_resampled_positions_estimate() -> None:
    frame = pd.DataFrame({"track": [0, 0, 1, 1], "t_s": [0.0, 600.0, 50.0, 110.0]})
    assert resampled_positions(frame, 60.0) == 10 + 2 + 1 + 2
    assert resampled_positions(frame.iloc[:0], 60.0) == 0.0
    assert resampled_positions(frame, 1e-300) > 1e300  # a float: no overflow, nothing built
