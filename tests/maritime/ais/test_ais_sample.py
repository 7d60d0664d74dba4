"""The NOAA MarineCadastre sample shipped in data/ais, end to end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from save_odd.maritime.ais.pipeline import AisResult, ais_to_traces
from save_odd.maritime.ais.readers import read_ais
from save_odd.maritime.ais.report import situation_counts
from save_odd.odd import ODD
from save_odd.scg import AugmentedSCG, count_transitions

REPO = Path(__file__).resolve().parents[3]
SAMPLE = REPO / "data" / "ais" / "noaa-marinecadastre-2022-01-03-sample.csv.gz"


@pytest.fixture(scope="module")
def result() -> AisResult:
    return ais_to_traces(read_ais(SAMPLE), step_s=60.0)


@pytest.fixture(scope="module")
def odd() -> ODD:
    return ODD.from_yaml(REPO / "examples" / "maritime" / "odd.yaml")


def test_counts_of_the_sample(result: AisResult) -> None:
    c = result.cleaning
    assert c.read == 99_999 and c.kept + c.dropped == c.read
    assert 0 < c.dropped < 1_000  # a clean official sample: a few hundred bad reports
    assert c.sog_unavailable > 0 and c.duplicate > 0
    assert 10_500 <= result.tracks.vessels <= 10_631
    t = result.types
    assert t.a + t.b + t.unknown == result.tracks.vessels and t.unknown > 0
    s = result.summary()
    assert 1_000 <= s["own_ship_vessels"] <= 1_512  # moving faster than 2 kn in the data
    assert s["episodes"] >= s["own_ship_tracks"]
    assert s["failures"]["f1"] > 0 and s["failures"]["f2"] > 0


def test_traces_are_well_formed(result: AisResult, odd: ODD) -> None:
    tr = result.traces
    assert list(tr.columns[:5]) == ["episode", "step", "count_a", "count_b", "ttc_s"]
    assert tr.columns[-1] == "failure"
    assert (tr["ttc_s"] >= 0).all() and np.isinf(tr["ttc_s"]).any()
    g = tr.groupby("episode")
    assert (g["step"].diff().dropna() == 1).all()
    last = g.tail(1).index
    failed = tr.index[tr["failure"] != ""]
    assert set(failed) <= set(last)  # a failure always ends its episode
    assert tr.groupby("episode")["mmsi"].nunique().max() == 1
    times = pd.to_datetime(tr["time"])  # reports at 23:59:59 reach the step at midnight
    assert times.min() >= pd.Timestamp("2022-01-03T00:00:00Z")
    assert times.max() <= pd.Timestamp("2022-01-04T00:00:00Z")
    counted = count_transitions(odd, tr)  # raises on a malformed trace
    assert counted.rows == len(tr) and counted.failures > 0


def test_learned_scg(result: AisResult, odd: ODD) -> None:
    scg = AugmentedSCG.from_traces(odd, result.traces)
    assert scg.counts is not None and scg.counts.sum() > 10_000
    seen = situation_counts(result.traces, odd)
    assert (seen["rows"].iloc[:-1] > 0).sum() >= 15
    lo, hi = scg.intervals(0.95)
    assert (lo <= hi + 1e-12).all()
