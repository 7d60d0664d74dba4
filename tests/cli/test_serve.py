from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from save_odd.cli.app import run_app

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "examples" / "maritime" / "scenario.yaml"


@pytest.fixture(scope="module")
def designs(tmp_path_factory):
    from save_odd.domain.deploy import auto_designs
    from save_odd.maritime.domain import MARITIME
    from save_odd.maritime.scenario import read_scenario

    out = tmp_path_factory.mktemp("designs")
    auto_designs(MARITIME, read_scenario(SCENARIO), out, n_designs=2, episodes=2)
    return out


def test_serve_is_registered(capsys):
    assert run_app(["serve", "--help"]) == 0
    out = capsys.readouterr().out
    for option in ("--designs", "--knowledge", "--host", "--port", "--token-file", "--max-batch"):
        assert option in out
    assert "--token " not in out  # never on the command line


def test_the_command_line_loads_no_web_framework():
    code = (
        "import sys, save_odd.cli; "
        "print(','.join(m for m in ('fastapi', 'uvicorn', 'httpx', 'starlette', "
        "'prometheus_client') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_build_setup_is_deploys_save_arm(designs, tmp_path):
    from save_odd.cli.serve import build_setup
    from save_odd.domain.deploy import load_portfolio
    from save_odd.maritime.domain import MARITIME

    portfolio = load_portfolio(MARITIME, designs)
    setup = build_setup(SCENARIO, str(designs), tmp_path / "k.sqlite")
    assert setup.controller == portfolio.initial
    assert set(setup.candidates) == set(portfolio.designs)
    assert setup.model.states == portfolio.scgs[portfolio.initial].states
    assert setup.config.properties == ('P<=0.15 [ F<=120 "f1" ]', 'P<=0.1 [ F<=120 "f2" ]')
    assert setup.odd is not None and len(setup.odd.situations) == setup.model.n_situations
    strict = build_setup(
        SCENARIO,
        str(designs),
        tmp_path / "k.sqlite",
        properties=['P<=0.05 [ F<=120 "f1" ]'],
        forgetting=0.9,
        max_sinks=1,
    )
    assert strict.config.properties == ('P<=0.05 [ F<=120 "f1" ]',)
    assert (strict.config.forgetting, strict.config.max_sinks) == (0.9, 1)


def test_auto_reuses_the_designs_beside_the_knowledge_base(designs, tmp_path):
    from save_odd.cli.serve import build_setup

    shutil.copytree(designs, tmp_path / "designs")
    (tmp_path / "designs" / "marker").write_text("kept")
    setup = build_setup(SCENARIO, "auto", tmp_path / "k.sqlite")
    assert (tmp_path / "designs" / "marker").read_text() == "kept"
    chosen = json.loads((tmp_path / "designs" / "report.json").read_text())["design_time"]
    assert setup.controller == f"design_{chosen:02d}"  # the study's design-time controller


def test_the_check_cadence_is_the_scenarios_step_unless_given(designs, tmp_path):
    from save_odd.cli.serve import build_setup
    from save_odd.maritime.scenario import read_scenario

    setup = build_setup(SCENARIO, str(designs), tmp_path / "k.sqlite")
    assert setup.config.check_every == read_scenario(SCENARIO).time_step_s
    every = build_setup(SCENARIO, str(designs), tmp_path / "k.sqlite", check_every=0.0)
    assert every.config.check_every == 0.0


@pytest.mark.parametrize("command", ["serve", "deploy"])
@pytest.mark.parametrize("value", ["-1", "nan", "inf"])
def test_a_bad_check_every_is_one_line(command, value, capsys):
    assert run_app([command, str(SCENARIO), "--check-every", value]) == 2
    err = capsys.readouterr().err
    assert "--check-every" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize(
    "argv",
    [
        ["serve", str(SCENARIO)],
        ["deploy", str(SCENARIO)],
        ["experiment", "rq2", "--deployment", str(SCENARIO)],
        ["sweep", "--deployment", str(SCENARIO)],
    ],
)
def test_every_save_loop_checks_forgetting_alike(argv, tmp_path, capsys):
    """``--forgetting`` outside (0, 1] is the same one line in each command with a SAVE loop."""
    argv = [*argv, "--forgetting", "0"]
    if argv[0] in ("experiment", "sweep"):
        argv += ["--out", str(tmp_path / "run")]
    assert run_app(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --forgetting must be") and len(err.splitlines()) == 1
