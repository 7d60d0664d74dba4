from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from save_odd.errors import ExperimentError
from save_odd.experiments.campaign import (
    CAMPAIGN_FILE,
    CampaignSpec,
    campaign_id,
    load_replicates,
    replicate_seed,
    run_campaigns,
)
from save_odd.experiments.executor import Executor
from save_odd.experiments.rq2 import run_rq2

ROOT = Path(__file__).resolve().parents[2]
REPLICATES = 3


@pytest.fixture(scope="module")
def reference(
    tiny_spec: CampaignSpec, tmp_path_factory: pytest.TempPathFactory
) -> dict[str, object]:
    """The campaign run in process, uninterrupted."""
    return run_rq2(tiny_spec, tmp_path_factory.mktemp("ref"), REPLICATES)


def test_replicate_seeds_are_spawned_streams() -> None:
    seeds = [replicate_seed(0, r) for r in range(50)]
    assert len(set(seeds)) == 50
    assert replicate_seed(1, 0) not in seeds
    assert all(0 <= s < 2**32 for s in seeds)


def test_spec_round_trip_and_bad_fields(tiny_spec: CampaignSpec) -> None:
    assert CampaignSpec.from_dict(json.loads(json.dumps(tiny_spec.to_dict()))) == tiny_spec
    with pytest.raises(ExperimentError, match="unknown field 'colour'"):
        CampaignSpec.from_dict({**tiny_spec.to_dict(), "colour": 1})
    with pytest.raises(ExperimentError, match="ships per replicate must be >= 1"):
        dataclasses.replace(tiny_spec, ships=0)
    wrong_rank = "rank must be one of escape, risk, efficient, got 'least'"
    with pytest.raises(ExperimentError, match=wrong_rank):
        dataclasses.replace(tiny_spec, rank="least")
    old = {k: v for k, v in tiny_spec.to_dict().items() if k != "rank"}  # before --rank
    assert CampaignSpec.from_dict(old).rank is None
    for bad in (0, 10_001, 12.5, True, "512"):
        with pytest.raises(ExperimentError, match="twin episodes must be a whole number from 1"):
            CampaignSpec.from_dict({**tiny_spec.to_dict(), "twin_episodes": bad})


def test_a_campaign_from_before_twin_episodes_keeps_its_id(tiny_spec: CampaignSpec) -> None:
    # Replicates written before the field existed carry the id of a spec without it.
    before = {k: v for k, v in tiny_spec.to_dict().items() if k not in ("extra", "twin_episodes")}
    text = json.dumps(before, sort_keys=True, separators=(",", ":"))
    assert campaign_id(tiny_spec) == hashlib.sha256(text.encode()).hexdigest()[:16]
    assert CampaignSpec.from_dict(before).twin_episodes is None
    more = dataclasses.replace(tiny_spec, twin_episodes=512)
    assert campaign_id(more) != campaign_id(tiny_spec)
    assert CampaignSpec.from_dict(json.loads(json.dumps(more.to_dict()))) == more


def test_reference_has_failures(reference: dict[str, object]) -> None:
    """The tiny campaign is not all zeros, so the equality tests below compare something."""
    arms = reference["arms"]
    assert isinstance(arms, dict)
    assert arms["baseline"]["failures"] + arms["save"]["failures"] > 0
    assert arms["baseline"]["episodes"] == REPLICATES * 3


def test_two_workers_give_the_same_numbers(
    tiny_spec: CampaignSpec, reference: dict[str, object], tmp_path: Path
) -> None:
    assert run_rq2(tiny_spec, tmp_path, REPLICATES, executor=Executor(workers=2)) == reference


def test_a_running_cluster_gives_the_same_numbers(
    tiny_spec: CampaignSpec, reference: dict[str, object], tmp_path: Path
) -> None:
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0") as cluster:
        ex = Executor(scheduler=cluster.scheduler_address)
        assert run_rq2(tiny_spec, tmp_path, REPLICATES, executor=ex) == reference


@contextlib.contextmanager
def _dask_processes(tmp: Path) -> Iterator[str]:
    """A `dask scheduler` and two `dask worker` processes (its address), stopped after, always."""
    dask = str(Path(sys.executable).with_name("dask"))
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    sched = tmp / "scheduler.json"
    log = (tmp / "dask.log").open("wb")
    cmd = [dask, "scheduler", "--scheduler-file", str(sched), "--port", "0", "--no-dashboard"]
    procs = [subprocess.Popen(cmd, env=env, stdout=log, stderr=log)]
    try:
        deadline = time.monotonic() + 60
        address = None
        while address is None and time.monotonic() < deadline:  # the file appears before its text
            try:
                address = json.loads(sched.read_text())["address"]
            except (OSError, ValueError, KeyError):
                time.sleep(0.1)
        assert address is not None, "the dask scheduler wrote no address within 60 s"
        for _ in range(2):
            cmd = [dask, "worker", address, "--nthreads", "1", "--no-dashboard"]
            procs.append(subprocess.Popen(cmd, env=env, stdout=log, stderr=log))
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=90)
        yield address
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


