"""Write the dnv_baseline_NN.json files from a clone of DNV's ship-traffic-generator.

Keeps only the facts the trials use (see README.md): each ship's name, MMSI, length, type,
initial heading, and its waypoints with each leg's SOG; the title gets "DNV baseline NN: ".

    python examples/maritime/encounters/from_dnv.py CLONE [OUT]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

SITUATIONS = Path("data") / "baseline_situations_generated"
PROVENANCE = (
    " Facts of DNV ship-traffic-generator data/baseline_situations_generated (MIT licence);"
    " see README.md."
)


def facts(ship: dict[str, Any]) -> dict[str, Any]:
    """One ship's kept fields, in the order the files list them."""
    static = ship["static"]
    kept: dict[str, Any] = {
        "name": static["name"],
        "dimensions": {"length": static["dimensions"]["length"]},
        "shipType": static["shipType"],
    }
    if "mmsi" in static:
        kept["mmsi"] = static["mmsi"]
    legs = [
        {"position": {"lat": w["position"]["lat"], "lon": w["position"]["lon"]},
         "leg": {"sog": w["leg"]["sog"]}}
        for w in ship["waypoints"]
    ]  # fmt: skip
    return {"static": kept, "initial": {"heading": ship["initial"]["heading"]}, "waypoints": legs}


def situation(path: Path, number: str) -> dict[str, Any]:
    """The reduced traffic situation ``number`` (two digits) read from ``path``."""
    raw = json.loads(path.read_text(encoding="utf-8"))
    return {
        "title": f"DNV baseline {number}: {raw['title']}",
        "description": raw["description"] + PROVENANCE,
        "ownShip": facts(raw["ownShip"]),
        "targetShips": [facts(t) for t in raw.get("targetShips", [])],
    }


def main(argv: list[str]) -> int:
    """Write one file per ``traffic_situation_NN.json`` of the clone."""
    clone = Path(argv[0])
    out = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent
    for source in sorted((clone / SITUATIONS).glob("traffic_situation_[0-9][0-9].json")):
        number = source.stem.rsplit("_", 1)[1]
        text = json.dumps(situation(source, number), indent=2) + "\n"
        (out / f"dnv_baseline_{number}.json").write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
