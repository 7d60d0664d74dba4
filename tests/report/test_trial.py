"""The sea-trial section: a trial folder's table and pictures, and a damaged trial.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from save_odd.cli.app import run_app
from save_odd.experiments.trial import run_trial, write_trial_outputs
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.encounters import read_encounter
from save_odd.report.run import collect_sections

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "maritime" / "encounters"


@pytest.fixture(scope="module")
def trial_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("trial")
    cases = [read_encounter(EXAMPLES / n) for n in ("imazu01.yaml", "dnv_baseline_02.json")]
    write_trial_outputs(run_trial(cases, [ControllerDesign(1.0, 1.0, 1.0)]), out)
    return out


def test_a_trial_folder_reports_its_table_and_tracks(trial_folder: Path) -> None:
    sections = collect_sections(trial_folder)
    trial = next(s for s in sections if s.title.startswith("Sea trials"))
    (table,) = trial.tables
    assert [row[1] for row in table.rows] == ["imazu01", "DNV baseline 02: CR-GW"]
    assert table.rows[0][9].startswith("rule ") and "2 runs: 0 with a collision" in trial.text
    figures = next(s for s in sections if s.title == "Figures from the run").figures
    assert len(figures) == 2 and all(f.png.startswith(b"\x89PNG") for f in figures)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda d: d["cases"][0].pop("f2"), "'f2' is missing"),
        (lambda d: d["cases"][0].update(cpa_m=-5), "cases[0].cpa_m"),
        (lambda d: d["cases"][0]["colregs"].update(violations=[{"rule": 14}]), "rule"),
        (lambda d: d.update(cases=[]), "empty"),
    ],
)
def test_a_damaged_trial_file_is_one_line(
    trial_folder: Path,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    change: object,
    field: str,
) -> None:
    data = json.loads((trial_folder / "trial.json").read_text())
    change(data)  # type: ignore[operator]
    (tmp_path / "trial.json").write_text(json.dumps(data))
    code = run_app(["report", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and field in err and len(err.splitlines()) == 1, err
