from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from save_odd import AugmentedSCG
from save_odd.experiments import lazy_turn_model, parse_authors_rq1, reproduce_authors


def test_parse_authors_results(paper_dir: Path) -> None:
    rows = parse_authors_rq1(paper_dir / "rq1-authors-results.txt")
    assert len(rows) == 20
    assert rows[0] == {
        "violated": ["f2"],
        "worst": 0.038898811928777116,
        "success": True,
        "sinks": ["s2", "s3"],
    }


def test_variant_20_reproduced(paper_dir: Path) -> None:
    v = reproduce_authors(paper_dir).variant20
    assert v["same_sinks"]
    assert abs(v["worst_difference"]) < 2e-9
    assert not v["ours_max_4_sinks"]["success"]


def test_lazy_turn_model_halves_each_step() -> None:
    scg = AugmentedSCG.from_matrix([[0.0, 1.0], [0.0, 1.0]], states=["s1", "f1"], failures=["f1"])
    lazy = lazy_turn_model(scg)
    assert np.allclose(lazy.dense_matrix(), [[0.5, 0.5], [0.0, 1.0]])


def test_missing_paper_dir(tmp_path: Path) -> None:
    from save_odd import SaveOddError

    with pytest.raises(SaveOddError, match="not at"):
        reproduce_authors(tmp_path / "nope")
