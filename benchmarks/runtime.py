"""MAPE iteration latency (p50, p99) at 17 and 200 situations, with and without synthesis.

Then a fleet: 20 ships report every 1 s step (the same ``t``), one loop for the fleet, as
`save-odd deploy` runs it: the loop's cost per ship-step with ``check_every=0`` (a check after
every observation) and ``check_every=1`` (one check per step serves every ship), and with
``--compare-src OLD/src`` the same fleet on another checkout (before), in the same run.

    python benchmarks/runtime.py [--quick] [--compare-src OLD/src]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from save_odd.runtime import MapeLoop, Observation, RecordingSystem, RuntimeConfig
from save_odd.scg import AugmentedSCG
from save_odd.scg.storage import Layout

OUT = Path(__file__).resolve().parent / "results" / "runtime.json"
TARGET_P99_MS = {"without": 10.0, "with": 100.0}  # at 200 situations


def model(n: int, seed: int, fail: float, layout: Layout | None = None) -> AugmentedSCG:
    rng = np.random.default_rng(seed)
    k = n + 2
    c = np.zeros((k, k))
    for i in range(n):
        nb = rng.choice(n, size=min(6, n), replace=False)
        c[i, nb] = rng.integers(1, 30, size=nb.size)
        c[i, i] += 200
        c[i, n:] = rng.random(2) < fail
    ids = [f"s{i + 1}" for i in range(n)]
    asked = {} if layout is None else {"layout": layout}  # older checkouts (--compare-src)
    return AugmentedSCG.from_counts(c, situations=ids, failures=["f1", "f2"], alpha=0.1, **asked)


def without_synthesis(n: int, iters: int, tmp: Path) -> list[float]:
    base = model(n, 0, 0.3)
    cands = {f"c{j}": model(n, j, 0.3) for j in range(4)}
    cfg = RuntimeConfig()  # the authors' properties: not violated by these models
    loop = MapeLoop.open(
        tmp / f"plain{n}.sqlite",
        model=base,
        managed=RecordingSystem(),
        config=cfg,
        candidates=cands,
        controller="c0",
    )
    rng = np.random.default_rng(1)
    lat = []
    cur = 0
    for seq in range(1, iters + 1):
        cur = int(rng.integers(n)) if rng.random() < 0.2 else cur
        d = loop.step(Observation(seq, float(seq), 0, situation=f"s{cur + 1}"))
        assert d.kind in ("keep", "recovered"), d.kind
        lat.append(d.latency_s)
    loop.close()
    return lat


def with_synthesis(n: int, iters: int, tmp: Path) -> list[float]:
    base = model(n, 0, 0.3)
    cands = {f"c{j}": model(n, j, 0.3) for j in range(4)}
    cfg = RuntimeConfig(properties=('P<0.01 [ F<50 "f1" ]', 'P<0.01 [ F<50 "f2" ]'))
    lat = []
    for r in range(iters):
        loop = MapeLoop.open(
            tmp / f"syn{n}_{r}.sqlite",
            model=base,
            managed=RecordingSystem(),
            config=cfg,
            candidates=cands,
            controller="c0",
        )
        d = loop.step(Observation(1, 0.0, 0, situation=f"s{r % n + 1}"))
        assert d.synthesis is not None  # the first violation plans: synthesis and selection
        lat.append(d.latency_s)
        loop.close()
    return lat


def fleet(n: int, ships: int, steps: int, every: float | None, tmp: Path) -> dict[str, Any]:
    """One loop for ``ships`` ships stepping together; ``every`` None: the config's default."""
    cands = {f"c{j}": model(n, j, 0.3) for j in range(4)}
    cfg = RuntimeConfig() if every is None else RuntimeConfig(check_every=every)
    loop = MapeLoop.open(
        tmp / f"fleet{n}_{every}.sqlite",
        model=model(n, 0, 0.3),
        managed=RecordingSystem(),
        config=cfg,
        candidates=cands,
        controller="c0",
    )
    rng = np.random.default_rng(2)
    cur = [0] * ships
    lat = []
    seq = failures = 0
    started = time.perf_counter()
    for step in range(steps):
        for e in range(ships):
            seq += 1
            cur[e] = int(rng.integers(n)) if rng.random() < 0.2 else cur[e]
            fail = "f1" if rng.random() < 0.001 else None  # a few failures: each is checked
            failures += fail is not None
            obs = Observation(seq, float(step), e, situation=f"s{cur[e] + 1}", failure=fail)
            lat.append(loop.step(obs).latency_s)
    wall = time.perf_counter() - started
    loop.close()
    ms = np.asarray(lat) * 1000.0
    return {
        "situations": n,
        "ships": ships,
        "steps": steps,
        "failures": failures,
        "check_every_s": every,
        "ship_step_mean_ms": round(float(ms.mean()), 4),
        "ship_step_p50_ms": round(float(np.percentile(ms, 50)), 4),
        "ship_step_p99_ms": round(float(np.percentile(ms, 99)), 4),
        "fleet_steps_s": round(steps / wall, 1),
    }


