"""Benchmark: the live monitor keeps up with the AIS sample replayed over TCP at 60x.

Run:  PYTHONPATH=src python benchmarks/monitor.py [--speed 60] [--mmsi 316033399] [INPUT]

``ais-replay``'s server sends the sample as NMEA over loopback, paced by its timestamps at
``--speed`` (silences shortened to ``--max-pause`` s); the monitor reads it, classifies the own
ship at every step and feeds an in-process MAPE-K loop (a fresh knowledge base). Measured:

* read delay: for every line, how late the monitor took it compared with the replay's
  schedule (0 = it read each line the moment it was due; growing = falling behind);
* step time: wall seconds from the line that completed a step to the row and the loop's
  decision (the work of one step);
* the same stream as fast as it can be read (``speed 0``), for the headroom.

Prints a table and writes ``benchmarks/results/monitor.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SAMPLE = REPO / "data" / "ais" / "noaa-marinecadastre-2022-01-03-sample.csv.gz"
ODD_FILE = REPO / "examples" / "maritime" / "odd.yaml"
RESULTS = REPO / "benchmarks" / "results" / "monitor.json"


def run(lines: list[Any], mmsi: int, speed: float, max_pause: float) -> dict[str, Any]:
    """Replay ``lines`` at ``speed`` and monitor them; the measurements."""
    from save_odd.maritime.ais.live import LiveConfig, LiveTracker, track_lines
    from save_odd.maritime.ais.replay import ReplayServer, pace
    from save_odd.maritime.ais.sinks import LoopSink, observation_of
    from save_odd.maritime.ais.streams import Backoff, parse_source, source_lines
    from save_odd.odd import ODD

    odd = ODD.from_yaml(ODD_FILE)
    pulled: list[float] = []

    def timed(src: Iterator[bytes]) -> Iterator[bytes]:
        for line in src:
            pulled.append(time.perf_counter())
            yield line

    step_s: list[float] = []
    kinds: dict[str, int] = {}
    with tempfile.TemporaryDirectory() as tmp:
        sink = LoopSink(Path(tmp) / "knowledge.sqlite", odd)
        tracker = LiveTracker(LiveConfig(own_mmsi=mmsi), odd)
        with ReplayServer(lines, speed=speed, max_pause_s=max_pause, accept_timeout_s=30) as srv:
            src = parse_source(f"tcp://127.0.0.1:{srv.port}")
            started = time.perf_counter()
            stream = timed(source_lines(src, backoff=Backoff(retries=3, first_s=0.1)))
            rows = 0
            for row in track_lines(stream, tracker):
                if not row.continues:
                    d = sink.observe([observation_of(row)])[0]
                    kinds[d.kind] = kinds.get(d.kind, 0) + 1
                step_s.append(time.perf_counter() - pulled[-1])
                rows += 1
            finished = time.perf_counter()
            srv.wait(10)
        sink.close()
    due = pace([x.t for x in lines], speed, max_pause)
    got = np.asarray(pulled[: len(due)]) - pulled[0]
    delay = got - due[: len(got)]
    return {
        "speed": speed,
        "max_pause_s": max_pause,
        "lines": len(lines),
        "lines_read": len(pulled),
        "replay_schedule_s": round(float(due[-1]), 3),
        "monitor_wall_s": round(finished - started, 3),
        "after_last_line_s": round(finished - pulled[-1], 3),
        "read_delay_s": {
            "median": round(float(np.median(delay)), 4),
            "p99": round(float(np.quantile(delay, 0.99)), 4),
            "max": round(float(delay.max()), 4),
        },
        "step_s": {
            "median": round(statistics.median(step_s), 4) if step_s else None,
            "max": round(max(step_s), 4) if step_s else None,
        },
        "rows": rows,
        "decisions": kinds,
        "counts": tracker.counts.as_dict(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("input", nargs="?", type=Path, default=SAMPLE)
    parser.add_argument("--mmsi", type=int, default=316033399)
    parser.add_argument("--speed", type=float, default=60.0)
    parser.add_argument("--max-pause", type=float, default=5.0)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    from save_odd.maritime.ais.replay import replay_lines

    t = time.perf_counter()
    lines, _ = replay_lines(args.input)
    encode_s = time.perf_counter() - t
    paced = run(lines, args.mmsi, args.speed, args.max_pause)
    flat = run(lines, args.mmsi, 0.0, args.max_pause)
    step_budget = 60.0 / args.speed
    keeps_up = paced["read_delay_s"]["max"] < step_budget and paced["lines_read"] >= paced["lines"]
    print(f"monitor benchmark: {args.input.name}, own ship {args.mmsi}, {len(lines):,} lines")
    print(f"{'':<34}{args.speed:>10g}x{'as fast as read':>18}")
    for label, key in (
        ("replay schedule, s", "replay_schedule_s"),
        ("monitor wall, s", "monitor_wall_s"),
        ("after the last line, s", "after_last_line_s"),
    ):
        print(f"{label:<34}{paced[key]:>11.3f}{flat[key]:>18.3f}")
    for q in ("median", "p99", "max"):
        print(f"{'read delay ' + q + ', s':<34}{paced['read_delay_s'][q]:>11.4f}{'':>18}")
    for q in ("median", "max"):
        print(
            f"{'step time ' + q + ', s':<34}{paced['step_s'][q]:>11.4f}{flat['step_s'][q]:>18.4f}"
        )
    print(f"rows {paced['rows']} (decisions {paced['decisions']}); NMEA encoding {encode_s:.1f} s")
    verdict = "keeps up" if keeps_up else "FALLS BEHIND"
    print(
        f"{verdict}: the largest read delay {paced['read_delay_s']['max']:.3f} s "
        f"against a step every {step_budget:g} s of wall time"
    )
    result = {
        "benchmark": "monitor",
        "input": args.input.name,
        "mmsi": args.mmsi,
        "encode_s": round(encode_s, 3),
        "paced": paced,
        "as_fast_as_read": flat,
        "step_budget_s": step_budget,
        "keeps_up": keeps_up,
        "python": sys.version.split()[0],
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {args.out}")
    return 0 if keeps_up else 1


if __name__ == "__main__":
    sys.exit(main())
