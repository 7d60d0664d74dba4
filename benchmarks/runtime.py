"""MAPE iteration latency (p50, p99) at 17 and 200 situations, with and without synthesis."""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from save_odd.runtime import MapeLoop, Observation, RecordingSystem, RuntimeConfig
from save_odd.scg import AugmentedSCG

OUT = Path(__file__).resolve().parent / "results" / "runtime.json"
TARGET_P99_MS = {"without": 10.0, "with": 100.0}  # at 200 situations


def model(n: int, seed: int, fail: float) -> AugmentedSCG:
    rng = np.random.default_rng(seed)
    k = n + 2
    c = np.zeros((k, k))
    for i in range(n):
        nb = rng.choice(n, size=min(6, n), replace=False)
        c[i, nb] = rng.integers(1, 30, size=nb.size)
        c[i, i] += 200
        c[i, n:] = rng.random(2) < fail
    ids = [f"s{i + 1}" for i in range(n)]
    return AugmentedSCG.from_counts(c, situations=ids, failures=["f1", "f2"], alpha=0.1)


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


def pct(lat: list[float]) -> dict[str, float]:
    ms = np.asarray(lat) * 1000.0
    return {
        "p50_ms": round(float(np.percentile(ms, 50)), 3),
        "p99_ms": round(float(np.percentile(ms, 99)), 3),
        "n": int(ms.size),
    }


def main() -> int:
    quick = "--quick" in sys.argv
    rows = []
    started = time.perf_counter()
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
    for r in rows:
        if r["situations"] == 200:
            target = TARGET_P99_MS["with" if r["synthesis"] else "without"]
            r["target_p99_ms"] = target
            r["meets_target"] = r["p99_ms"] <= target
    result = {
        "benchmark": "runtime",
        "rows": rows,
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
