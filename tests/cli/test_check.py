from __future__ import annotations

import json
from pathlib import Path

import pytest

from save_odd.cli.app import run_app
from save_odd.scg import AugmentedSCG


@pytest.fixture
def scg_file(tmp_path: Path, small_scg: AugmentedSCG) -> Path:
    path = tmp_path / "scg.json"
    small_scg.save(path)
    return path


def test_check_json_and_exit_code(scg_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = run_app(["check", str(scg_file), "-p", 'P<0.2 [ F<=2 "f1" ]', "--json"])
    assert code == 1
    data = json.loads(capsys.readouterr().out)
    assert data["properties"] == ['P<0.2 [ F<=2 "f1" ]']
    assert [s["id"] for s in data["situations"]] == ["s1", "s2", "s3"]
    assert data["situations"][0]["values"] == [pytest.approx(0.27)]
    assert data["situations"][0]["violated"] == [True]
    assert data["situations"][2]["criticality"] == 0.0
    assert data["ranking"] == ["s2", "s1"]


def test_check_all_satisfied_exits_0(scg_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_app(["check", str(scg_file), "-p", 'P<0.999 [ F<=2 "f1" ]']) == 0
    out = capsys.readouterr().out
    assert "all properties hold" in out


def test_check_table_output(scg_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = run_app(["check", str(scg_file), "-p", 'P<0.2 [ F<=2 "f1" ]', "-p", 'P=? [ F "f2" ]'])
    assert code == 1
    out = capsys.readouterr().out
    assert "critical situations (2)" in out and "1. s2" in out


def test_check_props_and_bounds_files(
    tmp_path: Path, scg_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "props.pctl").write_text("P=?[F<50 s=f1]\nP=?[F<50 s=f2]\n")
    (tmp_path / "bounds.txt").write_text("<0.99\n<0.95\n")
    code = run_app(
        [
            "check",
            str(scg_file),
            "--props",
            str(tmp_path / "props.pctl"),
            "--bounds",
            str(tmp_path / "bounds.txt"),
            "--json",
        ]
    )
    assert code == 0
    data = json.loads(capsys.readouterr().out)
    assert data["properties"] == ['P<0.99 [ F<=49 "f1" ]', 'P<0.95 [ F<=49 "f2" ]']


def test_check_storm_engine(scg_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("stormpy")
    code = run_app(
        ["check", str(scg_file), "-p", 'P<0.2 [ F<=2 "f1" ]', "--engine", "storm", "--json"]
    )
    assert code == 1
    data = json.loads(capsys.readouterr().out)
    assert data["engine"] == "storm"
    assert data["situations"][0]["values"] == [pytest.approx(0.27, abs=1e-12)]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["-p", 'P<0.2 [ F<=2 "nope" ]'], "unknown label 'nope'"),
        (["-p", "P<0.2 [ F<=2 ]"], "cannot parse"),
        ([], "no properties"),
        (["-p", 'P=? [ F "f1" ]', "--engine", "prism"], "--engine must be one of"),
        (["-p", 'P=? [ F "f1" ]', "--robust", "--engine", "storm"], "native engine only"),
        (["-p", 'P=? [ F "f1" ]', "--robust", "--confidence", "1.5"], "confidence must be in"),
        (["-p", 'P=? [ F "f1" ]', "--aggregation", "mean"], "--aggregation must be one of"),
    ],
)
def test_check_bad_input_exit_2(
    scg_file: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    assert run_app(["check", str(scg_file), *args]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert len(err.strip().splitlines()) == 1


def test_check_missing_file_exit_2(tmp_path: Path) -> None:
    assert run_app(["check", str(tmp_path / "none.json"), "-p", 'P=? [ F "f1" ]']) == 2


def test_export(tmp_path: Path, scg_file: Path) -> None:
    model, props = tmp_path / "model.pm", tmp_path / "props.pctl"
    code = run_app(
        [
            "export",
            str(scg_file),
            "--prism",
            str(model),
            "--props",
            str(props),
            "-p",
            'P<0.99 [ F<=50 "f1" ]',
            "--initial",
            "s2",
        ]
    )
    assert code == 0
    assert "const int init_situation = 1;" in model.read_text()
    assert '"p1": P<0.99 [ F<=50 "f1" ];' in props.read_text()
    assert run_app(["export", str(scg_file), "--prism", str(model)]) == 0
    assert run_app(["export", str(scg_file)]) == 2
    assert run_app(["export", str(scg_file), "--props", str(props)]) == 2


def test_checking_a_small_dense_model_does_not_import_scipy_sparse(tmp_path: Path) -> None:
    """The start-up budget of ``save-odd check`` (issue 12): scipy.sparse only for sparse models."""
    import os
    import subprocess
    import sys

    from save_odd.scg import write_json
    from save_odd.scg.synthetic import random_scg

    path = tmp_path / "scg17.json"
    write_json(random_scg(0, 17), path)
    code = (
        "import sys\n"
        "from save_odd.cli.app import run_app\n"
        f"run_app(['check', {str(path)!r}, '-p', 'P<0.99 [ F<=50 \"f1\" ]'])\n"
        "print('scipy.sparse' in sys.modules)\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False, env=env
    )
    assert out.stdout.strip().splitlines()[-1] == "False", out.stderr
