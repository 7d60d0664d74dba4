"""The driving portfolio and stress worlds that ``--designs auto`` studies."""

from __future__ import annotations

from save_odd.domain.defaults import portfolio, stress_worlds
from save_odd.driving.domain import DRIVING
from save_odd.driving.portfolio import DRIVER_PORTFOLIO, STRESS_PERTURBATIONS


def test_every_portfolio_design_parses_and_keeps_its_label() -> None:
    labels = portfolio(DRIVING)
    assert labels == DRIVER_PORTFOLIO and len(set(labels)) == len(labels)
    for text in labels:
        design = DRIVING.parse_design(text)
        assert DRIVING.parse_design(design.label).label == design.label


def test_the_portfolio_spans_gap_braking_and_speed() -> None:
    """Short to long gaps, soft to hard braking, slow to fast, with highway-env's IDM in it."""
    params = [DRIVING.parse_design(t).params() for t in DRIVER_PORTFOLIO]
    gaps = {p["time_gap_s"] for p in params}
    assert min(gaps) <= 1.0 and max(gaps) >= 2.0
    assert {3.0, 6.0} <= {p["decel_ms2"] for p in params}
    speeds = {p["speed_ms"] for p in params}
    assert min(speeds) <= 22 and max(speeds) >= 30
    assert DRIVING.default_design in DRIVER_PORTFOLIO
    # a design with both a long gap and the hardest braking: safer on headway and on crashes
    assert any(p["time_gap_s"] >= 2.0 and p["decel_ms2"] >= 6.0 for p in params)


def test_stress_worlds_are_held_out_from_the_protocol_drifts() -> None:
    """Never a drift of the committed protocols (traffic:6, faster:1.2, aggressive:0.5)."""
    worlds = stress_worlds(DRIVING)
    assert worlds == STRESS_PERTURBATIONS and worlds
    texts = [t for w in worlds for t in w]
    for text in texts:
        DRIVING.parse_perturbation(text)
        assert not text.startswith(("traffic:6@", "faster:1.2@", "aggressive:0.5@"))
