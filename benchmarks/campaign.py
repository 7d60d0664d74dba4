"""Campaign executor: 2 local workers vs 1 on the same replicates, and Dask clusters of processes.

Usage: python benchmarks/campaign.py [--replicates 8 --ships 4 --steps 300] [--rq2 50x20]
       [--out benchmarks/results/campaign.json]

0. The machine's own ceiling: one CPU-bound pure-Python task (about 1 s) run 4 times in one
   process, then in a forked pool of 2 (what two workers can gain at most on these cores now).
1. The same campaign with workers=1 and workers=2 (the process pool of `--workers 2`), timed
   side by side in this run (the ratio is the speed-up; the load average before and after says
   how busy the shared machine was).
2. The same on a `distributed.LocalCluster` of 2 workers started inside the timing (the
   executor's former default), and on a Dask scheduler and two workers started as separate
   processes (`dask scheduler`, `dask worker`) and sent the campaign with --scheduler: their
   summaries must equal workers=1.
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

from save_odd.domain.deploy import auto_designs
from save_odd.experiments.campaign import CampaignSpec
from save_odd.experiments.executor import Executor
from save_odd.experiments.rq2 import run_rq2
from save_odd.maritime.domain import MARITIME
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


def _spin(_: int) -> int:
    total = 0
    for i in range(20_000_000):
        total += i * i % 7
    return total


def ceiling() -> dict[str, float]:
    """The same CPU-bound task 4 times in one process, then in a pool of 2 processes."""
    import multiprocessing

    t0 = time.perf_counter()
    for i in range(4):
        _spin(i)
    one = time.perf_counter() - t0
    t0 = time.perf_counter()
    with multiprocessing.get_context("fork").Pool(2) as pool:  # no threads yet: fork is safe
        pool.map(_spin, range(4))
    two = time.perf_counter() - t0
    return {
        "one_process_s": round(one, 2),
        "two_processes_s": round(two, 2),
        "ratio": round(one / two, 3),
    }


def comparable(summary: dict[str, object]) -> str:
    return json.dumps(summary, sort_keys=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--replicates", type=int, default=8)
    ap.add_argument("--ships", type=int, default=4)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--rq2", default="", help="RxS: also time an RQ2 of R replicates x S ships")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    result: dict[str, object] = {
        "replicates": args.replicates,
        "ships": args.ships,
        "steps": args.steps,
        "cores": os.cpu_count(),
        "load_before": os.getloadavg(),
        "ceiling_2_vs_1": ceiling(),
    }
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        sc = read_scenario(SCENARIO)
        auto_designs(MARITIME, sc, tmp / "designs", properties=sc.properties)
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
        from distributed import Client, LocalCluster

        t0 = time.perf_counter()
        with (
            LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0") as cluster,
            Client(cluster),
        ):
            summaries["local"] = comparable(
                run_rq2(
                    spec,
                    tmp / "local",
                    args.replicates,
                    executor=Executor(scheduler=cluster.scheduler_address),
                )
            )
        seconds["LocalCluster of 2, started in the timing"] = time.perf_counter() - t0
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
            "same_numbers_local_cluster_vs_1": summaries["workers=1"] == summaries["local"],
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
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
