"""Issue 27, item 10: sizes and horizons refused (or answered) before they cost memory or time,
and errors from below the CLI that still become one line."""

from __future__ import annotations

import importlib
import sqlite3
from pathlib import Path

import numpy as np
import pytest
import typer

from save_odd import AugmentedSCG
from save_odd.cli.app import run_app
from save_odd.engine.robust import robust_check
from save_odd.errors import LimitError
from save_odd.odd import ODD
from save_odd.odd.grid import GRID_BYTES, SituationGrid
from save_odd.scg.formats import write_scg


def random_scg(n: int, *, seed: int, counts: bool = True) -> AugmentedSCG:
    """A learnt-looking model: random transition counts, so robust intervals are not points."""
    rng = np.random.default_rng(seed)
    c = rng.integers(0, 30, size=(n + 2, n + 2)).astype(float)
    c[:, n:] *= 0.2  # failures (the last two states) rarer than moves
    c[n:] = 0.0
    return AugmentedSCG.from_counts(
        c, situations=[f"s{i}" for i in range(n)], failures=["f1", "f2"], estimator="mle"
    )


def _big_odd(path: Path, attributes: int = 8, values: int = 40) -> Path:
    lines = ["name: big", "attributes:"]
    for i in range(attributes):
        lines += [f"  - name: a{i}", f"    values: [{', '.join(f'v{j}' for j in range(values))}]"]
    path.write_text("\n".join([*lines, "failures: [f1]", ""]))
    return path


def test_an_odd_of_6_5e12_situations_is_refused_by_its_size(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    odd = _big_odd(tmp_path / "odd.yaml")
    assert run_app(["situations", str(odd)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {odd}: a situation grid of 6,5")
    assert "needs 149.0 TiB, more than the" in err


def test_the_grid_check_comes_before_numpy_allocates() -> None:
    values = tuple(tuple(f"v{j}" for j in range(40)) for _ in range(8))
    with pytest.raises(LimitError, match="6,553,600,000,000 cells"):
        SituationGrid(tuple(f"a{i}" for i in range(8)), values)
    small = SituationGrid(("a", "b"), (("x", "y"), ("u", "v")))
    assert len(small) == 4 and GRID_BYTES * 4 < 1024


def test_a_grid_that_fits_is_built(tmp_path: Path) -> None:
    odd = ODD.from_yaml(_big_odd(tmp_path / "odd.yaml", attributes=3, values=10))
    assert len(odd.situations) == 1000


@pytest.mark.parametrize("seed", range(4))
def test_a_long_robust_horizon_agrees_with_the_unbounded_value(seed: int) -> None:
    scg = random_scg(12, seed=seed)
    far = robust_check(scg, ['P<0.5 [ F<=1000000000000 "f1" ]'])
    unbounded = robust_check(scg, ['P<0.5 [ F "f1" ]'])
    np.testing.assert_allclose(far.values, unbounded.values, atol=1e-9)
    np.testing.assert_array_equal(far.violated, unbounded.violated)


def test_a_robust_horizon_that_does_not_converge_is_refused(tmp_path: Path) -> None:
    leak = 1e-7  # P(F<=k) = 1 - (1 - 1e-7)^k: far from its limit 1 after 2 * 10^5 steps
    P = np.array([[1 - leak, leak], [0.0, 1.0]])
    scg = AugmentedSCG.from_matrix(P, states=["s0", "f1"], failures=["f1"])
    with pytest.raises(LimitError, match=r"robust m(in|ax) until: step bound 10+ reaches no"):
        robust_check(scg, ['P<0.5 [ F<=1000000000000 "f1" ]'])
    path = tmp_path / "m.json"
    write_scg(scg, path)
    code = run_app(["check", str(path), "--robust", "-p", 'P<0.5 [ F<=1000000000000 "f1" ]'])
    assert code == 2


def test_the_cli_check_robust_with_a_far_horizon_finishes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "m.json"
    write_scg(random_scg(8, seed=3), path)
    code = run_app(["check", str(path), "--robust", "-p", 'P<0.99 [ F<=1000000000000 "f1" ]'])
    assert code in (0, 1), capsys.readouterr().err


def test_a_sqlite_error_from_below_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    fake = typer.Typer()

    @fake.command()
    def broken() -> None:
        raise sqlite3.DatabaseError("database disk image is malformed")

    @fake.command()
    def other() -> None:  # two commands: typer keeps the name
        pass

    module = importlib.import_module("save_odd.cli.app")  # the package re-exports `app`
    monkeypatch.setattr(module, "app", fake)
    assert run_app(["broken"]) == 2
    err = capsys.readouterr().err
    assert err == "error: knowledge base: SQLite says database disk image is malformed\n"
