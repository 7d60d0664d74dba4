"""Issue 27, item 11: perturbations that would never act (at or past the horizon) and a sea
area too large for metres are refused in one line, in scenario files and on the CLI."""

from __future__ import annotations

from pathlib import Path

import pytest

from save_odd.cli.app import run_app

ROOT = Path(__file__).resolve().parents[2]
MARITIME = ROOT / "examples" / "maritime"
DRIVING = ROOT / "examples" / "driving"


def _edit(src: Path, dst: Path, old: str, new: str) -> Path:
    text = src.read_text()
    assert old in text
    text = text.replace(old, new, 1).replace("odd: odd.yaml", f"odd: {src.parent / 'odd.yaml'}")
    dst.write_text(text)
    return dst


def _one_line(args: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    code = run_app(args)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1, err
    return err


@pytest.mark.parametrize("at", ["900", "600", "1e308"])
def test_a_maritime_scenario_perturbation_past_the_horizon(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], at: str
) -> None:
    text = (MARITIME / "deployment.yaml").read_text()
    old = next(line for line in text.splitlines() if "at_s:" in line and "name:" in line)
    new = old.split("at_s:")[0] + f"at_s: {at}}}"
    scenario = _edit(MARITIME / "deployment.yaml", tmp_path / "d.yaml", old, new)
    err = _one_line(["simulate", str(scenario), "-o", str(tmp_path / "t.csv")], capsys)
    assert "not before the horizon of 600 s: it would never act" in err, err


def test_a_driving_scenario_perturbation_past_the_horizon(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scenario = _edit(
        DRIVING / "deployment.yaml",
        tmp_path / "d.yaml",
        "{name: traffic, factor: 6, at_s: 10}",
        "{name: traffic, factor: 6, at_s: 45}",
    )
    err = _one_line(["simulate", str(scenario), "-o", str(tmp_path / "t.csv")], capsys)
    assert "perturbations[0] (traffic) starts at 45 s, not before the horizon of 40 s" in err


@pytest.mark.parametrize(
    "command",
    [
        ["deploy", str(MARITIME / "deployment.yaml"), "--perturb", "crowd:2@601"],
        [
            "experiment",
            "rq2",
            "--deployment",
            str(MARITIME / "deployment.yaml"),
            "--perturb",
            "speedup:2@1000",
            "--replicates",
            "1",
            "--workers",
            "1",
        ],
    ],
    ids=["deploy", "rq2"],
)
def test_a_cli_perturbation_past_the_horizon(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    designs_folder: Path,
    command: list[str],
) -> None:
    args = [*command, "--designs", str(designs_folder), "--out", str(tmp_path / "run")]
    err = _one_line(args, capsys)
    assert "not before the horizon of 600 s: it would never act" in err, err


@pytest.mark.parametrize(("world", "ok"), [("1e308", False), ("1e7", False), ("1e6", True)])
def test_the_sea_area_is_bounded(tmp_path: Path, world: str, ok: bool) -> None:
    from save_odd.errors import ScenarioError
    from save_odd.maritime.scenario import read_scenario

    scenario = _edit(
        MARITIME / "scenario.yaml", tmp_path / "s.yaml", "world_m: 6000", f"world_m: {world}"
    )
    if ok:
        assert read_scenario(scenario).world_m == float(world)
        return
    with pytest.raises(ScenarioError, match=r"world_m") as info:
        read_scenario(scenario)
    assert "\n" not in str(info.value)
