"""Fixtures of the AIS tests: hand-made straight tracks laid out in metres around one origin."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from save_odd.maritime.ais.projection import LocalProjection

ORIGIN = LocalProjection(40.0, -70.0)
KN = 1852.0 / 3600.0
T0 = pd.Timestamp("2022-01-03T00:00:00Z")
REPO = Path(__file__).resolve().parents[3]
ODD_FILE = REPO / "examples" / "maritime" / "odd.yaml"


@dataclass(frozen=True)
class Ship:
    mmsi: int
    ship_type: float
    x: float  # metres east of the origin at t = 0
    y: float  # metres north
    sog_kn: float
    cog: float
    duration_s: float = 600.0
    every_s: float = 10.0

    def position(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c = np.radians(self.cog)
        v = self.sog_kn * KN
        return self.x + v * np.sin(c) * t, self.y + v * np.cos(c) * t


def reports(ships: list[Ship]) -> pd.DataFrame:
    """MarineCadastre-style columns for straight tracks."""
    rows = []
    for s in ships:
        t = np.arange(0.0, s.duration_s + 1e-9, s.every_s)
        x, y = s.position(t)
        lat, lon = ORIGIN.inverse(x, y)
        rows.append(
            pd.DataFrame(
                {
                    "MMSI": s.mmsi,
                    "BaseDateTime": (T0 + pd.to_timedelta(t, unit="s")).strftime(
                        "%Y-%m-%dT%H:%M:%S"
                    ),
                    "LAT": lat.round(7),
                    "LON": lon.round(7),
                    "SOG": s.sog_kn,
                    "COG": s.cog,
                    "Heading": 511,
                    "VesselName": "X",
                    "IMO": "",
                    "CallSign": "",
                    "VesselType": s.ship_type,
                    "Status": 0,
                    "Length": 50,
                    "Width": 10,
                    "Draft": 3,
                    "Cargo": "",
                    "TransceiverClass": "A",
                }
            )
        )
    return pd.concat(rows, ignore_index=True)


def write_csv(ships: list[Ship], path: Path) -> Path:
    reports(ships).to_csv(path, index=False)
    return path


@pytest.fixture
def kit() -> SimpleNamespace:
    """The helpers, for tests (``--import-mode=importlib`` cannot import this module)."""
    return SimpleNamespace(
        Ship=Ship, reports=reports, write_csv=write_csv, origin=ORIGIN, KN=KN, T0=T0
    )


@pytest.fixture
def odd_file() -> Path:
    return ODD_FILE
