"""The design study's report: the design's label and parameters, columns from the parameters."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from save_odd.domain.defaults import design_seed
from save_odd.domain.study import (
    DesignOutcome,
    DesignReport,
    design_time_choice,
    format_param,
    output_folder,
    write_report,
)
from save_odd.errors import OutputError


def _outcome(index: int, params: dict[str, float | bool]) -> DesignOutcome:
    return DesignOutcome(
        index=index,
        label=f"d{index}",
        params=params,
        safe=index == 0,
        ranking=(),
        by_risk=("s1", "s0"),
        values={"s0": [0.1], "s1": [0.2]},
        violated=() if index == 0 else ("s1",),
        failures={"f1": index, "f2": 0},
        episodes=3,
        rows=30,
        out_of_odd_rows=0,
        scg_file=f"design_{index:02d}.scg.json",
    )


def test_report_keeps_label_and_params(tmp_path: Path) -> None:
    report = DesignReport(
        scenario="s",
        seed=1,
        episodes_per_design=3,
        properties=('P<=0.5 [ F<=3 "f1" ]',),
        situations={"s0": "calm", "s1": "busy"},
        outcomes=(_outcome(0, {"gap_s": 1.5, "polite": True}), _outcome(1, {"gap_s": 2.0})),
    )
    row = report.to_dict()["designs"][0]
    assert list(row)[:5] == ["index", "controller", "gap_s", "polite", "safe"]
    assert row["controller"] == "d0" and report.safe_designs == (0,)
    _, md = write_report(report, tmp_path)
    lines = md.read_text().splitlines()
    assert "| # | gap_s | polite | safe | f1 | f2 | most critical situations |" in lines
    assert "| 0 | 1.50 | yes | yes | 0 | 0 | s1 (busy), s0 (calm) |" in lines
    assert "| 1 | 2.00 |  | **no** | 1 | 0 | s1 (busy), s0 (calm) |" in lines


@pytest.mark.parametrize(("value", "text"), [(True, "yes"), (False, "no"), (0.125, "0.12")])
def test_format_param(value: float | bool, text: str) -> None:
    assert format_param(value) == text


def test_design_seed_and_folder(tmp_path: Path) -> None:
    assert [design_seed(4, i) for i in range(3)] == [1004, 2004, 3004]
    (tmp_path / "file").write_text("")
    with pytest.raises(OutputError, match="cannot create output folder"):
        output_folder(tmp_path / "file" / "sub")


_VERDICTS = st.lists(
    st.tuples(st.booleans(), st.integers(0, 4), st.none() | st.floats(0, 100)), max_size=6
)


@settings(deadline=None, max_examples=80)
@given(_VERDICTS)
def test_the_design_time_choice_is_the_most_efficient_safe_else_the_least_violating(
    rows: list[tuple[bool, int, float | None]],
) -> None:
    outcomes = [
        replace(
            _outcome(i, {}),
            safe=safe,
            violated=() if safe else tuple(f"s{k}" for k in range(max(n, 1))),
            efficiency=eff,
        )
        for i, (safe, n, eff) in enumerate(rows)
    ]
    chosen = design_time_choice(outcomes)
    if not outcomes:
        assert chosen is None
        return
    assert chosen is not None
    pick = outcomes[chosen]
    pool = [o for o in outcomes if o.safe] or outcomes
    assert pick in pool  # never an unsafe design while a safe one exists
    assert len(pick.violated) == min(len(o.violated) for o in pool)
    tied = [o for o in pool if len(o.violated) == len(pick.violated)]
    assert (pick.efficiency or 0.0) == max((o.efficiency or 0.0) for o in tied)
