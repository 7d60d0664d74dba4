"""Benchmark: the shared AIS sample to traces and an augmented SCG (target <= 10 s).

Run:  PYTHONPATH=src python benchmarks/ais.py [--step 60] [--repeat 3] [INPUT]

Times each stage (median of ``--repeat`` runs), then measures peak memory in a separate run
(``tracemalloc`` peak of Python and numpy allocations, and the process's peak RSS). Prints a
table and writes ``benchmarks/results/ais.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import statistics
import sys
import time
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "data" / "ais" / "noaa-marinecadastre-2022-01-03-sample.csv.gz"
ODD_FILE = REPO / "examples" / "maritime" / "odd.yaml"
RESULTS = REPO / "benchmarks" / "results" / "ais.json"
TARGET_S = 10.0


def run_once(path: Path, step: float) -> tuple[dict[str, float], dict[str, Any]]:
    from save_odd.maritime.ais.clean import clean_reports
    from save_odd.maritime.ais.pipeline import vessel_ship_types
    from save_odd.maritime.ais.readers import read_ais
    from save_odd.maritime.ais.report import situation_counts
    from save_odd.maritime.ais.situations import SituationConfig, observe
    from save_odd.maritime.ais.traces import to_traces
    from save_odd.maritime.ais.tracks import resample_tracks, split_tracks
    from save_odd.odd import ODD
    from save_odd.scg import AugmentedSCG

    odd = ODD.from_yaml(ODD_FILE)
    times: dict[str, float] = {}
    t = time.perf_counter()

    def lap(name: str) -> None:
        nonlocal t
        now = time.perf_counter()
        times[name] = now - t
        t = now

    raw = read_ais(path)
    lap("read")
    cleaned = clean_reports(raw)
    frame = cleaned.frame.assign(ship_type=vessel_ship_types(cleaned.frame))
    lap("clean")
    tracks = split_tracks(frame)
    steps, report = resample_tracks(tracks, step)
    lap("tracks + resample")
    cfg = SituationConfig()
    obs = observe(steps, cfg)
    lap("situations (kd-tree, CPA, COLREGs)")
    traces = to_traces(obs)
    lap("traces")
    scg = AugmentedSCG.from_traces(odd, traces)
    lap("learn SCG")
    times["total"] = sum(times.values())
    seen = situation_counts(traces, odd)
    fail = traces["failure"]
    figures = {
        "reports": cleaned.report.read,
        "kept": cleaned.report.kept,
        "vessels": report.vessels,
        "tracks": report.tracks,
        "resampled_positions": report.steps,
        "time_steps": int(steps["k"].nunique()),
        "own_ship_tracks": int(traces["track"].nunique()),
        "episodes": int(traces["episode"].nunique()),
        "trace_rows": len(traces),
        "transitions": int(np.asarray(scg.counts).sum()) if scg.counts is not None else 0,
        "situations_seen": int((seen["rows"].to_numpy()[:-1] > 0).sum()),
        "out_of_odd_rows": int(seen["rows"].iloc[-1]),
        "failures": {"f1": int((fail == "f1").sum()), "f2": int((fail == "f2").sum())},
    }
    return times, figures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("input", nargs="?", type=Path, default=SAMPLE)
    parser.add_argument("--step", type=float, default=60.0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if not args.input.exists():
        print(f"input not found: {args.input} (the shared sample lives in <repo>/../shared)")
        return 2
    runs = [run_once(args.input, args.step) for _ in range(max(args.repeat, 1))]
    stages = list(runs[0][0])
    median = {s: statistics.median(r[0][s] for r in runs) for s in stages}
    tracemalloc.start()
    run_once(args.input, args.step)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    figures = runs[0][1]
    width = max(len(s) for s in stages)
    print(f"AIS benchmark: {args.input.name}, step {args.step:g} s, median of {len(runs)} runs")
    print(f"{'stage':<{width}}  seconds")
    for s in stages:
        print(f"{s:<{width}}  {median[s]:7.3f}")
    print(f"{'peak traced memory':<{width}}  {peak / 2**20:7.1f} MiB")
    print(f"{'peak RSS (process)':<{width}}  {rss_kib / 1024:7.1f} MiB")
    verdict = "meets" if median["total"] <= TARGET_S else "MISSES"
    print(f"total {median['total']:.2f} s {verdict} the {TARGET_S:g} s target")
    for k, v in figures.items():
        print(f"  {k}: {v}")
    result = {
        "benchmark": "ais",
        "input": args.input.name,
        "step_s": args.step,
        "repeat": len(runs),
        "seconds": {s: round(median[s], 4) for s in stages},
        "target_s": TARGET_S,
        "meets_target": median["total"] <= TARGET_S,
        "peak_traced_mib": round(peak / 2**20, 1),
        "peak_rss_mib": round(rss_kib / 1024, 1),
        "figures": figures,
        "machine": {
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "numpy": np.__version__,
        },
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
