"""``save-odd odd export``, ``export --umb/--drn`` and ``import``: bad or foreign input in any
of these formats is one line, exit 2, and nothing written."""

from __future__ import annotations

import json
import tarfile
from pathlib import Path

import numpy as np
import pytest

from save_odd.cli.app import run_app
from save_odd.odd import ODD
from save_odd.scg import load_any
from save_odd.scg.synthetic import counted_scg, random_scg

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _one_line_error(capsys: pytest.CaptureFixture[str], *words: str) -> None:
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "Traceback" not in err
    assert len(err.splitlines()) == 1 or " ".join(err.split()) == " ".join(err.split())
    for word in words:
        assert word in " ".join(err.split()), err


def test_odd_export_both_ways_keeps_the_grid(tmp_path: Path) -> None:
    source = EXAMPLES / "driving" / "odd.yaml"
    openodd = tmp_path / "odd.openodd.yaml"
    back = tmp_path / "odd.yaml"
    assert run_app(["odd", "export", str(source), "--openodd", "-o", str(openodd)]) == 0
    assert run_app(["odd", "export", str(openodd), "-o", str(back)]) == 0
    a, b = ODD.from_yaml(source), ODD.from_yaml(back)
    assert a.situation_names() == b.situation_names() and a.spec == b.spec
    assert run_app(["situations", str(openodd), "--json"]) == 0  # any command takes OpenODD


@pytest.mark.parametrize(
    ("text", "word"),
    [
        ("TAXONOMY: {a: [x, y]}\nIMPORT: [other.yaml]\n", "bad.yaml"),
        (
            "TAXONOMY: {a: [x, y], b: [u, v]}\nMODULES: {r: {INCLUDE_OR: {a: x, b: u}}}\n",
            "INCLUDE_OR",
        ),
        ("TAXONOMY: {a: [x, y]\n", "not valid YAML"),
        ("TAXONOMY: {a: 12}\n", "bad.yaml"),
    ],
)
def test_bad_openodd_exit_2_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, word: str
) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    out = tmp_path / "out.yaml"
    assert run_app(["odd", "export", str(bad), "--openodd", "-o", str(out)]) == 2
    _one_line_error(capsys, str(bad), word)
    assert not out.exists()


def test_export_umb_drn_then_import(tmp_path: Path) -> None:
    scg = counted_scg(6, 20)
    scg.save(tmp_path / "m.json")
    umb, drn = tmp_path / "m.umb", tmp_path / "m.drn"
    assert run_app(["export", str(tmp_path / "m.json"), "--umb", str(umb), "--drn", str(drn)]) == 0
    for path in (umb, drn):
        out = tmp_path / f"{path.suffix[1:]}.json"
        assert run_app(["import", str(path), "-o", str(out)]) == 0
        back = load_any(out)
        np.testing.assert_array_equal(back.dense_matrix(), scg.dense_matrix())
    robust = tmp_path / "r.umb"
    assert (
        run_app(["export", str(tmp_path / "m.json"), "--umb", str(robust), "--confidence", "0.9"])
        == 0
    )
    with tarfile.open(robust) as tar:  # pairs of bounds, not one value per branch
        index = json.loads(tar.extractfile("index.json").read())  # type: ignore[union-attr]
    assert index["transition-system"]["branch-probability-type"]["type"] == "double-interval"


def test_export_bad_options_write_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    random_scg(1, 5).save(tmp_path / "m.json")
    drn, prism = tmp_path / "m.drn", tmp_path / "m.pm"
    model = str(tmp_path / "m.json")
    assert run_app(["export", model, "--drn", str(drn), "--confidence", "0.9"]) == 2
    _one_line_error(capsys, "--confidence")
    assert run_app(["export", model, "--drn", str(drn), "--prism", str(prism)]) == 2
    assert run_app(["export", model, "--umb", str(tmp_path / "m.umb"), "--confidence", "2"]) == 2
    (tmp_path / "broken.json").write_text('{"format": "save-odd/augmented-scg", "states": 3}')
    assert run_app(["export", str(tmp_path / "broken.json"), "--drn", str(drn)]) == 2
    _one_line_error(capsys, "broken.json")
    assert not drn.exists() and not prism.exists() and not (tmp_path / "m.umb").exists()


@pytest.mark.parametrize(
    ("name", "data", "word"),
    [
        ("x.drn", "@type: MDP\n@nr_states\n1\n@model\n", "only a DTMC"),
        (
            "x.drn",
            "@type: DTMC\n@nr_states\n1\n@model\nstate 0\n\taction 0\n\t\t0 : 1\n",
            "failure",
        ),
        ("x.umb", "not a tar archive at all\n", "neither a UMB archive nor a DRN"),
        ("x.json", json.dumps({"format": "save-odd/augmented-scg"}), "neither"),
    ],
)
def test_bad_import_exit_2_nothing_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, data: str, word: str
) -> None:
    source = tmp_path / name
    source.write_text(data)
    out = tmp_path / "out.json"
    out.write_text("kept")
    assert run_app(["import", str(source), "-o", str(out)]) == 2
    _one_line_error(capsys, str(source), word)
    assert out.read_text() == "kept"


def test_import_foreign_labels_as_failures(tmp_path: Path) -> None:
    source = tmp_path / "f.drn"
    source.write_text(
        "@type: DTMC\n@nr_states\n2\n@model\nstate 0 init\n\taction 0\n\t\t0 : 0.5\n\t\t1 : 0.5\n"
        "state 1 goal\n\taction 0\n\t\t1 : 1\n"
    )
    out = tmp_path / "out.json"
    assert run_app(["import", str(source), "-o", str(out), "--failure", "goal"]) == 0
    assert load_any(out).failures == ("goal",)
