from __future__ import annotations

import numpy as np
import pytest

from save_odd import AugmentedSCG
from save_odd.analysis import criticality, most_critical, violation_degrees
from save_odd.engine import check


@pytest.mark.parametrize(("value", "degree"), [(0.85, 0.11), (0.94, 0.02), (0.97, 0.0)])
def test_paper_example(value: float, degree: float) -> None:
    d, _ = violation_degrees(np.array([[value]]), [">="], [0.96])
    assert d[0, 0] == pytest.approx(degree, abs=1e-12)


def test_most_critical_skips_sinks_and_safe() -> None:
    P = [[0.2, 0.0, 0.8], [0.0, 0.4, 0.6], [0, 0, 1]]
    scg = AugmentedSCG.from_matrix(P, states=["s1", "s2", "f1"], failures=["f1"])
    r = check(scg, ['P<0.5 [ X "f1" ]'])
    assert criticality(scg, ['P<0.5 [ X "f1" ]']).tolist() == pytest.approx([0.3, 0.1])
    assert most_critical(r) == "s1"
    assert most_critical(r, exclude=["s1"]) == "s2"
    assert most_critical(r, exclude=["s1", "s2"]) is None
