"""The maritime portfolio and stress worlds that ``--designs auto`` studies."""

from __future__ import annotations

from save_odd.domain.defaults import portfolio, stress_worlds
from save_odd.maritime.designs import SEAMAN_PORTFOLIO, STRESS_PERTURBATIONS
from save_odd.maritime.domain import MARITIME


def test_every_portfolio_design_parses_and_keeps_its_label() -> None:
    labels = portfolio(MARITIME)
    assert labels == SEAMAN_PORTFOLIO and len(set(labels)) == len(labels)
    for text in labels:
        design = MARITIME.parse_design(text)
        assert MARITIME.parse_design(design.label).label == design.label


def test_the_portfolio_spans_the_design_space() -> None:
    """Efficient to cautious: evasive, crash-stop, slower and plain potential-field designs."""
    designs = [MARITIME.parse_design(t) for t in SEAMAN_PORTFOLIO]
    params = [dict(d.params()) for d in designs]
    assert any(p.get("crash_stop") for p in params)
    assert any(not p.get("crash_stop") for p in params)
    assert len({d.label for d in designs}) == len(designs)
    assert any("cpa" in d.label for d in designs) and any("speed" in d.label for d in designs)


def test_stress_worlds_are_held_out_from_the_protocol_drifts() -> None:
    """Never a deployment drift of the committed protocol (speedup:2, crowd:6, reckless)."""
    worlds = stress_worlds(MARITIME)
    assert worlds == STRESS_PERTURBATIONS and worlds
    texts = [t for w in worlds for t in w]
    for text in texts:
        MARITIME.parse_perturbation(text)
        assert not text.startswith(("speedup:2@", "crowd:6@", "reckless"))
