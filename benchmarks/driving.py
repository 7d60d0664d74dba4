"""Benchmark: driving simulation speed (policy steps/s, episodes/s), with 1 and 2 worker processes.

For the example scenario's choice (15 vehicles, 5 Hz simulation, 1 Hz policy) and for
highway-v0's defaults the issue measured (30 vehicles, 15 Hz), each run simulates
``tasks`` independent batches of ``episodes`` episodes x ``steps`` policy steps, in this process
or on local worker processes (save_odd.experiments.executor). Prints a table and writes JSON
(default: benchmarks/results/driving.json).

    python benchmarks/driving.py            # both configurations, 1 and 2 workers
    python benchmarks/driving.py --quick    # fewer, shorter tasks
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from save_odd.driving.controller import DrivingDesign
from save_odd.driving.scenario import DrivingScenario, read_scenario
from save_odd.driving.simulator import DrivingSim
from save_odd.experiments.executor import Executor, distributed_available

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "driving" / "scenario.yaml"

CONFIGS: dict[str, dict[str, int]] = {
    "example (15 vehicles, 5 Hz)": {"vehicles_count": 15, "simulation_frequency": 5},
    "highway-v0 (30 vehicles, 15 Hz)": {"vehicles_count": 30, "simulation_frequency": 15},
}


def task(job: tuple[DrivingScenario, int, int, int]) -> float:
    """Simulate one batch; returns its CPU seconds (for the per-core rate)."""
    scenario, episodes, steps, seed = job
    cpu = time.process_time()
    sim = DrivingSim(scenario, DrivingDesign(), episodes, seed)
    for _ in range(steps):
        sim.step()
    sim.close()
    return time.process_time() - cpu


def noop(x: int) -> int:
    return x


def measure(
    scenario: DrivingScenario, workers: int, tasks: int, episodes: int, steps: int
) -> dict[str, float]:
    jobs = [(scenario, episodes, steps, seed) for seed in range(tasks)]
    start = time.perf_counter()
    Executor(workers=workers).map(noop, list(range(workers)))
    startup = time.perf_counter() - start  # starting (and stopping) the worker processes
    start = time.perf_counter()
    cpu = Executor(workers=workers).map(task, jobs)
    wall = time.perf_counter() - start
    policy_steps = tasks * episodes * steps
    return {
        "workers": workers,
        "vehicles": scenario.vehicles_count,
        "simulation_hz": scenario.simulation_frequency,
        "policy_hz": 1 / scenario.time_step_s,
        "episodes": tasks * episodes,
        "steps_per_episode": steps,
        "seconds": wall,
        "worker_startup_s": startup,
        "policy_steps_per_s_after_startup": policy_steps / max(wall - startup, 1e-9),
        "policy_steps_per_s": policy_steps / wall,
        "episodes_per_s": tasks * episodes / wall,
        "policy_steps_per_cpu_s": policy_steps / sum(cpu),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--tasks", type=int, default=4)
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--quick", action="store_true", help="2 tasks x 1 episode x 10 steps")
    parser.add_argument(
        "-o", "--output", type=Path, default=ROOT / "benchmarks/results/driving.json"
    )
    args = parser.parse_args()
    if args.quick:
        args.tasks, args.episodes, args.steps = 2, 1, 10
    workers = [w for w in args.workers if w == 1 or distributed_available()]
    base = read_scenario(SCENARIO)
    rows = []
    for name, update in CONFIGS.items():
        scenario = base.model_copy(update=update)
        for w in workers:
            rows.append(
                {"config": name, **measure(scenario, w, args.tasks, args.episodes, args.steps)}
            )
    console = Console(width=120)
    table = Table(title=f"driving simulator ({os.cpu_count()} CPUs, {platform.machine()})")
    cols = ("configuration", "workers", "episodes x steps", "s", "startup s", "steps/s")
    for col in (*cols, "after startup", "episodes/s", "steps/CPU-s"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(
            str(r["config"]),
            str(r["workers"]),
            f"{r['episodes']} x {r['steps_per_episode']}",
            f"{r['seconds']:.1f}",
            f"{r['worker_startup_s']:.1f}",
            f"{r['policy_steps_per_s']:.1f}",
            f"{r['policy_steps_per_s_after_startup']:.1f}",
            f"{r['episodes_per_s']:.2f}",
            f"{r['policy_steps_per_cpu_s']:.1f}",
        )
    console.print(table)
    out = {
        "benchmark": "driving",
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
        "note": "episodes/s counts episodes of steps_per_episode policy steps (the example: 40); "
        "seconds include starting the worker processes (worker_startup_s, measured apart); the "
        "machine's cores were shared with other jobs",
        "runs": rows,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    console.print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
