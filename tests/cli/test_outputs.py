"""Every command that writes files leaves the old ones intact when it fails (io.atomic)."""

from __future__ import annotations

import errno
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest

from save_odd.cli.app import run_app
from save_odd.scg import AugmentedSCG

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "maritime"
PROP = 'P<0.2 [ F<=2 "f1" ]'
OLD = "old content, must survive\n"


def _one_line(text: str) -> str:
    lines = text.strip().splitlines()
    assert len(lines) == 1, text
    return lines[0]


def _listing(folder: Path) -> list[str]:
    """Every entry below ``folder``: no staging file (``.xxxxxxxx.name``) may be left behind."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.fixture
def traces(tmp_path: Path) -> Path:
    path = tmp_path / "t.csv"
    pd.DataFrame(
        {
            "episode": [0, 0, 0],
            "step": [0, 1, 2],
            "count_a": [0, 1, 1],
            "count_b": [1, 1, 1],
            "ttc_s": [500, 50, 20],
            "failure": ["", "", "f1"],
        }
    ).to_csv(path, index=False)
    return path


@pytest.fixture
def scg_file(tmp_path: Path, small_scg: AugmentedSCG) -> Path:
    path = tmp_path / "scg.json"
    small_scg.save(path)
    return path


def test_learn_failure_keeps_the_previous_scg(
    tmp_path: Path, maritime_odd_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = tmp_path / "good.json"
    good.write_text(OLD)
    bad = tmp_path / "bad.csv"
    bad.write_text("episode,step\n0,x\n")
    assert run_app(["learn", str(maritime_odd_path), str(bad), "-o", str(good)]) == 2
    capsys.readouterr()
    assert good.read_text() == OLD
    assert _listing(tmp_path) == ["bad.csv", "good.json"]


def test_learn_writes_and_replaces(
    tmp_path: Path, maritime_odd_path: Path, traces: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = tmp_path / "good.json"
    good.write_text(OLD)
    assert run_app(["learn", str(maritime_odd_path), str(traces), "-o", str(good)]) == 0
    assert f"-> {good}" in capsys.readouterr().out.replace("\n", "")
    assert AugmentedSCG.load(good).n_situations == 17
    assert _listing(tmp_path) == ["good.json", "t.csv"]


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_full_disk_is_one_line_exit_2(
    maritime_odd_path: Path, traces: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert run_app(["learn", str(maritime_odd_path), str(traces), "-o", "/dev/full"]) == 2
    line = _one_line(capsys.readouterr().err)
    assert line == "error: /dev/full: cannot write (No space left on device)"


def test_export_second_output_in_missing_folder(
    tmp_path: Path, scg_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = tmp_path / "good.pm"
    good.write_text(OLD)
    props = tmp_path / "nodir" / "p.pctl"
    argv = ["export", str(scg_file), "--prism", str(good), "--props", str(props), "-p", PROP]
    assert run_app(argv) == 2
    assert "nodir does not exist" in _one_line(capsys.readouterr().err)
    assert good.read_text() == OLD
    assert _listing(tmp_path) == ["good.pm", "scg.json"]
    argv[argv.index(str(props))] = str(tmp_path / "p.pctl")
    assert run_app(argv) == 0
    assert "dtmc" in good.read_text() and (tmp_path / "p.pctl").exists()


def test_synthesise_failure_keeps_the_previous_model(
    tmp_path: Path, scg_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = tmp_path / "good.json"
    good.write_text(OLD)
    argv = ["synthesise", str(scg_file), "-p", PROP, "--current", "f1", "-o", str(good)]
    assert run_app(argv) == 2
    capsys.readouterr()
    assert good.read_text() == OLD
    assert _listing(tmp_path) == ["good.json", "scg.json"]


@pytest.fixture
def quick_scenario(tmp_path: Path) -> Path:
    text = (EXAMPLES / "scenario.yaml").read_text(encoding="utf-8")
    text = text.replace("horizon_s: 600", "horizon_s: 20")
    text = text.replace("odd: odd.yaml", f"odd: {EXAMPLES / 'odd.yaml'}")
    path = tmp_path / "quick.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def test_simulate_png_on_a_folder_keeps_the_traces(
    tmp_path: Path, quick_scenario: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    good = tmp_path / "good.parquet"
    good.write_text(OLD)
    (tmp_path / "DIR").mkdir()
    argv = ["simulate", str(quick_scenario), "--episodes", "2", "-o", str(good)]
    assert run_app([*argv, "--png", str(tmp_path / "DIR")]) == 2
    assert "DIR: is a folder" in _one_line(capsys.readouterr().err)
    assert good.read_text() == OLD


def test_simulate_picture_failing_late_keeps_the_traces(
    tmp_path: Path,
    quick_scenario: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import save_odd.maritime.pictures as pictures

    def full_disk(*_: object, **__: object) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(pictures, "plot_trajectories", full_disk)
    good = tmp_path / "good.parquet"
    good.write_text(OLD)
    png = tmp_path / "ep.png"
    argv = ["simulate", str(quick_scenario), "--episodes", "2", "-o", str(good), "--png", str(png)]
    assert run_app(argv) == 2
    line = _one_line(capsys.readouterr().err)
    assert line == f"error: {good}, {png}: cannot write (No space left on device)"
    assert good.read_text() == OLD
    assert _listing(tmp_path) == ["good.parquet", "quick.yaml"]


def _fake_ais(monkeypatch: pytest.MonkeyPatch, fail_second: bool) -> None:
    import save_odd.cli.ais as cli_ais
    import save_odd.maritime.ais.pipeline as pipeline

    frame = pd.DataFrame({"episode": [0], "step": [0]})
    monkeypatch.setattr(pipeline, "read_many", lambda *a, **k: SimpleNamespace(frame=frame))
    monkeypatch.setattr(
        pipeline, "ais_to_traces", lambda *a, **k: SimpleNamespace(traces=frame, steps=frame)
    )
    real = cli_ais.write_table
    calls: list[Path] = []

    def write(table: pd.DataFrame, path: Path) -> None:
        calls.append(path)
        if fail_second and len(calls) == 2:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real(table, path)

    monkeypatch.setattr(cli_ais, "write_table", write)


@pytest.mark.parametrize("steps_name", ["s.json", "steps.parquet"])
def test_ais_second_output_failing_keeps_the_first(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    steps_name: str,
) -> None:
    _fake_ais(monkeypatch, fail_second=True)
    good = tmp_path / "good.parquet"
    good.write_text(OLD)
    odd = EXAMPLES / "odd.yaml"
    steps = tmp_path / steps_name
    argv = ["ais", "in.csv", "--odd", str(odd), "-o", str(good), "--steps-out", str(steps)]
    assert run_app(argv) == 2
    line = _one_line(capsys.readouterr().err)
    if steps_name == "s.json":
        assert line == f"error: --steps-out {steps}: output must end in .parquet, .csv or .csv.gz"
    else:
        assert line == f"error: {steps}: cannot write (No space left on device)"
    assert good.read_text() == OLD
    assert _listing(tmp_path) == ["good.parquet"]


def test_experiment_out_is_written_whole(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from save_odd.cli.common import save_experiment

    save_experiment(tmp_path / "run", "rq", {"a": 1}, b"png")
    assert _listing(tmp_path) == ["run", "run/rq.json", "run/rq.png"]


def test_design_failing_late_keeps_the_old_folder(
    tmp_path: Path,
    quick_scenario: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    import save_odd.domain.study as designs

    def half_done(*_: object, out_dir: Path, **__: object) -> None:
        (out_dir / "report.json").write_text("half")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(designs, "run_designs", half_done)
    folder = tmp_path / "designs"
    folder.mkdir()
    (folder / "report.json").write_text(OLD)
    assert run_app(["design", str(quick_scenario), "-o", str(folder)]) == 2
    assert _one_line(capsys.readouterr().err).endswith("cannot write (No space left on device)")
    assert (folder / "report.json").read_text() == OLD
    assert _listing(tmp_path) == ["designs", "designs/report.json", "quick.yaml"]
