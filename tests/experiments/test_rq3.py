from __future__ import annotations

import sys
from pathlib import Path

import pytest

from save_odd import DependencyNotInstalled
from save_odd.cli.app import run_app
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


def test_rq3_with_storm_but_no_stormpy_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "stormpy", None)
    with pytest.raises(DependencyNotInstalled, match=r"save-odd\[storm\]"):
        run_rq3(sizes=(5,), repeats=1, storm=True)
    rows = run_rq3(sizes=(5,), repeats=1, storm=False)
    assert {r.engine for r in rows} == {"native"}


def test_cli_rq3_without_stormpy_skips_storm_in_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "stormpy", None)
    code = run_app(["experiment", "rq3", "--max-situations", "5", "--repeats", "1"])
    err = capsys.readouterr().err
    assert code == 0
    assert [line for line in err.splitlines() if line.startswith("skipped")] == [
        "skipped: Storm timings (the storm engine needs stormpy >= 2.0: "
        "pip install 'save-odd[storm]')"
    ]
