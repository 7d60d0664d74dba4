from __future__ import annotations

import json
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

import save_odd.cli.ais
import save_odd.engine
from save_odd.cli.app import run_app
from save_odd.maritime.ais.report import Criticality, check_criticality
from save_odd.odd import ODD
from save_odd.scg import AugmentedSCG


def _traffic(kit: SimpleNamespace, path: Path) -> Path:
    ships = [
        kit.Ship(366000001, 70, 0.0, 0.0, 10.0, 0.0),
        kit.Ship(366000002, 80, 100.0, 3000.0, 10.0, 180.0),
        kit.Ship(366000003, 37, 1000.0, 2000.0, 10.0, 270.0),
        kit.Ship(366000004, 90, 500.0, 500.0, 0.0, 0.0),
    ]
    return kit.write_csv(ships, path)


def test_ais_learn_report(
    kit: SimpleNamespace, tmp_path: Path, odd_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = _traffic(kit, tmp_path / "in.csv")
    out = tmp_path / "traces.parquet"
    steps = tmp_path / "steps.parquet"
    rc = run_app(
        [
            "ais",
            str(src),
            "--odd",
            str(odd_file),
            "--step",
            "60",
            "-o",
            str(out),
            "--steps-out",
            str(steps),
            "--json",
        ]
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["vessels"] == 4 and summary["own_ship_vessels"] == 3
    assert summary["failures"]["f1"] >= 2 and summary["cleaning"]["read"] == 244
    traces = pd.read_parquet(out)
    assert len(traces) == summary["rows"] and traces["failure"].isin(["", "f1", "f2"]).all()
    rc = run_app(["learn", str(odd_file), str(out), "-o", str(tmp_path / "scg.json")])
    assert rc == 0
    capsys.readouterr()
    figs = tmp_path / "fig"
    rc = run_app(
        [
            "ais-report",
            str(out),
            "--odd",
            str(odd_file),
            "--scg",
            str(tmp_path / "scg.json"),
            "--steps",
            str(steps),
            "-o",
            str(figs),
            "--json",
        ]
    )
    assert rc == 0
    report = json.loads(capsys.readouterr().out)
    names = sorted(Path(f).name for f in report["files"])
    assert names == [
        "ais_critical.png",
        "ais_row_support.png",
        "ais_situations.png",
        "ais_tracks.png",
    ]
    assert all((figs / n).stat().st_size > 1000 for n in names)
    # without --scg (learned from the traces) and --steps (map of the own ships only)
    rc = run_app(["ais-report", str(out), "--odd", str(odd_file), "-o", str(tmp_path / "f2")])
    assert rc == 0 and (tmp_path / "f2" / "ais_tracks.png").exists()


def test_csv_output_and_bad_input(
    kit: SimpleNamespace, tmp_path: Path, odd_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = _traffic(kit, tmp_path / "in.csv")
    out = tmp_path / "traces.csv"
    assert run_app(["ais", str(src), "--odd", str(odd_file), "-o", str(out)]) == 0
    assert "situations seen" in capsys.readouterr().out
    back = pd.read_csv(out, keep_default_na=False, na_values=[""])
    assert np.isinf(back["ttc_s"]).any()
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    assert run_app(["ais", str(bad), "--odd", str(odd_file), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "bad.csv" in err and "line 1" in err
    assert (
        run_app(["ais", str(src), "--odd", str(odd_file), "-o", str(out), "--format", "kml"]) == 2
    )
    assert (
        run_app(["ais-report", str(src), "--odd", str(odd_file), "-o", str(tmp_path / "f")]) == 2
    )  # reports, not traces


def _tiny_scg(odd_file: Path) -> AugmentedSCG:
    odd = ODD.from_yaml(odd_file)
    n = len(odd.situations) + len(odd.failures)
    counts = np.eye(n) * 5
    counts[1, len(odd.situations)] = 5
    return AugmentedSCG.from_counts(
        counts,
        situations=[s.id for s in odd.situations],
        failures=odd.failures,
        names=[s.name for s in odd.situations],
        odd=odd,
        estimator="mle",
    )


def test_criticality_with_and_without_engine_check(
    odd_file: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    scg = _tiny_scg(odd_file)
    monkeypatch.setitem(sys.modules, "save_odd.engine", None)  # as if not installed
    missing = check_criticality(scg)
    assert missing.ranking == () and "not available" in missing.message

    def fake(model: AugmentedSCG, props: list[str]) -> SimpleNamespace:
        v = np.zeros((model.n_situations, 1))
        v[1], v[4], v[6] = 0.9, 0.3, 0.5
        return SimpleNamespace(values=v, criticality=np.maximum(v[:, 0] - 0.4, 0.0))

    monkeypatch.delitem(sys.modules, "save_odd.engine")
    monkeypatch.setitem(sys.modules, "save_odd.engine", save_odd.engine)
    monkeypatch.setattr(save_odd.engine, "check", fake)
    crit = check_criticality(scg)
    assert isinstance(crit, Criticality) and crit.message == ""
    assert [r[0] for r in crit.ranking[:3]] == ["s2", "s7", "s5"]
    assert crit.ranking[0][2:] == (0.9, pytest.approx(0.5))

    def broken(model: AugmentedSCG, props: list[str]) -> None:
        raise RuntimeError("boom")

    monkeypatch.setattr(save_odd.engine, "check", broken)
    assert "boom" in check_criticality(scg).message


def test_criticality_with_the_real_engine(odd_file: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    crit = check_criticality(_tiny_scg(odd_file))
    assert crit.message == "" and crit.ranking[0][0] == "s2"
    assert crit.ranking[0][2] == pytest.approx(1 - (1 - 5 / 10) ** 10, rel=1e-6)
    assert crit.ranking[0][3] > 0


@pytest.mark.parametrize(
    ("step", "match"),
    [("0.001", "--step must be at least 1 s"), ("inf", "--step must be a finite number")],
)
def test_ais_step_is_validated_by_name(
    kit: SimpleNamespace,
    tmp_path: Path,
    odd_file: Path,
    capsys: pytest.CaptureFixture[str],
    step: str,
    match: str,
) -> None:
    src = _traffic(kit, tmp_path / "in.csv")
    out = tmp_path / "t.csv"
    assert run_app(["ais", str(src), "--odd", str(odd_file), "-o", str(out), "--step", step]) == 2
    err = capsys.readouterr().err.strip()
    assert match in err and "\n" not in err and not out.exists()


@pytest.mark.parametrize(
    ("name", "text", "match"),
    [
        ("far.nmea", "\\c:1e30*00\\!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*23\n", "line 1"),
        ("none.nmea", "# log\n!AIVDM,1,1,,A,13HOI:0P0000VOHLCnHQKwvL05Ip,0*23\n", "no line"),
        ("far.csv", "MMSI,BaseDateTime,LAT,LON,SOG,COG\n1,9999-01-01T00:00:00,1,2,3,4\n", "line 2"),
    ],
)
def test_ais_bad_times_are_one_line_exit_2(
    tmp_path: Path,
    odd_file: Path,
    capsys: pytest.CaptureFixture[str],
    name: str,
    text: str,
    match: str,
) -> None:
    src = tmp_path / name
    src.write_text(text)
    assert run_app(["ais", str(src), "--odd", str(odd_file), "-o", str(tmp_path / "t.csv")]) == 2
    err = " ".join(capsys.readouterr().err.split())  # rich may wrap the one line
    assert name in err and match in err and "internal error" not in err