def fleet_elsewhere(src: Path, n: int, ships: int, steps: int) -> dict[str, Any]:
    """:func:`fleet` on another checkout's ``src`` (its default configuration), in a child."""
    env = {**os.environ, "PYTHONPATH": str(src), "PYTHONDONTWRITEBYTECODE": "1"}
    cmd = [sys.executable, __file__, "--fleet-child", str(n), str(ships), str(steps)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    row: dict[str, Any] = json.loads(out.stdout)
    return row | {"source": str(src)}


def pct(lat: list[float]) -> dict[str, float]:
    ms = np.asarray(lat) * 1000.0
    return {
        "p50_ms": round(float(np.percentile(ms, 50)), 3),
        "p99_ms": round(float(np.percentile(ms, 99)), 3),
        "n": int(ms.size),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller samples")
    parser.add_argument("--compare-src", type=Path, help="another checkout's src/ (before)")
    parser.add_argument("--fleet-child", nargs=3, type=int, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.fleet_child:
        with tempfile.TemporaryDirectory() as d:
            print(json.dumps(fleet(*args.fleet_child, None, Path(d))))
        return 0
    quick = args.quick
    rows = []
    fleets: list[dict[str, Any]] = []
    started = time.perf_counter()
    ships, steps = 20, 60 if quick else 300
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for n in (17, 200):
            rows.append(
                {"situations": n, "synthesis": False}
                | pct(without_synthesis(n, 300 if quick else 3000, tmp))
            )
            rows.append(
                {"situations": n, "synthesis": True}
                | pct(with_synthesis(n, 20 if quick else 100, tmp))
            )
        for n in (17, 200):
            if args.compare_src is not None:
                fleets.append(fleet_elsewhere(args.compare_src, n, ships, steps))
            for every in (0.0, 1.0):
                fleets.append(fleet(n, ships, steps, every, tmp) | {"source": "this"})
    for r in rows:
        if r["situations"] == 200:
            target = TARGET_P99_MS["with" if r["synthesis"] else "without"]
            r["target_p99_ms"] = target
            r["meets_target"] = r["p99_ms"] <= target
    result = {
        "benchmark": "runtime",
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "rows": rows,
        "fleet": fleets,
        "wall_s": round(time.perf_counter() - started, 1),
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print("| situations | synthesis | p50 ms | p99 ms | n | target p99 |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        t = r.get("target_p99_ms", "")
        cells = [r["situations"], r["synthesis"], r["p50_ms"], r["p99_ms"], r["n"], t]
        print("| " + " | ".join(str(c) for c in cells) + " |")
    print()
    print("| source | situations | check_every | ship-step mean ms | p50 | p99 | fleet steps/s |")
    print("|---|---|---|---|---|---|---|")
    for f in fleets:
        cells = [f["source"], f["situations"], f["check_every_s"], f["ship_step_mean_ms"]]
        cells += [f["ship_step_p50_ms"], f["ship_step_p99_ms"], f["fleet_steps_s"]]
        print("| " + " | ".join(str(c) for c in cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
