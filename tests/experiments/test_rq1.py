from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from save_odd.engine import check
from save_odd.experiments import authors_properties, make_variant, random_counts_scg, run_rq1


def test_variant_makes_each_dangerous_situation_violate() -> None:
    rng = np.random.default_rng(3)
    pre = random_counts_scg(rng)
    props = authors_properties()
    assert not check(pre, props).any_violated
    v = make_variant(pre, props, rng)
    r = check(v.model, props)
    for s in v.dangerous:
        assert r.violated[pre.index(s)].any()
    assert 1 <= len(v.dangerous) <= 5 and len(v.failures) == len(v.dangerous)


def test_rq1_is_seeded_and_consistent() -> None:
    a = run_rq1(variants=6, seed=11)
    b = run_rq1(variants=6, seed=11)
    assert a.to_dict() == b.to_dict()
    for row in a.rows:
        assert row.violated and row.baseline_violations > 0
        assert len(row.avoided) <= 4
        assert row.success == (row.final_violations == 0)
        assert row.vacuous == (len(row.avoided) == 5)


def test_rq1_severe_variants_can_fail_within_four_sinks() -> None:
    t = run_rq1(variants=20, seed=0, extra_raises=20)
    assert any(not r.success for r in t.rows)  # like the authors' table, some need > 4 sinks
    free = run_rq1(variants=20, seed=0, extra_raises=20, max_sinks=None)
    assert all(r.success for r in free.rows)


def test_rq1_on_authors_counts(paper_dir: Path) -> None:
    t = run_rq1(variants=3, seed=0, source="authors", paper_dir=paper_dir)
    assert [r.pre_deployment for r in t.rows] == ["model 0", "model 1", "model 2"]


def test_rq1_cli_on_design_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from save_odd.cli.app import run_app
    from save_odd.maritime.designs import run_designs
    from save_odd.maritime.scenario import read_scenario

    root = Path(__file__).resolve().parents[2]
    sc = read_scenario(root / "examples/maritime/scenario.yaml")
    run_designs(
        sc, n_designs=2, seed=0, episodes=4, out_dir=tmp_path / "d", properties=list(sc.properties)
    )
    assert (
        run_app(
            ["experiment", "rq1", "--variants", "3", "--designs", str(tmp_path / "d"), "--json"]
        )
        == 0
    )
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert len(rows) == 3 and all(r["pre_deployment"].startswith("model") for r in rows)


def test_rq1_rows_are_the_same_on_local_processes() -> None:
    from save_odd.experiments.executor import Executor

    ticks: list[int] = []
    a = run_rq1(variants=5, seed=3, extra_raises=2)
    b = run_rq1(
        variants=5,
        seed=3,
        extra_raises=2,
        executor=Executor(workers=2),
        progress=lambda d, t: ticks.append(d),
    )
    assert a.to_dict() == b.to_dict()
    assert sorted(ticks) == [1, 2, 3, 4, 5]
