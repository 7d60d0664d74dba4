"""A third domain is a folder and an entry point: the toy domain, installed as a package would be.

Nothing of SAVE's is patched: a ``dist-info`` folder declares ``toy = toy_domain:TOY`` in the
entry-point group ``save_odd.domains`` (what ``pip install`` of a package with that
``pyproject.toml`` line writes), and the commands find it through the registry.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from save_odd.cli.app import run_app
from save_odd.domain import registry

HERE = Path(__file__).resolve().parent
SCENARIO = HERE / "toy" / "scenario.yaml"


@pytest.fixture
def installed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """``toy_domain`` on the path with an installed distribution's entry point."""
    site = tmp_path / "site"
    info = site / "save_odd_toy-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: save-odd-toy\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[save_odd.domains]\ntoy = toy_domain:TOY\n")
    (site / "toy_domain.py").write_text((HERE / "toy_domain.py").read_text(encoding="utf-8"))
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.setattr(registry, "_LOADED", {})
    yield site
    sys.modules.pop("toy_domain", None)


def test_the_registry_finds_the_entry_point(installed: Path) -> None:
    assert "toy" not in registry.BUILTIN_DOMAINS
    assert "toy" in registry.domain_names()
    domain, scenario = registry.read_domain_scenario(SCENARIO)
    assert domain.name == "toy" and type(domain).__module__ == "toy_domain"
    assert scenario.steps == 60


def test_design_and_deploy_commands_on_the_installed_domain(
    installed: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    designs = tmp_path / "designs"
    argv = ["design", str(SCENARIO), "--controllers", "2", "--episodes", "4", "--json"]
    assert run_app([*argv, "-o", str(designs)]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [d["controller"] for d in report["designs"]] == [
        json.loads((designs / "report.json").read_text())["designs"][i]["controller"]
        for i in range(2)
    ]
    argv = ["deploy", str(SCENARIO), "--designs", str(designs), "--ships", "2", "--json"]
    assert run_app([*argv, "--out", str(tmp_path / "run")]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["domain"] == "toy" and metrics["mitigation"] == "stay"
    assert metrics["lookahead_s"] == 10.0  # the toy names no look-ahead: the default