def test_dask_scheduler_and_workers_as_processes_give_the_same_numbers(
    tiny_spec: CampaignSpec, reference: dict[str, object], tmp_path: Path
) -> None:
    """`dask scheduler` and two `dask worker` processes, as on a cluster (runs in CI)."""
    with _dask_processes(tmp_path) as address:
        got = run_rq2(tiny_spec, tmp_path / "run", REPLICATES, executor=Executor(scheduler=address))
    assert got == reference


def test_killed_campaign_resumes_to_the_same_numbers(
    tiny_spec: CampaignSpec, reference: dict[str, object], tmp_path: Path
) -> None:
    out = tmp_path / "run"
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(tiny_spec.to_dict()))
    script = (
        "import json, sys; from pathlib import Path;"
        "from save_odd.experiments.campaign import CampaignSpec, run_campaigns;"
        "spec = CampaignSpec.from_dict(json.loads(Path(sys.argv[1]).read_text()));"
        f"run_campaigns([(spec, Path(sys.argv[2]))], {REPLICATES})"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    proc = subprocess.Popen([sys.executable, "-c", script, str(spec_file), str(out)], env=env)
    first = out / "replicates" / "r00000.json"
    deadline = time.monotonic() + 300
    while not first.is_file() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    finished = load_replicates(tiny_spec, out, REPLICATES)
    assert 0 in finished and len(finished) < REPLICATES  # killed midway
    stamps = {r: (out / "replicates" / f"r{r:05d}.json").stat().st_mtime_ns for r in finished}
    ticks: list[tuple[int, int]] = []
    got = run_rq2(tiny_spec, out, REPLICATES, progress=lambda d, t: ticks.append((d, t)))
    assert got == reference
    assert ticks[0] == (len(finished), REPLICATES)  # the finished ones are not run again
    for r, stamp in stamps.items():
        assert (out / "replicates" / f"r{r:05d}.json").stat().st_mtime_ns == stamp
    assert sorted(p.name for p in (out / "replicates").iterdir()) == [
        f"r{r:05d}.json" for r in range(REPLICATES)
    ]


def test_a_damaged_replicate_file_is_run_again(
    tiny_spec: CampaignSpec, reference: dict[str, object], tmp_path: Path
) -> None:
    (reps,) = run_campaigns([(tiny_spec, tmp_path)], 1)
    path = tmp_path / "replicates" / "r00000.json"
    path.write_text("{not json")
    assert load_replicates(tiny_spec, tmp_path, 1) == {}
    (again,) = run_campaigns([(tiny_spec, tmp_path)], 1)

    def timeless(rep: dict[str, object]) -> dict[str, object]:
        return {k: v for k, v in rep.items() if k != "wall_s"}

    assert [timeless(r) for r in again] == [timeless(r) for r in reps]
    assert json.loads(path.read_text()) == again[0]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"ships": 4}, "ships"),
        ({"seed": 8}, "seed"),
        ({"mitigations": ("starboard",)}, "mitigations"),
    ],
)
def test_a_folder_of_another_campaign_is_refused(
    tiny_spec: CampaignSpec, tmp_path: Path, change: dict[str, object], field: str
) -> None:
    (tmp_path / CAMPAIGN_FILE).write_text(json.dumps(tiny_spec.to_dict()))
    other = dataclasses.replace(tiny_spec, **change)  # type: ignore[arg-type]
    with pytest.raises(ExperimentError, match=f"holds another campaign \\({field} is"):
        run_campaigns([(other, tmp_path)], 1)


@pytest.mark.parametrize(("text", "message"), [("[1]", "not a campaign file"), ("{", "unreadable")])
def test_a_damaged_campaign_file(
    tiny_spec: CampaignSpec, tmp_path: Path, text: str, message: str
) -> None:
    (tmp_path / CAMPAIGN_FILE).write_text(text)
    with pytest.raises(ExperimentError, match=message):
        run_campaigns([(tiny_spec, tmp_path)], 1)


def test_replicates_must_be_positive(tiny_spec: CampaignSpec, tmp_path: Path) -> None:
    with pytest.raises(ExperimentError, match="replicates must be >= 1"):
        run_campaigns([(tiny_spec, tmp_path)], 0)
