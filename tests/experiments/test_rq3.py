from __future__ import annotations

from pathlib import Path

from save_odd.experiments import authors_prism_rows, run_rq3


def test_rq3_rows_cover_engines_and_sizes() -> None:
    rows = run_rq3(sizes=(5, 20), repeats=1, storm=True)
    keys = {(r.engine, r.task, r.variant, r.situations) for r in rows}
    for variant in ("dense", "sparse"):
        for n in (5, 20):
            assert ("native", "check", variant, n) in keys
            assert ("native", "synthesise-4", variant, n) in keys
            assert ("storm", "check", variant, n) in keys
            assert ("storm-per-situation", "check", variant, n) in keys
    assert all(r.seconds > 0 and r.states == r.situations + 2 for r in rows)


def test_authors_prism_rows(paper_dir: Path) -> None:
    rows = authors_prism_rows(paper_dir / "rq3-prism-times.csv")
    assert [r.situations for r in rows][:3] == [1, 2, 3]
    assert all(not r.measured_here and r.engine == "prism-authors" for r in rows)
    fifty = next(r for r in rows if r.situations == 50)
    assert 60 < fifty.seconds < 100  # about 1.6 s per situation, as the paper says
