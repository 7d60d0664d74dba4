"""Fixtures of the service tests: a toy loop setup, a maritime design folder, real servers."""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

from support import SCENARIO, Server, start_server, toy_setup

from save_odd.service import ServiceSetup


@pytest.fixture
def toy(tmp_path: Path) -> ServiceSetup:
    return toy_setup(tmp_path / "knowledge.sqlite")


@pytest.fixture(scope="session")
def designs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small `save-odd design` folder of the maritime example (2 designs x 2 episodes)."""
    from save_odd.domain.deploy import auto_designs
    from save_odd.maritime.domain import MARITIME
    from save_odd.maritime.scenario import read_scenario

    out = tmp_path_factory.mktemp("designs")
    auto_designs(MARITIME, read_scenario(SCENARIO), out, n_designs=2, episodes=2)
    return out


@pytest.fixture
def serve(tmp_path: Path) -> Iterator[Callable[..., Server]]:
    """Start `save-odd serve` subprocesses; every one is killed at the end."""
    started: list[Server] = []

    def start(knowledge: Path, designs: Path, **kwargs: object) -> Server:
        server = start_server(knowledge, designs, tmp_path / "serve.log", **kwargs)  # type: ignore[arg-type]
        started.append(server)
        return server

    try:
        yield start
    finally:
        for server in started:
            server.kill()
