r"""The closed loop of `save-odd deploy`, over HTTP: the simulator drives a SAVE service.

The managed system (the MASS of every simulated episode) runs in this process; the MAPE-K
loop runs in `save-odd serve`, started with the same scenario and designs. Each simulated
step sends every episode's reading in one batch and applies each ``adapt`` decision (the
controller, the blocked situations) to the fleet, as `save-odd deploy` does in process: for
the same seed the decisions are the same.

    export SAVE_ODD_TOKEN=$(python -c "import secrets; print(secrets.token_hex(16))")
    save-odd design examples/maritime/scenario.yaml --out runs/designs
    save-odd serve examples/maritime/scenario.yaml --designs runs/designs \
        --knowledge runs/serve/knowledge.sqlite --port 8700 &
    python examples/service/closed_loop.py examples/maritime/scenario.yaml \
        --designs runs/designs --url http://127.0.0.1:8700 --seeds 4 --steps 300
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from save_odd.domain.deploy import Portfolio, deploy_perturbations, load_portfolio
from save_odd.errors import SaveOddError
from save_odd.maritime.deploy import DEFAULT_MITIGATION, FleetSystem
from save_odd.maritime.domain import MARITIME
from save_odd.maritime.perturbations import Perturbation
from save_odd.maritime.scenario import Scenario, read_scenario
from save_odd.maritime.simulator import MaritimeSim
from save_odd.odd import ODD
from save_odd.runtime import Decision, Observation
from save_odd.runtime.client import SaveClient

__all__ = ["main", "run_fleet"]

FAILURES = ("", "f1", "f2")


def run_fleet(
    client: SaveClient,
    scenario: Scenario,
    portfolio: Portfolio,
    *,
    seeds: int,
    seed: int,
    steps: int,
    perturbations: Sequence[Perturbation],
    mitigation: str = DEFAULT_MITIGATION,
    lookahead_s: float = 10.0,
) -> list[Decision]:
    """Simulate ``seeds`` episodes for ``steps`` steps under the service; its decisions but keep."""
    odd = ODD.from_yaml(scenario.odd_path())
    sim = MaritimeSim(
        scenario, portfolio.designs[portfolio.initial], seeds, seed, perturbations=perturbations
    )
    fleet = FleetSystem(sim, portfolio.designs, mitigation=mitigation)
    fleet.controller = portfolio.initial
    state = client.state()  # resynchronise, as MapeLoop.open does
    fleet.apply(state["controller"], tuple(state["blocked"]))
    decisions: list[Decision] = []
    for t in range(steps):
        obs = fleet.step(fleet.mitigating(odd, lookahead_s))
        batch = [
            Observation(
                seq=t * seeds + e + 1,
                t=t * sim.dt,
                stream=e,
                values={
                    "count_a": int(obs.count_a[e]),
                    "count_b": int(obs.count_b[e]),
                    "ttc_s": float(obs.ttc_s[e]),
                },
                failure=FAILURES[int(obs.failure[e])] or None,
            )
            for e in range(seeds)
        ]
        for d in client.observe(batch):
            if d.kind == "adapt" and not d.replayed:
                fleet.apply(d.controller, d.blocked)
            if d.kind != "keep":
                decisions.append(d)
    return decisions


def main(argv: Sequence[str] | None = None) -> int:
    """Run the example from the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", type=Path)
    parser.add_argument("--designs", type=Path, required=True)
    parser.add_argument("--url", default="http://127.0.0.1:8700")
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--steps", type=int, default=None)
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--mitigation", default=DEFAULT_MITIGATION)
    args = parser.parse_args(argv)
    try:
        scenario = read_scenario(args.scenario)
        portfolio = load_portfolio(MARITIME, args.designs)
        with SaveClient(args.url, token=os.environ.get("SAVE_ODD_TOKEN") or None) as client:
            decisions = run_fleet(
                client,
                scenario,
                portfolio,
                seeds=args.seeds,
                seed=scenario.seed if args.seed is None else args.seed,
                steps=scenario.steps if args.steps is None else args.steps,
                perturbations=deploy_perturbations(MARITIME, scenario),
                mitigation=args.mitigation,
            )
            state = client.state()
    except SaveOddError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    kinds = [d.kind for d in decisions]
    print(
        f"{len(decisions)} decisions ({kinds.count('adapt')} adapt, "
        f"{kinds.count('unresolved')} unresolved, {kinds.count('recovered')} recovered); "
        f"controller {state['controller']}, blocked {', '.join(state['blocked']) or 'none'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
