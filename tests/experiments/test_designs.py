from __future__ import annotations

import json
from pathlib import Path

import pytest

from save_odd.cli.app import run_app
from save_odd.domain.study import run_designs as run_on
from save_odd.experiments.designs import executor_runner
from save_odd.experiments.executor import Executor
from save_odd.maritime.designs import run_designs
from save_odd.maritime.domain import MARITIME
from save_odd.maritime.scenario import read_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "examples" / "maritime" / "scenario.yaml"


def test_designs_on_two_workers_equal_run_designs(tmp_path: Path) -> None:
    sc = read_scenario(SCENARIO).model_copy(update={"horizon_s": 40.0})
    kw = {"n_designs": 3, "seed": 4, "episodes": 2, "properties": ('P<=0.5 [ F<=20 "f1" ]',)}
    a = run_designs(sc, out_dir=tmp_path / "a", **kw)  # type: ignore[arg-type]
    ticks: list[int] = []
    b = run_on(
        MARITIME,
        sc,
        out_dir=tmp_path / "b",
        run_tasks=executor_runner(Executor(workers=2), lambda d, t: ticks.append(d)),
        **kw,  # type: ignore[arg-type]
    )
    assert a.to_dict() == b.to_dict()
    assert sorted(ticks) == [1, 2, 3]
    for name in ("design_00.scg.json", "design_02.scg.json"):
        assert (tmp_path / "a" / name).read_text() == (tmp_path / "b" / name).read_text()


def test_design_command_workers(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    quick = tmp_path / "quick.yaml"
    text = SCENARIO.read_text().replace("horizon_s: 600", "horizon_s: 40")
    quick.write_text(text.replace("odd: odd.yaml", f"odd: {SCENARIO.parent / 'odd.yaml'}"))
    argv = ["design", str(quick), "--controllers", "2", "--episodes", "2", "--json"]
    assert run_app([*argv, "-o", str(tmp_path / "one")]) == 0
    one = json.loads(capsys.readouterr().out)
    assert run_app([*argv, "-o", str(tmp_path / "two"), "--workers", "2"]) == 0
    two = json.loads(capsys.readouterr().out)
    assert one == two
