"""Benchmark: maritime simulator throughput, the design study's run time, peak memory.

Vessel-steps per second (ship slots x episodes x steps over wall time, the MASS included)
against the number of parallel episodes, the time of ``save-odd design --controllers N``
(simulation, learning and checking of every design), and peak Python-tracked memory.
Prints a table and writes JSON (default: benchmarks/results/simulate.json).

    python benchmarks/simulate.py                      # full: episodes 16..1024, 20 designs
    python benchmarks/simulate.py --quick              # smaller, for a smoke run
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import tempfile
import time
import tracemalloc
from pathlib import Path

from rich.console import Console
from rich.table import Table

from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.designs import run_designs
from save_odd.maritime.scenario import read_scenario
from save_odd.maritime.simulator import MaritimeSim

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "maritime" / "scenario.yaml"


def throughput(episodes: int, steps: int, repeats: int) -> dict[str, float]:
    sc = read_scenario(SCENARIO)
    design = ControllerDesign(1.0, 1.0, 1.0)
    rates, cpu_rates = [], []
    for r in range(repeats):
        sim = MaritimeSim(sc, design, episodes, seed=r)
        sim.run(5)  # warm-up
        start, cpu = time.perf_counter(), time.process_time()
        result = sim.run(steps)
        rates.append(result.vessel_steps / (time.perf_counter() - start))
        cpu_rates.append(result.vessel_steps / (time.process_time() - cpu))
    tracemalloc.start()
    MaritimeSim(sc, design, episodes, seed=0).run(min(steps, 50))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    slots = MaritimeSim(sc, design, 1, seed=0).table.n_slots
    return {
        "episodes": episodes,
        "ships_per_episode": slots,
        "steps": steps,
        "vessel_steps_per_s": statistics.median(rates),
        "vessel_steps_per_s_best": max(rates),
        "vessel_steps_per_cpu_s": statistics.median(cpu_rates),
        "peak_traced_mib": peak / 2**20,
    }


def design_time(controllers: int, episodes: int) -> dict[str, float]:
    sc = read_scenario(SCENARIO)
    with tempfile.TemporaryDirectory() as out:
        # no tracemalloc here: it slows numpy's allocations several-fold; see the RSS instead
        start = time.perf_counter()
        cpu = time.process_time()
        report = run_designs(sc, n_designs=controllers, seed=0, episodes=episodes, out_dir=out)
        seconds = time.perf_counter() - start
        cpu_seconds = time.process_time() - cpu
    return {
        "controllers": controllers,
        "episodes_per_design": episodes,
        "steps_per_episode": sc.steps,
        "seconds": seconds,
        "cpu_seconds": cpu_seconds,
        "safe_designs": len(report.safe_designs),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--episodes", type=int, nargs="+", default=[16, 64, 256, 1024])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--controllers", type=int, default=20)
    parser.add_argument("--design-episodes", type=int, default=128)
    parser.add_argument("--quick", action="store_true", help="episodes 16 and 256, 3 designs")
    parser.add_argument(
        "-o", "--output", type=Path, default=ROOT / "benchmarks/results/simulate.json"
    )
    args = parser.parse_args()
    if args.quick:
        args.episodes, args.steps, args.repeats = [16, 256], 50, 1
        args.controllers, args.design_episodes = 3, 32

    console = Console(width=120)
    rows = [throughput(e, args.steps, args.repeats) for e in args.episodes]
    table = Table(title=f"maritime simulator ({os.cpu_count()} CPUs, {platform.machine()})")
    for col in (
        "episodes",
        "ships/episode",
        "steps",
        "vessel-steps/s (median)",
        "best",
        "per CPU-s",
        "peak MiB",
    ):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(
            str(r["episodes"]),
            str(r["ships_per_episode"]),
            str(r["steps"]),
            f"{r['vessel_steps_per_s']:.3g}",
            f"{r['vessel_steps_per_s_best']:.3g}",
            f"{r['vessel_steps_per_cpu_s']:.3g}",
            f"{r['peak_traced_mib']:.1f}",
        )
    console.print(table)
    design = design_time(args.controllers, args.design_episodes)
    console.print(
        f"design --controllers {design['controllers']} ({design['episodes_per_design']} episodes "
        f"x {design['steps_per_episode']} steps each): {design['seconds']:.1f} s "
        f"({design['cpu_seconds']:.1f} s CPU), {design['safe_designs']} safe"
    )
    max_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    console.print(f"process peak RSS: {max_rss:.0f} MiB")
    out = {
        "benchmark": "simulate",
        "python": platform.python_version(),
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
        "throughput": rows,
        "design": design,
        "peak_rss_mib": max_rss,
        "target_vessel_steps_per_s": 1e6,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    console.print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
