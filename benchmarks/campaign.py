"""Campaign executor: 2 local workers vs 1 on the same replicates, and a Dask cluster of processes.

Usage: python benchmarks/campaign.py [--replicates 8 --ships 4 --steps 300] [--rq2 50x20]

1. The same campaign with workers=1 and workers=2, timed side by side in this run (the ratio
   is the speed-up; the load average before and after says how busy the shared machine was).
2. A Dask scheduler and two workers started as separate processes (`dask scheduler`,
   `dask worker`), the campaign sent to it with --scheduler: its summary must equal workers=1.
3. With --rq2 RxS: an RQ2 campaign of R replicates x S ships per arm, timed (workers=2).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from save_odd.experiments.campaign import CampaignSpec
from save_odd.experiments.executor import Executor
from save_odd.experiments.rq2 import run_rq2
from save_odd.maritime.deploy import auto_designs
from save_odd.maritime.scenario import read_scenario

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "campaign.json"
SCENARIO = ROOT / "examples" / "maritime" / "deployment.yaml"
TARGET_RATIO = 1.7


def dask_cluster(tmp: Path, workers: int = 2) -> tuple[str, list[subprocess.Popen[bytes]]]:
    """Start `dask scheduler` and `dask worker` processes; return the address and processes."""
    dask = shutil.which("dask") or str(Path(sys.executable).with_name("dask"))
    sched_file = tmp / "scheduler.json"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    log = (tmp / "dask.log").open("wb")
    procs = [
        subprocess.Popen(
            [
                dask,
                "scheduler",
                "--scheduler-file",
                str(sched_file),
                "--port",
                "0",
                "--no-dashboard",
            ],
            env=env,
            stdout=log,
            stderr=log,
        )
    ]
    deadline = time.monotonic() + 60
    while not sched_file.is_file() and time.monotonic() < deadline:
        time.sleep(0.2)
    address = json.loads(sched_file.read_text())["address"]
    for _ in range(workers):
        procs.append(
            subprocess.Popen(
                [dask, "worker", address, "--nthreads", "1", "--no-dashboard"],
                env=env,
                stdout=log,
                stderr=log,
            )
        )
    from distributed import Client

    with Client(address, timeout="30s") as client:
        client.wait_for_workers(workers, timeout=60)
    return address, procs


def stop(procs: list[subprocess.Popen[bytes]]) -> None:
    for p in reversed(procs):
        p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()


def comparable(summary: dict[str, object]) -> str:
    return json.dumps(summary, sort_keys=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--replicates", type=int, default=8)
    ap.add_argument("--ships", type=int, default=4)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--rq2", default="", help="RxS: also time an RQ2 of R replicates x S ships")
    args = ap.parse_args()
    result: dict[str, object] = {
        "replicates": args.replicates,
        "ships": args.ships,
        "steps": args.steps,
        "cores": os.cpu_count(),
        "load_before": os.getloadavg(),
    }
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        sc = read_scenario(SCENARIO)
        auto_designs(sc, tmp / "designs", properties=sc.properties)
        spec = CampaignSpec(
            scenario=str(SCENARIO),
            designs=str(tmp / "designs"),
            ships=args.ships,
            steps=args.steps,
        )
        seconds: dict[str, float] = {}
        summaries: dict[str, str] = {}
        for name, ex in (("workers=1", Executor(1)), ("workers=2", Executor(2))):
            t0 = time.perf_counter()
            summaries[name] = comparable(run_rq2(spec, tmp / name, args.replicates, executor=ex))
            seconds[name] = time.perf_counter() - t0
            print(f"{name}: {seconds[name]:.1f} s", flush=True)
        address, procs = dask_cluster(tmp)
        try:
            t0 = time.perf_counter()
            summaries["dask"] = comparable(
                run_rq2(spec, tmp / "dask", args.replicates, executor=Executor(scheduler=address))
            )
            seconds["dask scheduler + 2 workers"] = time.perf_counter() - t0
        finally:
            stop(procs)
        ratio = seconds["workers=1"] / seconds["workers=2"]
        result |= {
            "seconds": {k: round(v, 2) for k, v in seconds.items()},
            "speedup_2_vs_1": round(ratio, 3),
            "target": TARGET_RATIO,
            "met": ratio >= TARGET_RATIO,
            "same_numbers_workers_1_2": summaries["workers=1"] == summaries["workers=2"],
            "same_numbers_dask_vs_1": summaries["workers=1"] == summaries["dask"],
        }
        if args.rq2:
            r, s = (int(x) for x in args.rq2.lower().split("x"))
            big = CampaignSpec(scenario=str(SCENARIO), designs=str(tmp / "designs"), ships=s)
            t0 = time.perf_counter()
            summary = run_rq2(big, tmp / "rq2", r, executor=Executor(2))
            result["rq2"] = {
                "replicates": r,
                "ships": s,
                "episodes_per_arm": r * s,
                "seconds": round(time.perf_counter() - t0, 1),
                "workers": 2,
                "arms": {
                    k: {x: v[x] for x in ("failures", "rate", "ci95")}
                    for k, v in summary["arms"].items()
                },
                "difference": summary["difference"],
                "p_value": summary["p_value"],
            }
    result["load_after"] = os.getloadavg()
    print(json.dumps(result, indent=2))
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
