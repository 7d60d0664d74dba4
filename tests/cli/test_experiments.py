from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from save_odd.cli.app import run_app
from save_odd.domain.deploy import auto_designs
from save_odd.maritime.domain import MARITIME
from save_odd.maritime.scenario import read_scenario

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "examples" / "maritime" / "scenario.yaml"
DEPLOYMENT = str(ROOT / "examples" / "maritime" / "deployment.yaml")


@pytest.fixture(scope="module")
def designs(tmp_path_factory: pytest.TempPathFactory) -> str:
    quick = read_scenario(SCENARIO).model_copy(update={"horizon_s": 60.0})
    folder = tmp_path_factory.mktemp("designs")
    auto_designs(MARITIME, quick, folder, n_designs=2, episodes=2)
    return str(folder)


def small(designs: str, out: Path) -> list[str]:
    return [
        "--deployment", DEPLOYMENT, "--designs", designs, "--ships", "2", "--steps", "60",
        "--perturb", "crowd:10@0", "--workers", "1", "--out", str(out),
    ]  # fmt: skip


def _one_line(err: str) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    return lines[0]


def test_rq2_json_has_the_documented_keys(
    designs: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["experiment", "rq2", "--replicates", "2", "--mitigation", "starboard", "--json"]
    assert run_app([*argv, *small(designs, tmp_path)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["replicates"] == 2
    assert set(data["arms"]) == {"baseline", "cautious", "save", "save-starboard"}
    for arm in data["arms"].values():
        assert {"replicates", "episodes", "f1", "f2", "failures", "rate", "ci95"} <= set(arm)
        assert arm["episodes"] == 2 * 2 and arm["failures"] == arm["f1"] + arm["f2"]
        assert arm["rate"] == pytest.approx(arm["failures"] / arm["episodes"])
    assert {"value", "ci95"} <= set(data["difference"]) and "p_value" in data
    assert json.loads((tmp_path / "rq2.json").read_text()) == data
    assert (tmp_path / "rq2.png").is_file()
    assert sorted(p.name for p in (tmp_path / "replicates").iterdir()) == [
        "r00000.json",
        "r00001.json",
    ]


def test_rq2_table_and_sweep(
    designs: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_app(["experiment", "rq2", "--replicates", "2", *small(designs, tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "per ship-episode" in out and "save - baseline" in out and "paired t-test" in out
    argv = ["sweep", "--perturbation", "speedup", "--strengths", "1,2", "--at", "0"]
    assert run_app([*argv, "--replicates", "2", *small(designs, tmp_path / "s")]) == 0
    out = capsys.readouterr().out
    assert "sweep of speedup" in out and "sweep.png" in out
    data = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert [p["strength"] for p in data["points"]] == [1.0, 2.0]


def test_sweep_takes_the_campaign_options_of_rq2(
    designs: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["sweep", "--strengths", "1", "--at", "0", "--replicates", "1"]
    loop = ["--arms", "baseline,cautious", "--rank", "efficient", "--half-life", "30"]
    assert run_app([*argv, *loop, *small(designs, tmp_path)]) == 0
    assert "sweep of speedup" in capsys.readouterr().out
    data = json.loads((tmp_path / "sweep.json").read_text())
    assert data["spec"]["arms"] == ["baseline", "cautious"]
    assert (data["spec"]["rank"], data["spec"]["half_life_s"]) == ("efficient", 30.0)
    (point,) = data["points"]
    assert set(point["arms"]) == {"baseline", "cautious"} and point["p_value"] is None
    assert run_app([*argv, "--rank", "fast", *small(designs, tmp_path / "x")]) == 2
    assert "--rank" in capsys.readouterr().err


def test_a_campaign_binds_the_defaults_it_ran_under(
    designs: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Options left out are recorded as the defaults they stood for, so a folder made under
    other defaults (here: an older campaign.json with them unset) refuses to resume."""
    from save_odd.domain.deploy import DEPLOY_HALF_LIFE_S, DEPLOY_RANK, deploy_selection

    argv = ["experiment", "rq2", "--replicates", "1", "--arms", "baseline,save", "--json"]
    assert run_app([*argv, *small(designs, tmp_path / "a")]) == 0
    spec = json.loads(capsys.readouterr().out)["spec"]
    assert spec["selection"] == deploy_selection(MARITIME) == "twin"
    assert (spec["rank"], spec["half_life_s"]) == (DEPLOY_RANK, DEPLOY_HALF_LIFE_S)
    assert spec["twin_episodes"] == 128
    old = tmp_path / "a" / "campaign.json"
    unset = {**json.loads(old.read_text()), "selection": None, "rank": None}
    old.write_text(json.dumps(unset))
    assert run_app([*argv, *small(designs, tmp_path / "a")]) == 2
    assert "holds another campaign" in _one_line(capsys.readouterr().err)


def test_seeds_is_the_deprecated_spelling_of_ships(
    designs: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["experiment", "rq2", "--seeds", "0", "--designs", designs, "--out", str(tmp_path)]
    assert run_app(argv) == 2
    lines = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert len(lines) == 2, lines
    assert lines[0].startswith("warning: --seeds is deprecated") and "--ships" in lines[0]
    assert lines[1].startswith("error: ") and "--ships must be" in lines[1]
    assert run_app([*argv[:2], "--ships", "2", "--seeds", "3", *argv[4:]]) == 2
    assert "--ships 2 and --seeds 3 disagree" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["experiment", "rq2", "--replicates", "0"], "--replicates must be"),
        (["experiment", "rq2", "--workers", "0"], "--workers must be"),
        (["experiment", "rq2", "--ships", "0"], "--ships must be"),
        (["experiment", "rq2", "--scheduler", "localhost:8786"], "tcp://HOST:PORT"),
        (["experiment", "rq2", "--mitigation", "pray"], "--mitigation must be one of"),
        (
            ["experiment", "rq2", "--rank", "luck"],
            "--rank must be one of escape, risk, efficient; got 'luck'",
        ),
        (["experiment", "rq2", "--twin-episodes", "0"], "--twin-episodes must be"),
        (["experiment", "rq2", "--twin-episodes", "20000"], "--twin-episodes must be"),
        (["experiment", "rq2", "--selection", "vote"], "--selection must be one of point, robust,"),
        (["experiment", "rq2", "--perturb", "warp:2@0"], "perturbation 'warp:2@0'"),
        (["experiment", "rq2", "--deployment", "nope.yaml"], "nope.yaml"),
        (["sweep", "--strengths", "1,x"], "--strengths must be comma-separated numbers"),
        (["sweep", "--strengths", "1,1"], "strengths repeat"),
        (["sweep", "--perturbation", "warp"], "sweep: perturbation"),
        (["sweep", "--at", "600"], "--at 600: the swept perturbation starts at or after"),
        (["sweep", "--at", "30", "--steps", "20"], "horizon of 20 s"),
    ],
)
def test_bad_options_are_one_line(
    designs: str,
    tmp_path: Path,
    argv: list[str],
    message: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    base = ["--designs", designs, "--out", str(tmp_path / "o")]
    assert run_app([*argv, *base]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line.startswith("error: ") and message in line


def test_a_sweep_past_the_horizon_is_refused_before_any_design(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """With ``--designs auto`` nothing is designed or run: the refusal comes first."""
    assert run_app(["sweep", "--at", "9999", "--out", str(tmp_path / "o")]) == 2
    assert "horizon" in _one_line(capsys.readouterr().err)
    assert not (tmp_path / "o").exists()


def test_scheduler_without_distributed_is_one_line(
    designs: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(sys.modules, "distributed", None)
    argv = ["experiment", "rq2", "--replicates", "2", *small(designs, tmp_path)]
    argv += ["--scheduler", "tcp://127.0.0.1:1"]
    assert run_app(argv) == 2
    line = _one_line(capsys.readouterr().err)
    assert "save-odd[distributed]" in line


def test_a_rerun_with_other_settings_is_refused(
    designs: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_app(["experiment", "rq2", "--replicates", "1", *small(designs, tmp_path)]) == 0
    capsys.readouterr()
    argv = ["experiment", "rq2", "--replicates", "1", "--seed", "5", *small(designs, tmp_path)]
    assert run_app(argv) == 2
    assert "holds another campaign (seed is 0, not 5)" in _one_line(capsys.readouterr().err)
