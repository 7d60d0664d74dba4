from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from save_odd import ODD, AugmentedSCG
from save_odd.experiments import run_rq1
from save_odd.report import build_report
from save_odd.scg.synthetic import random_scg

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def make_run(tmp_path: Path, maritime_odd_path: Path) -> Path:
    run = tmp_path / "run"
    run.mkdir()
    (run / "rq1.json").write_text(json.dumps(run_rq1(variants=4, seed=1).to_dict()))
    odd = ODD.from_yaml(maritime_odd_path)
    base = random_scg(0, 17, failure_weight=0.5)
    scg = AugmentedSCG.from_matrix(
        base.matrix,
        states=base.states,
        failures=base.failures,
        odd=odd,
        names=[s.name for s in odd.situations],
    )
    scg.with_sinks(["s4"]).save(run / "scg.json")
    return run


def test_report_embeds_everything(tmp_path: Path, maritime_odd_path: Path) -> None:
    path = build_report(make_run(tmp_path, maritime_odd_path))
    text = path.read_text()
    assert text.count("<img") == 3  # rq1 figure, heatmap, graph
    assert "src='http" not in text and 'src="http' not in text  # self-contained
    assert "RQ1" in text and "criticality over the ODD" in text


@pytest.mark.skipif(
    CHROMIUM is None,
    reason="Debian's chromium is not installed (make test installs it; apt-get install chromium)",
)
def test_report_figures_load_in_headless_chromium(tmp_path: Path, maritime_odd_path: Path) -> None:
    path = build_report(make_run(tmp_path, maritime_odd_path))
    probe = path.with_name("probe.html")
    probe.write_text(
        path.read_text().replace(
            "</body>",
            (
                "<script>window.addEventListener('load',()=>{const i=[...document.images];"
                "document.title='loaded '+i.filter(x=>x.complete&&x.naturalWidth>0).length+' of '"
                "+i.length;});</script></body>"
            ),
        )
    )
    out = subprocess.run(
        [
            str(CHROMIUM),
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--virtual-time-budget=10000",
            "--dump-dom",
            probe.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    match = re.search(r"<title>loaded (\d+) of (\d+)</title>", out.stdout)
    assert match, out.stderr[-2000:]
    assert match.group(1) == match.group(2) == "3"


def test_report_explains_and_shows_uncertainty(tmp_path: Path) -> None:
    import numpy as np

    counts = np.zeros((4, 4))
    counts[0] = [20, 5, 4, 1]
    counts[1] = [3, 30, 0, 2]
    scg = AugmentedSCG.from_counts(
        counts, situations=["s1", "s2"], failures=["f1", "f2"], estimator="mle"
    )
    run = tmp_path / "run"
    run.mkdir()
    scg.save(run / "learned.json")
    path = build_report(run, properties=['P<0.5 [ F<50 "f1" ]'])  # s1: 0.568
    text = path.read_text()
    assert "most probable failure paths" in text and "s1 &gt; f1" in text
    assert "guarantees under uncertainty" in text
