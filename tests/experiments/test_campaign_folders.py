"""Issue 27, item 7: a campaign folder is locked, its replicates are bound to their campaign
and every replicate file is validated before it is counted (a damaged one is run again)."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from save_odd.cli.app import run_app
from save_odd.errors import ExperimentError
from save_odd.experiments import campaign
from save_odd.experiments.campaign import (
    CAMPAIGN_FILE,
    CampaignSpec,
    ReplicateTask,
    campaign_id,
    folder_lock,
    load_replicates,
    replicate_problem,
    replicate_seed,
    run_campaigns,
)

ROOT = Path(__file__).resolve().parents[2]
SPEC = CampaignSpec(scenario="s.yaml", designs="d", ships=3, steps=120, seed=7)


def replicate(spec: CampaignSpec, index: int, f1: int = 1, f2: int = 0) -> dict[str, Any]:
    """What :func:`run_replicate` returns, made up (the numbers do not matter here)."""
    arm = {"f1": f1, "f2": f2, "violations": 0, "adaptations": 0, "failures": f1 + f2}
    return {
        "campaign": campaign_id(spec),
        "index": index,
        "seed": replicate_seed(spec.seed, index),
        "ships": spec.ships,
        "steps": spec.steps,
        "ship_hours": 0.1,
        "perturbations": [],
        "arms": {name: dict(arm) for name in spec.arm_names()},
        "wall_s": 0.01,
    }


@pytest.fixture
def fake(monkeypatch: pytest.MonkeyPatch) -> list[ReplicateTask]:
    """Replace the simulation by :func:`replicate`; the list records what was run."""
    calls: list[ReplicateTask] = []

    def run(task: ReplicateTask) -> dict[str, Any]:
        calls.append(task)
        return replicate(task.spec, task.index)

    monkeypatch.setattr(campaign, "run_replicate", run)
    return calls


def write(out: Path, index: int, content: Any) -> Path:
    path = out / "replicates" / f"r{index:05d}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(content if isinstance(content, str) else json.dumps(content))
    return path


def test_a_valid_replicate_is_loaded(tmp_path: Path) -> None:
    write(tmp_path, 0, replicate(SPEC, 0))
    assert replicate_problem(replicate(SPEC, 0), SPEC, 0) is None
    assert list(load_replicates(SPEC, tmp_path, 1)) == [0]
    recorded = _with(arms__save__in_force={"d0": {"steps": 120, "failures": 1}})
    assert replicate_problem(recorded, SPEC, 0) is None


def _with(**change: Any) -> dict[str, Any]:
    data = replicate(SPEC, 0)
    for key, value in change.items():
        node = data
        *head, last = key.split("__")
        for k in head:
            node = node[k]
        node[last] = value
    return data


DAMAGED: list[tuple[str, Any, str]] = [
    ("f1 -7", _with(arms__baseline__f1=-7), r"arms\.baseline\.f1 is -7, not a count"),
    ("f1 text", _with(arms__save__f1="3"), r"arms\.save\.f1 is '3'"),
    ("f1 true", _with(arms__save__f1=True), r"arms\.save\.f1 is True"),
    ("f2 float", _with(arms__save__f2=0.5), r"arms\.save\.f2 is 0\.5"),
    ("sum", _with(arms__save__failures=9), r"failures is 9, not the sum 1"),
    ("adaptations -1", _with(arms__save__adaptations=-1), r"adaptations is -1"),
    ("no save arm", {**replicate(SPEC, 0), "arms": {"baseline": {}}}, r"arms are \['baseline'\]"),
    ("arms null", _with(arms=None), r"arms are None"),
    ("other campaign", _with(campaign="0" * 16), r"campaign is '0000000000000000', not"),
    ("no campaign", {k: v for k, v in replicate(SPEC, 0).items() if k != "campaign"}, r"campaign"),
    ("other index", _with(index=3), r"index is 3, not 0"),
    ("index true", _with(index=True), r"index is True"),
    ("other seed", _with(seed=1), r"seed is 1"),
    ("other ships", _with(ships=4), r"ships is 4, not 3"),
    ("other steps", _with(steps=60), r"steps is 60, not 120"),
    ("nan hours", _with(ship_hours=float("nan")), r"ship_hours is nan"),
    ("negative hours", _with(ship_hours=-1.0), r"ship_hours is -1\.0"),
    ("hours text", _with(ship_hours="1"), r"ship_hours is '1', not a number"),
    ("perturbations", _with(perturbations=[1]), r"perturbations is not a list of text"),
    ("a list", [1, 2, 3], r"expected an object, got list"),
    ("in_force list", _with(arms__save__in_force=[1]), r"arms\.save\.in_force is not an object"),
    (
        "in_force row",
        _with(arms__save__in_force={"d0": {"steps": 3}}),
        r"arms\.save\.in_force\.d0 is not \{steps, failures\}",
    ),
    (
        "in_force steps",
        _with(arms__save__in_force={"d0": {"steps": -1, "failures": 0}}),
        r"arms\.save\.in_force\.d0\.steps is -1, not a count",
    ),
]


@pytest.mark.parametrize(("data", "why"), [d[1:] for d in DAMAGED], ids=[d[0] for d in DAMAGED])
def test_a_damaged_replicate_is_not_counted(tmp_path: Path, data: Any, why: str) -> None:
    problem = replicate_problem(data, SPEC, 0)
    assert problem is not None and __import__("re").search(why, problem), problem
    write(tmp_path, 0, json.loads(json.dumps(data)))
    assert load_replicates(SPEC, tmp_path, 1) == {}


@pytest.mark.parametrize(
    "make",
    ["deep", "binary", "not json", "device", "fifo", "directory", "huge"],
)
def test_an_unreadable_replicate_file_is_not_counted(tmp_path: Path, make: str) -> None:
    path = tmp_path / "replicates" / "r00000.json"
    path.parent.mkdir(parents=True)
    if make == "deep":
        path.write_text("[" * 100_000 + "]" * 100_000)
    elif make == "binary":
        path.write_bytes(b"\x00\xff\xfe")
    elif make == "not json":
        path.write_text("{not json")
    elif make == "device":
        path.symlink_to("/dev/zero")
    elif make == "fifo":
        os.mkfifo(path)
    elif make == "directory":
        path.mkdir()
    else:
        with path.open("wb") as fh:
            fh.truncate(1 << 30)
    assert load_replicates(SPEC, tmp_path, 1) == {}


def test_a_damaged_replicate_is_run_again_and_replaced(
    tmp_path: Path, fake: list[ReplicateTask]
) -> None:
    run_campaigns([(SPEC, tmp_path)], 2)
    assert [t.index for t in fake] == [0, 1]
    write(tmp_path, 1, _with(index=1, arms__baseline__f1=-7))
    (tmp_path / "replicates" / "r00000.json").unlink()
    (tmp_path / "replicates" / "r00000.json").symlink_to("/dev/zero")
    fake.clear()
    (reps,) = run_campaigns([(SPEC, tmp_path)], 2)
    assert sorted(t.index for t in fake) == [0, 1]
    assert [r["index"] for r in reps] == [0, 1]
    assert list(load_replicates(SPEC, tmp_path, 2)) == [0, 1]
    assert not (tmp_path / "replicates" / "r00000.json").is_symlink()


def test_removing_campaign_json_does_not_reuse_another_campaigns_replicates(
    tmp_path: Path, fake: list[ReplicateTask]
) -> None:
    run_campaigns([(SPEC, tmp_path)], 2)
    (tmp_path / CAMPAIGN_FILE).unlink()
    other = dataclasses.replace(SPEC, steps=60, seed=8)
    fake.clear()
    (reps,) = run_campaigns([(other, tmp_path)], 2)
    assert sorted(t.index for t in fake) == [0, 1]  # none of the old ones reused
    assert {r["campaign"] for r in reps} == {campaign_id(other)}
    assert all(r["steps"] == 60 for r in reps)
    stored = json.loads((tmp_path / CAMPAIGN_FILE).read_text())
    assert stored["steps"] == 60 and stored["seed"] == 8


def test_the_id_ignores_labels_only() -> None:
    labelled = dataclasses.replace(SPEC, extra={"strength": 2.0})
    assert campaign_id(labelled) == campaign_id(SPEC)
    for change in ({"ships": 4}, {"steps": None}, {"perturbations": ("crowd:2@0",)}):
        assert campaign_id(dataclasses.replace(SPEC, **change)) != campaign_id(SPEC)  # type: ignore[arg-type]


def _hold_lock(out: Path) -> subprocess.Popen[str]:
    script = (
        "import sys, time; from pathlib import Path;"
        "from save_odd.experiments.campaign import folder_lock\n"
        "with folder_lock(Path(sys.argv[1])):\n"
        "    print('held', flush=True); time.sleep(120)"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", script, str(out)],
        env={**os.environ, "PYTHONPATH": str(ROOT / "src")},
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_campaign_on_one_folder_refuses(tmp_path: Path, fake: list[ReplicateTask]) -> None:
    holder = _hold_lock(tmp_path)
    try:
        with pytest.raises(ExperimentError, match=rf"another campaign \(process {holder.pid}\)"):
            run_campaigns([(SPEC, tmp_path)], 1)
        assert fake == []
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait(timeout=30)
    run_campaigns([(SPEC, tmp_path)], 1)  # the lock went with its process
    assert [t.index for t in fake] == [0]


def test_the_lock_is_reentrant_in_one_process(tmp_path: Path, fake: list[ReplicateTask]) -> None:
    with folder_lock(tmp_path):
        run_campaigns([(SPEC, tmp_path)], 1)
    assert len(fake) == 1


def test_the_cli_refuses_a_second_campaign_in_one_line(
    tmp_path: Path, designs_folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    holder = _hold_lock(out)
    try:
        code = run_app(
            [
                "experiment",
                "rq2",
                "--deployment",
                str(ROOT / "examples" / "maritime" / "deployment.yaml"),
                "--designs",
                str(designs_folder),
                "--replicates",
                "1",
                "--out",
                str(out),
            ]
        )
        err = capsys.readouterr().err
    finally:
        os.kill(holder.pid, signal.SIGKILL)
        holder.wait(timeout=30)
    assert code == 2 and err.count("\n") == 1, err
    assert f"error: {out}: another campaign (process {holder.pid})" in err
