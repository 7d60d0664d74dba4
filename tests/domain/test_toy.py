"""The generic study, deployment and commands on a domain that is not maritime (toy_domain)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import pytest

from save_odd.cli.app import run_app
from save_odd.domain import Domain, DomainScenario, ManagedFleet, Simulator, registry
from save_odd.domain.deploy import auto_designs, run_deploy
from save_odd.domain.study import run_designs
from save_odd.runtime import RuntimeConfig

HERE = Path(__file__).resolve().parent
SCENARIO = HERE / "toy" / "scenario.yaml"
STRICT = RuntimeConfig(properties=('P<=0.01 [ F<=10 "f2" ]',), max_sinks=1)


@pytest.fixture
def toy(monkeypatch: pytest.MonkeyPatch) -> Any:
    """The toy domain, registered as ``toy``."""
    monkeypatch.syspath_prepend(str(HERE))
    monkeypatch.setitem(registry.BUILTIN_DOMAINS, "toy", "toy_domain:TOY")
    domain = registry.get_domain("toy")
    yield domain
    sys.modules.pop("toy_domain", None)


def test_the_toy_is_a_domain(toy: Any) -> None:
    domain, scenario = registry.read_domain_scenario(SCENARIO)
    assert domain is toy and isinstance(toy, Domain) and isinstance(scenario, DomainScenario)
    design = toy.parse_design(toy.default_design)
    assert isinstance(toy.simulator(scenario, design, 2, 0), Simulator)
    from save_odd.odd import ODD

    odd = ODD.from_yaml(scenario.odd_path())
    fleet = toy.fleet(
        scenario,
        {"a": design},
        "a",
        episodes=2,
        seed=0,
        perturbations=[],
        mitigation="stay",
        odd=odd,
        lookahead_s=1.0,
    )
    assert isinstance(fleet, ManagedFleet)


def test_design_study_on_the_toy(toy: Any, tmp_path: Path) -> None:
    scenario = toy.read_scenario(SCENARIO)
    report = run_designs(toy, scenario, n_designs=2, seed=0, episodes=8, out_dir=tmp_path)
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["properties"] == list(scenario.properties)  # the scenario's own
    assert [list(d)[:3] for d in data["designs"]] == [["index", "controller", "up"]] * 2
    assert [d["up"] for d in data["designs"]] == [o.params["up"] for o in report.outcomes]
    md = (tmp_path / "report.md").read_text()
    assert "| # | up | safe | f1 | f2 | most critical situations |" in md
    again = run_designs(toy, scenario, n_designs=2, seed=0, episodes=8, out_dir=tmp_path / "b")
    assert again.to_dict() == report.to_dict()  # seeded


def test_stress_worlds_add_traces_and_a_portfolio_replaces_the_sample(
    toy: Any, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--designs auto`` studies the domain's portfolio, each design also in its stress worlds
    (more rows learnt, the same efficiency source), and records the design-time choice."""
    scenario = toy.read_scenario(SCENARIO)
    plain = run_designs(toy, scenario, n_designs=1, seed=0, episodes=4, out_dir=tmp_path / "a")
    stressed = run_designs(
        toy,
        scenario,
        n_designs=1,
        seed=0,
        episodes=4,
        out_dir=tmp_path / "b",
        stress=[("push:0.9@0",), ("push:0.1@0",)],
    )
    assert stressed.outcomes[0].rows == 3 * plain.outcomes[0].rows
    told: list[tuple[int, int]] = []  # progress counts on through the stress worlds
    run_designs(
        toy,
        scenario,
        n_designs=1,
        seed=0,
        episodes=4,
        out_dir=tmp_path / "c",
        stress=[("push:0.9@0",), ("push:0.1@0",)],
        progress=lambda i, done: told.append((i, done)),
    )
    done = [d for _, d in told]
    assert done == sorted(done) and done[-1] == 3 * 4 * scenario.steps
    assert stressed.outcomes[0].stress_worlds == (("push:0.9@0",), ("push:0.1@0",))
    labels = [d.label for d in toy.sample_designs(3, __import__("numpy").random.default_rng(5))]
    monkeypatch.setattr(type(toy), "portfolio", tuple(labels), raising=False)
    portfolio = auto_designs(toy, scenario, tmp_path / "auto", episodes=4)
    data = json.loads((tmp_path / "auto" / "report.json").read_text())
    assert [d["controller"] for d in data["designs"]] == labels
    chosen = data["design_time"]
    assert portfolio.initial == f"design_{chosen:02d}"
    safe = [d for d in data["designs"] if d["safe"]]
    if safe:
        best = max((d["efficiency"] or 0.0) for d in safe)
        assert data["designs"][chosen]["safe"]
        assert (data["designs"][chosen]["efficiency"] or 0.0) == best
    else:  # nothing passes: the design violating in the fewest situations
        fewest = min(len(d["violated"]) for d in data["designs"])
        assert len(data["designs"][chosen]["violated"]) == fewest


def test_deployment_on_the_toy_adapts(toy: Any, tmp_path: Path) -> None:
    scenario = toy.read_scenario(SCENARIO)
    portfolio = auto_designs(toy, scenario, tmp_path / "designs", n_designs=2, episodes=8)
    result = run_deploy(toy, scenario, portfolio, tmp_path / "run", seeds=4, config=STRICT)
    m = result.metrics
    assert m["domain"] == "toy" and m["mitigation"] == "stay"  # the domain's default
    assert m["perturbations"] == ["push:0.9@20"]
    assert m["baseline"]["adaptations"] == 0 and m["save"]["adaptations"] >= 1
    assert m["save"]["mitigation_steps"] > 0 == m["baseline"]["mitigation_steps"]
    assert m["latency_ms"]["iterations"] == 4 * scenario.steps
    seeds = json.loads((tmp_path / "run" / "timeline.json").read_text())["seeds"]
    assert set(seeds[0]) >= {"baseline_f1", "save_f2", "save_collision"}
    with pytest.raises(Exception, match="unknown mitigation 'slow-down' of the toy domain"):
        run_deploy(toy, scenario, portfolio, tmp_path / "x", seeds=1, mitigation="slow-down")


def test_the_commands_on_the_toy(
    toy: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "t.csv"
    argv = ["simulate", str(SCENARIO), "--episodes", "3", "-o", str(out), "--json"]
    assert run_app(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["domain"] == "toy" and summary["controller"] == "0.5"
    assert set(summary["failures"]) == {"f1", "f2"} and out.is_file()
    assert (
        run_app(
            [
                "design",
                str(SCENARIO),
                "--controllers",
                "2",
                "--episodes",
                "4",
                "-o",
                str(tmp_path / "d"),
            ]
        )
        == 0
    )
    assert "up" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["simulate", "--png", "p.png"], "--png: maritime-only"),
        (["simulate", "--batch", "4"], "--batch: maritime-only"),
        (["design", "--crash-stop", "on"], "--crash-stop: maritime-only"),
        (["deploy", "--mitigation", "slow-down"], "the toy domain); got 'slow-down'"),
    ],
)
def test_maritime_options_on_the_toy_are_one_line(
    toy: Any,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    argv: list[str],
    words: str,
) -> None:
    command, *options = argv
    full = [
        command,
        str(SCENARIO),
        *options,
        *(["-o", str(tmp_path / "o")] if command != "deploy" else ["--out", str(tmp_path / "o")]),
    ]
    assert run_app(full) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err
