"""``with_options``: commands that share a dataclass of options declare them once."""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Annotated

import pytest
import typer
from typer.testing import CliRunner

from save_odd.cli.common import with_options


@dataclass(frozen=True)
class Shared:
    """Two options of every test command."""

    size: Annotated[int, typer.Option(help="A size.")] = 1
    name: Annotated[str, typer.Option(help="A name.")] = "a"


def test_the_command_takes_its_own_options_first_then_the_shared_ones():
    seen: list[tuple[Shared, int]] = []

    @with_options(Shared, name="b")
    def command(shared: Shared, own: Annotated[int, typer.Option()] = 0) -> None:
        seen.append((shared, own))

    assert list(inspect.signature(command).parameters) == ["own", "size", "name"]
    app = typer.Typer()
    app.command()(command)
    result = CliRunner().invoke(app, ["--own", "3", "--size", "2"])
    assert result.exit_code == 0, result.output
    assert seen == [(Shared(size=2, name="b"), 3)]


def test_a_default_for_no_field_is_refused():
    with pytest.raises(TypeError, match="Shared has no field colour"):
        with_options(Shared, colour="red")
