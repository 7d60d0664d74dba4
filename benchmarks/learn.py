"""Benchmark: trace rows to an augmented SCG (counting is vectorised numpy).

Builds a synthetic trace of ``--rows`` rows over the maritime ODD (raw observations count_a,
count_b, ttc_s, about 1 failure per 200 rows), then times ``count_transitions`` and the
estimator after parsing. Prints a table and writes JSON.

    python benchmarks/learn.py --rows 10000000 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import statistics
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pandas as pd
from rich.console import Console
from rich.table import Table

from save_odd import ODD, AugmentedSCG
from save_odd.scg import count_transitions

ROOT = Path(__file__).resolve().parents[1]


def synthetic_traces(rows: int, seed: int) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    episode_len = 200
    episode = np.arange(rows) // episode_len
    step = np.arange(rows) % episode_len
    count_a = np.clip(np.cumsum(rng.integers(-1, 2, rows)) % 7, 0, 6).astype(float)
    count_b = rng.integers(0, 6, rows).astype(float)
    ttc = np.where(rng.random(rows) < 0.3, rng.uniform(5, 99, rows), np.inf)
    failure = np.full(rows, "", dtype=object)
    last = step == episode_len - 1
    failure[last & (rng.random(rows) < 0.5)] = "f1"
    return pd.DataFrame(
        {
            "episode": episode,
            "step": step,
            "count_a": count_a,
            "count_b": count_b,
            "ttc_s": ttc,
            "failure": failure,
        }
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=10_000_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/learn.json")
    args = parser.parse_args()

    odd = ODD.from_yaml(ROOT / "examples/maritime/odd.yaml")
    t0 = time.perf_counter()
    table = synthetic_traces(args.rows, args.seed)
    build_s = time.perf_counter() - t0

    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        counted = count_transitions(odd, table)
        AugmentedSCG.from_counts(
            counted.counts,
            situations=[s.id for s in odd.situations],
            failures=odd.failures,
            estimator="bayes",
        )
        times.append(time.perf_counter() - t0)
    tracemalloc.start()
    count_transitions(odd, table)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    median = statistics.median(times)
    result = {
        "rows": args.rows,
        "repeats": args.repeats,
        "seconds_median": median,
        "seconds_all": times,
        "rows_per_second": args.rows / median,
        "target_rows_per_second": 5e6,
        "peak_traced_memory_mb": peak / 2**20,
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "table_build_seconds": build_s,
        "transitions": int(counted.counts.sum()),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
    }
    tab = Table(title=f"learn: {args.rows:,} trace rows -> augmented SCG (after parsing)")
    for col in ("rows", "median s", "rows/s", "target", "peak MB (counting)", "max RSS MB"):
        tab.add_column(col, justify="right")
    tab.add_row(
        f"{args.rows:,}",
        f"{median:.3f}",
        f"{result['rows_per_second']:.3g}",
        "5e6",
        f"{result['peak_traced_memory_mb']:.0f}",
        f"{result['max_rss_mb']:.0f}",
    )
    Console().print(tab)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
