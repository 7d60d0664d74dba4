"""Screen candidate maritime designs in the held-out stress worlds: which belong in the portfolio?

Every candidate (the portfolio's designs and a grid of crash-stop weight triples) is simulated,
fixed from t = 0, ``--episodes`` episodes in the scenario's calm world and in each of the
domain's stress worlds (``STRESS_PERTURBATIONS``: never a deployment drift of the protocols).
Its score is the failures per ship-episode pooled over the stress worlds and its progress to
goal per ship-hour in the calm world. The candidates on the Pareto front of the two (fewer
stress failures, more calm progress) and not yet in the portfolio are the ones a portfolio
that spans the design space lacks (docs/campaigns.md, Protocol R6, says how many it takes).
Prints a table and writes JSON (default ``benchmarks/results/portfolio-screen.json``).

    python benchmarks/portfolio_screen.py                  # 300 episodes a world, seed 1101
    python benchmarks/portfolio_screen.py --episodes 50 --seed 7 --out /tmp/screen.json
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from save_odd.domain.registry import get_domain
from save_odd.domain.traces import HOURS_ATTR, PROGRESS_ATTR
from save_odd.maritime.portfolio import SEAMAN_PORTFOLIO, STRESS_PERTURBATIONS

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "maritime" / "scenario.yaml"
OUT = ROOT / "benchmarks" / "results" / "portfolio-screen.json"

REPULSION = ("1.911,0.8094", "2.5,1.5", "3,1.5", "3,3")
"""The (vessel, boundary) repulsion weights of the crash-stop grid: the portfolio's efficient
pair, two stronger vessel repulsions, the most repulsive pair."""
GOAL = ("0.1229", "0.2", "0.3", "0.5")
"""The goal-attraction weights of the grid: the portfolio's efficient weight and stronger pulls."""


def candidates() -> list[str]:
    """The portfolio's designs, then the crash-stop grid's not already among them."""
    pool = list(SEAMAN_PORTFOLIO)
    for pair in REPULSION:
        for goal in GOAL:
            label = f"{pair},{goal},crash"
            if label not in pool:
                pool.append(label)
    return pool


def pareto_front(rows: dict[str, dict[str, float]]) -> list[str]:
    """Labels no other candidate beats on both stress failures (lower) and calm progress.

    >>> pareto_front({"a": {"stress": 0.1, "calm_progress": 5.0},
    ...               "b": {"stress": 0.2, "calm_progress": 4.0},
    ...               "c": {"stress": 0.3, "calm_progress": 9.0}})
    ['a', 'c']
    """
    front = []
    for label, r in rows.items():
        beaten = any(
            o["stress"] <= r["stress"]
            and o["calm_progress"] >= r["calm_progress"]
            and (o["stress"] < r["stress"] or o["calm_progress"] > r["calm_progress"])
            for other, o in rows.items()
            if other != label
        )
        if not beaten:
            front.append(label)
    return front


def screen(episodes: int, seed: int) -> dict[str, Any]:
    """Every candidate in the calm world and each stress world: failures and progress."""
    dom = get_domain("maritime")
    sc = dom.read_scenario(SCENARIO).without_perturbations()
    worlds: dict[str, tuple[str, ...]] = {"calm": ()}
    worlds.update({"+".join(w): w for w in STRESS_PERTURBATIONS})
    rows: dict[str, dict[str, Any]] = {}
    for label in candidates():
        design = dom.parse_design(label)
        per_world: dict[str, dict[str, float]] = {}
        t0 = time.perf_counter()
        for name, texts in worlds.items():
            traces = dom.simulate_traces(
                sc,
                design,
                episodes=episodes,
                seed=seed,
                perturbations=[dom.parse_perturbation(t) for t in texts],
            )
            failures = int((traces["failure"].astype(str) != "").sum())
            hours = float(traces.attrs[HOURS_ATTR])
            per_world[name] = {
                "failures": failures / episodes,
                "progress": float(traces.attrs[PROGRESS_ATTR]) / hours,
            }
        stress = [v["failures"] for k, v in per_world.items() if k != "calm"]
        rows[label] = {
            "stress": sum(stress) / len(stress),
            "calm_failures": per_world["calm"]["failures"],
            "calm_progress": per_world["calm"]["progress"],
            "worlds": per_world,
            "seconds": round(time.perf_counter() - t0, 1),
        }
        print(
            f"{label:55s} stress {rows[label]['stress']:.3f}  calm "
            f"{rows[label]['calm_failures']:.3f} {rows[label]['calm_progress']:8.0f} m/h",
            flush=True,
        )
    front = pareto_front(rows)
    return {
        "episodes_per_world": episodes,
        "seed": seed,
        "worlds": {k: list(v) for k, v in worlds.items()},
        "designs": rows,
        "pareto_front": front,
        "new_on_front": [label for label in front if label not in SEAMAN_PORTFOLIO],
    }


def main() -> None:
    """Run the screen, print the front, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--seed", type=int, default=1101)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    result = screen(args.episodes, args.seed)
    print("Pareto front (stress failures, calm progress):")
    for label in sorted(result["pareto_front"], key=lambda k: result["designs"][k]["stress"]):
        r = result["designs"][label]
        new = "" if label in SEAMAN_PORTFOLIO else "  (not in the portfolio)"
        print(f"  {label:55s} {r['stress']:.3f} {r['calm_progress']:8.0f}{new}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
