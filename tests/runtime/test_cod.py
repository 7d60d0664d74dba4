"""The COD stream: one JSON line per Monitor event of each stored step."""

from __future__ import annotations

import json
from pathlib import Path

from save_odd.odd import ODD
from save_odd.runtime import MapeLoop, Observation, RecordingSystem, RuntimeConfig
from save_odd.runtime.cod import CodWriter, cod_record
from save_odd.runtime.events import MonitorEvent
from save_odd.scg import AugmentedSCG

from .stream import stream


def test_loop_records_each_step(
    tmp_path: Path, model: AugmentedSCG, config: RuntimeConfig, odd: ODD
) -> None:
    loop = MapeLoop.open(
        tmp_path / "k.sqlite",
        model=model,
        managed=RecordingSystem(),
        config=config,
        candidates={"a": model},
        controller="a",
    )
    writer = CodWriter(tmp_path / "cod.jsonl", odd)
    loop.step_listeners.append(writer)
    observations = stream(40, inject_at=10)
    observations.append(Observation(41, 20.5, 1, values={"d": "low", "ttc_s": -5.0}))
    loop.run(observations)
    loop.run(observations[:3])  # replays are not new steps
    writer.close()
    loop.close()
    rows = [json.loads(line) for line in (tmp_path / "cod.jsonl").read_text().splitlines()]
    assert [r["seq"] for r in rows if r["in_odd"]] == [o.seq for o in observations[:40]]
    inside = rows[0]
    assert inside["situation"] == odd.classify(observations[0].values).id  # type: ignore[union-attr]
    assert inside["values"]["d"] == observations[0].values["d"]
    assert "," in inside["name"]
    assert any(r.get("failure") == "f1" for r in rows)
    outside = rows[-1]
    assert outside["seq"] == 41 and outside["in_odd"] is False and outside["situation"] is None
    assert "ttc_s" in outside["reason"]


def test_record_without_odd() -> None:
    record = cod_record(MonitorEvent(3, 1.5, 0, "situation", "s2"))
    assert record == {"t": 1.5, "seq": 3, "stream": 0, "in_odd": True, "situation": "s2"}
