"""Report sections from run folders."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from save_odd.report.run import collect_sections
from save_odd.scg import AugmentedSCG


def test_an_scg_section_says_which_rows_the_prior_dominates(tmp_path: Path) -> None:
    counts = np.zeros((5, 5))
    counts[0, 1], counts[1, 0], counts[2, 3] = 40.0, 40.0, 1.0  # s3: 1 observation, alpha * 5
    scg = AugmentedSCG.from_counts(
        counts, situations=["s1", "s2", "s3"], failures=["f1", "f2"], estimator="bayes"
    )
    assert scg.prior_dominated == ("s3",)
    scg.save(tmp_path / "scg.json")
    (section,) = [s for s in collect_sections(tmp_path) if s.title.startswith("Augmented SCG")]
    assert "prior outweighs the data in 1 of 3 situations (s3)" in section.text
