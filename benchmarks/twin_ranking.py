"""Benchmark: does the twin rank a portfolio's designs as their failures in the drifted world do?

For one drift, every design of a ``save-odd design`` folder is run twice:

* the **oracle**: the design fixed from t = 0 in the deployment (the drift at its time),
  ``--oracle-episodes`` episodes of the whole horizon; failures per ship-episode;
* the **twin**: what Plan judges, the design simulated in the twin's world (the same
  perturbations from t = 0, ``twin_steps`` steps an episode, the twin's seed for every design),
  counted and estimated as the loop does, its :func:`~save_odd.analysis.risk`; at each of
  ``--episodes``.

It reports both rankings, their Spearman correlation, and the oracle's rate of the design the
twin ranks first against the oracle's best (what a switch chosen on the twin would reach).
Prints a table and writes JSON (default ``benchmarks/results/twin-ranking.json``).

    python benchmarks/twin_ranking.py --designs runs/i23/P2/designs --drift crowd:6@150
    python benchmarks/twin_ranking.py --designs D --drift speedup:1.5@150 --episodes 128 512
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from scipy import stats

from save_odd.analysis import risk
from save_odd.domain.deploy import Portfolio, deploy_config, load_portfolio
from save_odd.domain.protocol import Design, Domain, DomainScenario, Perturbation
from save_odd.domain.registry import read_domain_scenario
from save_odd.domain.twin import twin_counts
from save_odd.runtime import runtime_estimator

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "maritime" / "scenario.yaml"
OUT = ROOT / "benchmarks" / "results" / "twin-ranking.json"


def oracle(
    dom: Domain,
    sc: DomainScenario,
    designs: Mapping[str, Design],
    drift: Sequence[Perturbation],
    episodes: int,
    seed: int,
) -> dict[str, float]:
    """Failures per ship-episode of each design fixed through the drifted deployment."""
    rates = {}
    for name, design in designs.items():
        sim = dom.simulator(sc, design, episodes, seed, list(drift))
        failures = 0
        for _ in range(sc.steps):
            failures += int((np.asarray(sim.step().failure) > 0).sum())
        rates[name] = failures / episodes
    return rates


def twin(
    dom: Domain,
    sc: DomainScenario,
    portfolio: Portfolio,
    drift: Sequence[Perturbation],
    episodes: int,
    seed: int,
) -> dict[str, float]:
    """Each design's risk in the twin's world: the drift's perturbations from t = 0."""
    at_zero = [dataclasses.replace(p, at_s=0.0) for p in drift]  # type: ignore[type-var]
    model = portfolio.scgs[portfolio.initial]
    if model.odd is None:
        raise SystemExit(f"{portfolio.folder}: the designs' SCGs carry no ODD")
    odd = model.odd
    config = deploy_config(dom, sc)
    build = runtime_estimator(model, config)
    steps = min(int(config.twin_steps or sc.steps), sc.steps)
    out = {}
    for name, design in portfolio.designs.items():
        counts = twin_counts(
            dom,
            sc,
            design,
            odd,
            episodes=episodes,
            steps=steps,
            seed=seed,
            perturbations=at_zero,
            n_states=model.n_states,
        )
        out[name] = float(risk(build(counts), list(config.properties)))
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", required=True, type=Path, help="a `save-odd design` folder")
    ap.add_argument("--drift", action="append", required=True, help="NAME:FACTOR@TIME")
    ap.add_argument("--scenario", type=Path, default=SCENARIO)
    ap.add_argument("--episodes", type=int, nargs="+", default=[128, 512])
    ap.add_argument("--oracle-episodes", type=int, default=400)
    ap.add_argument("--seed", type=int, default=991)
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    dom, sc = read_domain_scenario(args.scenario)
    portfolio = load_portfolio(dom, args.designs)
    drift = [dom.parse_perturbation(t) for t in args.drift]
    started = time.perf_counter()
    truth = oracle(dom, sc, portfolio.designs, drift, args.oracle_episodes, args.seed)
    names = sorted(truth)
    best = min(truth.values())
    rows = []
    for n in args.episodes:
        t0 = time.perf_counter()
        risks = twin(dom, sc, portfolio, drift, n, args.seed + 1)
        first = min(risks, key=lambda k: risks[k])
        rho = stats.spearmanr([truth[k] for k in names], [risks[k] for k in names]).statistic
        rows.append(
            {
                "twin_episodes": n,
                "risk": risks,
                "spearman": round(float(rho), 3),
                "twin_first": first,
                "twin_first_oracle_rate": truth[first],
                "oracle_best_rate": best,
                "seconds": round(time.perf_counter() - t0, 1),
            }
        )
        print(
            f"{n:5d} twin episodes: first {first} (oracle {truth[first]:.3f}, best {best:.3f}),"
            f" Spearman {rho:+.2f}, {rows[-1]['seconds']} s",
            flush=True,
        )
    result = {
        "benchmark": "twin-ranking",
        "scenario": str(args.scenario),
        "designs": str(args.designs),
        "drift": args.drift,
        "initial": portfolio.initial,
        "oracle_episodes": args.oracle_episodes,
        "seed": args.seed,
        "oracle": truth,
        "rows": rows,
        "cpus": os.cpu_count(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "wall_s": round(time.perf_counter() - started, 1),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(
        "| design | oracle failures per ship-episode | "
        + " | ".join(f"twin risk ({r['twin_episodes']})" for r in rows)
        + " |"
    )
    print("|---|---|" + "---|" * len(rows))
    for k in sorted(names, key=lambda k: truth[k]):
        cells = " | ".join(f"{r['risk'][k]:.3f}" for r in rows)
        print(f"| {k} | {truth[k]:.3f} | {cells} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
