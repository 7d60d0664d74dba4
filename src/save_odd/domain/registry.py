"""The registry of domains: a scenario file's ``domain:`` names the case study it belongs to.

Built-in domains are named by entry-point strings (``module:attribute``, loaded on first use,
the way Gymnasium registers environments); a third-party package adds its own under the
entry-point group :data:`ENTRY_POINT_GROUP` in its ``pyproject.toml``::

    [project.entry-points."save_odd.domains"]
    rail = "my_package.rail:RAIL"
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from save_odd.domain.protocol import Domain, DomainScenario
from save_odd.errors import DependencyNotInstalled, ScenarioError

__all__ = [
    "BUILTIN_DOMAINS",
    "DEFAULT_DOMAIN",
    "ENTRY_POINT_GROUP",
    "EXTRAS",
    "domain_names",
    "get_domain",
    "read_domain_scenario",
    "scenario_domain",
]

ENTRY_POINT_GROUP = "save_odd.domains"
"""The entry-point group third-party domains register under."""

DEFAULT_DOMAIN = "maritime"
"""The domain of a scenario file without a ``domain:`` key (every scenario before there were
several domains)."""

BUILTIN_DOMAINS: dict[str, str] = {
    "maritime": "save_odd.maritime.domain:MARITIME",
    "driving": "save_odd.driving.domain:DRIVING",
}
"""The domains shipped with SAVE-ODD, by entry-point string (also declared in pyproject)."""

EXTRAS: dict[str, str] = {"driving": "highway-env: pip install 'save-odd[driving]'"}
"""What a built-in domain needs installed beyond SAVE-ODD's own dependencies."""

_LOADED: dict[str, Domain] = {}


def _entry_points() -> dict[str, str]:
    """Third-party domains: name -> entry-point string (the built-ins take precedence)."""
    from importlib.metadata import entry_points

    return {ep.name: ep.value for ep in entry_points(group=ENTRY_POINT_GROUP)}


def domain_names() -> tuple[str, ...]:
    """Every domain known: the built-ins and the registered entry points, sorted."""
    return tuple(sorted({**_entry_points(), **BUILTIN_DOMAINS}))


def _load(name: str, target: str, where: str) -> Domain:
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
        found: Any = getattr(module, attr) if attr else module
    except DependencyNotInstalled as exc:
        raise DependencyNotInstalled(f"{where}the {name} domain is not installed ({exc})") from None
    except ImportError as exc:
        need = EXTRAS.get(name)
        how = f"it needs {need}" if need else f"cannot import {module_name}: {exc}"
        raise DependencyNotInstalled(f"{where}the {name} domain is not installed ({how})") from None
    except AttributeError:
        raise ScenarioError(f"{where}domain {name!r}: {target} does not exist") from None
    if not isinstance(found, Domain):
        raise ScenarioError(f"{where}domain {name!r}: {target} is not a save_odd Domain")
    return found


def get_domain(name: str, *, where: str = "") -> Domain:
    """The domain called ``name`` (loaded once).

    Args:
        name: A scenario file's ``domain:`` (``maritime``, ``driving``, or a registered one).
        where: Prefix of the error message (e.g. ``"scenario.yaml, line 2: domain: "``).

    Raises:
        ScenarioError: No domain of that name (the message lists the known ones).
        DependencyNotInstalled: The domain needs a package that is not installed (the
            message says which and how to install it).
    """
    if name in _LOADED:
        return _LOADED[name]
    target = BUILTIN_DOMAINS.get(name) or _entry_points().get(name)
    if target is None:
        known = ", ".join(domain_names())
        raise ScenarioError(
            f"{where}unknown domain {name!r} (known: {known}; another registers an entry "
            f"point in the group {ENTRY_POINT_GROUP!r})"
        )
    domain = _load(name, target, where)
    _LOADED[name] = domain
    return domain


def _where(path: Path, line: int | None) -> str:
    return f"{path}, line {line}: domain: " if line else f"{path}: domain: "


def _named(path: Path) -> tuple[str, int | None]:
    """The ``domain:`` of a scenario file and its line (None: the file has none)."""
    from save_odd.io.yaml_lines import read_located_yaml

    located = read_located_yaml(path, what="scenario file", error=ScenarioError)
    if not isinstance(located.data, dict):
        raise ScenarioError(f"{path}: expected a mapping (a scenario file)")
    if "domain" not in located.data:
        return DEFAULT_DOMAIN, None
    name, line = located.data["domain"], located.line_of(("domain",))
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{_where(path, line)}expected a domain name, got {name!r}")
    return name, line


def scenario_domain(path: str | Path) -> str:
    """The ``domain:`` of a scenario file (:data:`DEFAULT_DOMAIN` when it has none).

    Raises:
        ScenarioError: The file cannot be read, is not a YAML mapping, or its ``domain:`` is
            not a name.
    """
    return _named(Path(path))[0]


def read_domain_scenario(path: str | Path) -> tuple[Domain, DomainScenario]:
    """The domain a scenario file names and the scenario, read by that domain.

    Raises:
        ScenarioError: The file, its ``domain:`` or the scenario is wrong (one line naming
            the file, line and field).
        DependencyNotInstalled: The domain's extra is not installed.
    """
    p = Path(path)
    name, line = _named(p)
    domain = get_domain(name, where=_where(p, line))
    return domain, domain.read_scenario(p)
