"""The domain registry: a scenario's ``domain:`` names its domain; errors are one line."""

from __future__ import annotations

from importlib.metadata import EntryPoint
from pathlib import Path

import pytest

from save_odd.domain import registry
from save_odd.domain.registry import (
    DEFAULT_DOMAIN,
    ENTRY_POINT_GROUP,
    domain_names,
    get_domain,
    read_domain_scenario,
    scenario_domain,
)
from save_odd.errors import DependencyNotInstalled, SaveOddError, ScenarioError

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "examples" / "maritime" / "scenario.yaml"


def _scenario(tmp_path: Path, head: str) -> Path:
    """The example scenario with ``head`` put first (its ODD found from the copy)."""
    text = SCENARIO.read_text(encoding="utf-8")
    text = text.replace("odd: odd.yaml", f"odd: {SCENARIO.parent / 'odd.yaml'}")
    path = tmp_path / "scenario.yaml"
    path.write_text(head + "\n" + text, encoding="utf-8")
    return path


def test_a_scenario_without_domain_is_maritime() -> None:
    from save_odd.maritime.domain import MARITIME
    from save_odd.maritime.scenario import Scenario

    assert scenario_domain(SCENARIO) == DEFAULT_DOMAIN == "maritime"
    domain, scenario = read_domain_scenario(SCENARIO)
    assert domain is MARITIME and get_domain("maritime") is MARITIME
    assert isinstance(scenario, Scenario) and scenario.domain == "maritime"


def test_a_scenario_naming_maritime(tmp_path: Path) -> None:
    path = _scenario(tmp_path, "domain: maritime")
    domain, scenario = read_domain_scenario(path)
    assert domain.name == "maritime" and scenario.name == "pre-deployment"


def test_builtins_are_known() -> None:
    assert {"maritime", "driving"} <= set(domain_names())


@pytest.mark.parametrize(
    ("head", "error", "words"),
    [
        ("domain: rail", ScenarioError, ["line 1", "domain:", "'rail'", "known:", "maritime"]),
        ("domain: 3", ScenarioError, ["line 1", "domain:", "expected a domain name"]),
        ("domain: ''", ScenarioError, ["line 1", "domain:", "expected a domain name"]),
    ],
)
def test_a_wrong_domain_is_one_line(
    tmp_path: Path, head: str, error: type[SaveOddError], words: list[str]
) -> None:
    path = _scenario(tmp_path, head)
    with pytest.raises(error) as info:
        read_domain_scenario(path)
    text = str(info.value)
    assert len(text.splitlines()) == 1 and text.startswith(str(path))
    for word in words:
        assert word in text


def test_maritime_rejects_another_domain_value(tmp_path: Path) -> None:
    """The maritime scenario itself accepts no other ``domain:`` (the field is a Literal)."""
    from save_odd.maritime.scenario import read_scenario

    with pytest.raises(ScenarioError, match="domain"):
        read_scenario(_scenario(tmp_path, "domain: driving"))


def test_a_domain_whose_extra_is_missing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(registry.BUILTIN_DOMAINS, "ghost", "save_odd_ghost_module.domain:GHOST")
    monkeypatch.setitem(registry.EXTRAS, "ghost", "ghost-sim: pip install 'save-odd[ghost]'")
    path = _scenario(tmp_path, "domain: ghost")
    with pytest.raises(DependencyNotInstalled) as info:
        read_domain_scenario(path)
    text = str(info.value)
    assert len(text.splitlines()) == 1
    assert text.startswith(f"{path}, line 1: domain: the ghost domain is not installed")
    assert "pip install 'save-odd[ghost]'" in text


def test_a_domain_raising_dependency_not_installed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "ghost_dep_domain.py").write_text(
        "from save_odd.errors import DependencyNotInstalled\n"
        "raise DependencyNotInstalled('ghost-sim is not installed')\n",
        encoding="utf-8",
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(registry.BUILTIN_DOMAINS, "ghostdep", "ghost_dep_domain:GHOST")
    with pytest.raises(DependencyNotInstalled, match="ghost-sim is not installed"):
        get_domain("ghostdep", where="x.yaml, line 2: domain: ")


def _entry_points(*pairs: tuple[str, str]) -> object:
    def found(group: str) -> list[EntryPoint]:
        assert group == ENTRY_POINT_GROUP
        return [EntryPoint(name=n, value=v, group=group) for n, v in pairs]

    return found


def test_a_third_party_domain_from_its_entry_point(monkeypatch: pytest.MonkeyPatch) -> None:
    from save_odd.maritime.domain import MARITIME

    points = _entry_points(("toy-sea", "save_odd.maritime.domain:MARITIME"))
    monkeypatch.setattr("importlib.metadata.entry_points", points)
    assert "toy-sea" in domain_names()
    assert get_domain("toy-sea") is MARITIME


@pytest.mark.parametrize(
    ("target", "words"),
    [
        ("save_odd.maritime.domain:OBSERVATIONS", "is not a save_odd Domain"),
        ("save_odd.maritime.domain:NO_SUCH_NAME", "does not exist"),
    ],
)
def test_a_broken_entry_point_is_one_line(
    monkeypatch: pytest.MonkeyPatch, target: str, words: str
) -> None:
    name = "broken-" + target.rsplit(":", 1)[1].lower()
    monkeypatch.setattr("importlib.metadata.entry_points", _entry_points((name, target)))
    with pytest.raises(ScenarioError, match=words):
        get_domain(name)


def test_the_cli_names_an_unknown_domain_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from save_odd.cli.app import run_app

    path = _scenario(tmp_path, "domain: rail")
    for argv in (
        ["simulate", str(path), "--episodes", "1", "-o", str(tmp_path / "t.csv")],
        ["design", str(path), "--controllers", "1", "--episodes", "1"],
        ["deploy", str(path), "--out", str(tmp_path / "run")],
    ):
        assert run_app(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "unknown domain 'rail'" in err


def test_pyproject_declares_the_builtins() -> None:
    import tomllib

    data = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert data["project"]["entry-points"][ENTRY_POINT_GROUP] == registry.BUILTIN_DOMAINS


def test_demo_of_an_unknown_domain_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from save_odd.cli.app import run_app

    monkeypatch.chdir(tmp_path)
    assert run_app(["demo", "--domain", "rail", "--quick", "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "examples/rail/scenario.yaml: scenario not found" in err
