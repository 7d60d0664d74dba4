"""``save-odd trial``: JSON per the interface, folders, and one-line errors with exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from save_odd.cli.app import run_app

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "maritime" / "encounters"


def test_trial_json(capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["trial", str(EXAMPLES / "imazu02.yaml"), str(EXAMPLES / "dnv_baseline_03.json"),
            "--design", "1,1,1", "--json"]  # fmt: skip
    assert run_app(argv) == 0
    cases = json.loads(capsys.readouterr().out)["cases"]
    assert [c["format"] for c in cases] == ["colav-simulator", "dnv-traffic-situation"]
    assert cases[0]["name"] == "imazu02" and cases[0]["targets"] == 1
    assert isinstance(cases[0]["colregs"]["violations"], list)


def test_trial_table_and_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = tmp_path / "in"
    src.mkdir()
    (src / "a.yaml").write_text((EXAMPLES / "imazu01.yaml").read_text())
    (src / "notes.yaml").write_text("just: notes\n")  # not an encounter: skipped in a folder
    assert run_app(["trial", str(src), "--out", str(tmp_path / "out")]) == 0
    text = capsys.readouterr().out
    assert "| 1,1,1 | imazu01 | 1 |" in text
    assert (tmp_path / "out" / "design_00" / "a.situation_output.json").is_file()


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("ship_list: [{csog_state: [0, 0, 5, 0]}, {csog_state: [100, 0, 500, 0]}]\n",
         "ship_list[1].csog_state[2]"),
        ('{"ownShip": {"initial": {"position": {"lat": 95, "lon": 0}, "sog": 5, "cog": 0}},'
         ' "targetShips": []}', "ownShip.initial.position.lat"),
    ],
)  # fmt: skip
def test_bad_foreign_file_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, field: str
) -> None:
    bad = tmp_path / ("bad.json" if text.startswith("{") else "bad.yaml")
    bad.write_text(text)
    assert run_app(["trial", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert str(bad) in err and field in err and len(err.splitlines()) == 1
    assert "Traceback" not in err


def test_an_odd_listing_colregs_counts_a_breach_as_a_failure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    odd_text = (EXAMPLES.parent / "odd.yaml").read_text()
    odd_text = odd_text.replace("  f2: near collision", "  f2: near collision\n  colregs: breach")
    odd = tmp_path / "odd.yaml"
    odd.write_text(odd_text)
    argv = ["trial", str(EXAMPLES / "imazu01.yaml"), "--odd", str(odd), "--json"]
    assert run_app(argv) == 0
    case = json.loads(capsys.readouterr().out)["cases"][0]
    breach = ["colregs"] if case["colregs"]["violations"] else []
    assert case["failures"] == [k for k in ("f1", "f2") if case[k]] + breach
    assert breach  # the design-time MASS breaks rule 14 in Imazu's case 1 (docs/trials.md)
