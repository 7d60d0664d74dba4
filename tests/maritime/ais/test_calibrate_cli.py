from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from save_odd.cli.app import run_app
from save_odd.maritime.scenario import read_scenario


def _traffic(kit: SimpleNamespace, path: Path) -> Path:
    ships = [
        kit.Ship(366000001, 70, 0.0, 0.0, 10.0, 0.0),
        kit.Ship(366000002, 80, 100.0, 3000.0, 10.0, 180.0),
        kit.Ship(366000003, 37, 1000.0, 2000.0, 10.0, 270.0),
        kit.Ship(366000004, 37, 9000.0, 9000.0, 6.0, 90.0),
    ]
    return kit.write_csv(ships, path)


def test_calibrate_writes_a_scenario_simulate_runs(
    kit: SimpleNamespace, tmp_path: Path, odd_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    src = _traffic(kit, tmp_path / "in.csv")
    out = tmp_path / "sub" / "calibrated.yaml"
    args = ["calibrate", str(src), "--odd", str(odd_file), "-o", str(out), "--episodes", "2"]
    assert run_app([*args, "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary["tv"]) == {"base_vs_ais", "calibrated_vs_ais"}
    for d in summary["tv"].values():
        assert 0.0 <= d["with_out_of_odd"] <= 1.0
    b = summary["estimates"]["types"]["B"]
    assert b["intensity"]["low"] <= b["intensity"]["value"] <= b["intensity"]["high"]
    sc = read_scenario(out)
    assert sc.odd_path().resolve() == odd_file.resolve()
    assert summary["scenario"]["counts"] == {k: v.count for k, v in sc.vessels.items()}
    assert len(sc.regimes) == 2 == len(summary["scenario"]["regimes"])  # the default
    assert summary["estimates"]["density_fit_tv"]["regimes"] is not None
    traces = tmp_path / "t.parquet"
    assert run_app(["simulate", str(out), "--episodes", "1", "-o", str(traces), "--json"]) == 0
    capsys.readouterr()
    assert run_app([*args, "--holdout", "0.5", "--area", "39,41,-71,-69"]) == 0
    assert "TV calibrated_vs_ais" in capsys.readouterr().out
    example = Path(__file__).resolve().parents[3] / "examples" / "maritime" / "scenario.yaml"
    png = tmp_path / "pics" / "verdicts.png"
    more = ["--regimes", "1", "--scenario", str(example), "--figure", str(png), "--json"]
    assert run_app([*args, *more]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["estimates"]["regimes"] is None and read_scenario(out).regimes == ()
    verdicts = summary["verdicts"]  # the example's properties, on the AIS clock of 60 s
    assert verdicts["properties"] == ['P<=0.15 [ F<=2 "f1" ]', 'P<=0.1 [ F<=2 "f2" ]']
    assert len(verdicts["situations"]) == 17 and png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("case", "needle"),
    [
        ("missing", "missing.csv"),
        ("garbage", "garbage.csv"),
        ("area", "--area 10,11,10,11: none of the"),
        ("bad_area", "--area 'x,1': expected"),
        ("odd", "bad-odd.yaml"),
        ("output", "must end in .yaml"),
        ("holdout", "--holdout"),
        ("regimes", "--regimes"),
        ("figure", "--figure"),
    ],
)
def test_calibrate_bad_input_is_one_line(
    case: str,
    needle: str,
    kit: SimpleNamespace,
    tmp_path: Path,
    odd_file: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    src = _traffic(kit, tmp_path / "in.csv")
    odd, out, extra = odd_file, tmp_path / "c.yaml", []
    if case == "missing":
        src = tmp_path / "missing.csv"
    elif case == "garbage":
        src = tmp_path / "garbage.csv"
        src.write_bytes(b"\x00\x01 not ais at all\n\xff\xfe\n")
    elif case == "area":
        extra = ["--area", "10,11,10,11"]
    elif case == "bad_area":
        extra = ["--area", "x,1"]
    elif case == "odd":
        odd = tmp_path / "bad-odd.yaml"
        odd.write_text("name: [unclosed\n", encoding="utf-8")
    elif case == "output":
        out = tmp_path / "c.txt"
    elif case == "regimes":
        extra = ["--regimes", "3"]
    elif case == "figure":
        extra = ["--figure", str(tmp_path / "v.jpg")]
    else:
        extra = ["--holdout", "1.5"]
    rc = run_app(["calibrate", str(src), "--odd", str(odd), "-o", str(out), *extra])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
