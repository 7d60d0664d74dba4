"""examples/service/closed_loop.py: deploy's closed loop over HTTP makes deploy's decisions."""

from __future__ import annotations

import importlib.util

from support import REPO, SCENARIO, TOKEN, start_server

from save_odd.domain.deploy import deploy_config, deploy_perturbations, load_portfolio, run_deploy
from save_odd.maritime.domain import MARITIME
from save_odd.maritime.scenario import read_scenario
from save_odd.runtime.client import SaveClient

STRICT = ('P<=0.05 [ F<=120 "f1" ]', 'P<=0.05 [ F<=120 "f2" ]')  # violated early: it adapts


def example():
    path = REPO / "examples" / "service" / "closed_loop.py"
    spec = importlib.util.spec_from_file_location("closed_loop", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_example_over_http_decides_as_deploy_in_process(designs, tmp_path):
    sc = read_scenario(SCENARIO)
    portfolio = load_portfolio(MARITIME, designs)
    perts = deploy_perturbations(MARITIME, sc)
    seeds, steps = 3, 250
    # as `serve` builds it (one check a step), but robust: a service is sent observations, not
    # the world quantities a twin needs, so its twin selection falls back to robust selection
    config = deploy_config(MARITIME, sc, properties=STRICT, selection="robust")
    assert config.check_every == sc.time_step_s
    local = run_deploy(
        MARITIME,
        sc,
        portfolio,
        tmp_path / "deploy",
        seeds=seeds,
        steps=steps,
        perturbations=perts,
        config=config,
    )
    extra = tuple(a for p in STRICT for a in ("--property", p))
    server = start_server(tmp_path / "k.sqlite", designs, tmp_path / "serve.log", extra=extra)
    try:
        with SaveClient(server.url, token=TOKEN) as client:
            remote = example().run_fleet(
                client, sc, portfolio, seeds=seeds, seed=sc.seed, steps=steps, perturbations=perts
            )
    finally:
        server.kill()
    assert [d.kind for d in local.save.decisions].count("adapt") >= 1  # the loop does adapt
    assert remote == list(local.save.decisions)


def test_the_example_command_line(designs, tmp_path, capsys, monkeypatch):
    server = start_server(tmp_path / "k.sqlite", designs, tmp_path / "serve.log")
    monkeypatch.setenv("SAVE_ODD_TOKEN", TOKEN)
    try:
        args = [str(SCENARIO), "--designs", str(designs), "--url", server.url]
        assert example().main([*args, "--seeds", "2", "--steps", "30"]) == 0
        assert "decisions (" in capsys.readouterr().out
        monkeypatch.setenv("SAVE_ODD_TOKEN", "wrong")
        assert example().main([*args, "--steps", "1"]) == 2
        assert "401" in capsys.readouterr().err
    finally:
        server.kill()
