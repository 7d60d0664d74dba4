"""The main job on the driving domain: designs, deployment and the report, unchanged."""

from __future__ import annotations

from pathlib import Path

import pytest

from save_odd.cli.app import run_app

pytest.importorskip("highway_env", reason="the driving extra is not installed")


def test_quick_demo_on_driving_writes_the_report(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo"
    assert run_app(["demo", "--domain", "driving", "--quick", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "(4 vehicles): baseline f1" in printed  # the domain's own noun
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "Pre-deployment analysis" in html and "f1" in html
    assert (out / "designs" / "report.json").is_file()
