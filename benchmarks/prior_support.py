"""How the prior's support changes the paper-sized models: the RQ1 property values per situation.

The authors' 20 pre-deployment count matrices (5 situations, f1, f2) and SCGs learnt from
simulated maritime traces (17 situations) are estimated with ``mle``, ``bayes`` over all states
and ``bayes`` on a support (``observed``; for the maritime ODD also ``possible``, with the vessel
densities ``ordered`` and at most one attribute changing per tick). For each, the script prints
the largest change of ``P=?[F<50 f1]`` and ``P=?[F<50 f2]`` against ``mle``, the verdicts that
flip at the authors' bounds (< 0.99, < 0.95), and the prior-dominated situations.

    python benchmarks/prior_support.py --traces traces.parquet [--traces few.parquet]

(traces from ``save-odd simulate examples/maritime/scenario.yaml --episodes N -o ...``).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from save_odd import ODD, AugmentedSCG
from save_odd.engine import check
from save_odd.experiments.rq1 import authors_properties
from save_odd.scg import count_transitions, read_authors_csv, read_traces

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "src" / "save_odd" / "data" / "paper"


def _compare(models: dict[str, AugmentedSCG], alpha: float) -> dict[str, Any]:
    props = authors_properties()
    base = check(models["mle"], props)
    out: dict[str, Any] = {}
    for name, model in models.items():
        if name == "mle":
            continue
        res = check(model, props)
        diff = np.abs(res.values - base.values)
        out[name] = {
            "alpha": alpha,
            "max_abs_change": [float(x) for x in diff.max(axis=0)],
            "mean_abs_change": [float(x) for x in diff.mean(axis=0)],
            "verdict_flips": int((res.violated != base.violated).sum()),
            "prior_dominated": len(model.prior_dominated),
        }
    return out


def paper(alpha: float) -> dict[str, Any]:
    """The authors' 20 pre-deployment models, all variants pooled (worst over them)."""
    pooled: dict[str, Any] = {}
    for k in range(20):
        pre = read_authors_csv(PAPER / f"pre-deploy-counts-{k}.csv")
        assert pre.counts is not None
        kw: dict[str, Any] = {"situations": pre.situations, "failures": pre.failures}
        models = {
            "mle": pre,
            "bayes all": AugmentedSCG.from_counts(pre.counts, alpha=alpha, **kw),
            "bayes observed": AugmentedSCG.from_counts(
                pre.counts, alpha=alpha, prior_support="observed", **kw
            ),
        }
        for name, row in _compare(models, alpha).items():
            acc = pooled.setdefault(
                name,
                {**row, "mean_abs_change": [0.0, 0.0], "verdict_flips": 0, "prior_dominated": 0},
            )
            acc["max_abs_change"] = list(np.maximum(acc["max_abs_change"], row["max_abs_change"]))
            acc["mean_abs_change"] = [
                a + b / 20
                for a, b in zip(acc["mean_abs_change"], row["mean_abs_change"], strict=True)
            ]
            acc["verdict_flips"] += row["verdict_flips"]
            acc["prior_dominated"] += row["prior_dominated"]
    return pooled


def maritime(traces: Path, alpha: float) -> dict[str, Any]:
    """SCGs learnt from simulated traces over the example ODD (densities ordered)."""
    spec = ODD.from_yaml(ROOT / "examples" / "maritime" / "odd.yaml").to_dict()
    for attr in spec["attributes"]:
        if attr["name"].startswith("density"):
            attr["ordered"] = True
    spec["max_changes"] = 1
    odd = ODD.from_dict(spec)
    counted = count_transitions(odd, read_traces(traces), source=str(traces))
    kw: dict[str, Any] = {
        "situations": [s.id for s in odd.situations],
        "failures": odd.failures,
        "odd": odd,
        "names": [s.name for s in odd.situations],
    }
    models = {"mle": AugmentedSCG.from_counts(counted.counts, estimator="mle", **kw)}
    for support in ("all", "possible", "observed"):
        models[f"bayes {support}"] = AugmentedSCG.from_counts(
            counted.counts, alpha=alpha, prior_support=support, **kw
        )
    totals = models["mle"].row_totals()
    return {
        "rows": counted.rows,
        "transitions": float(totals.sum()),
        "least_row": float(totals[totals > 0].min()),
        "possible_successors": int(odd.possible_transitions().nnz),
        **_compare(models, alpha),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--traces", type=Path, action="append", default=[])
    parser.add_argument("--alpha", type=float, default=1.0)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    result = {
        "paper": paper(args.alpha),
        "maritime": {str(t): maritime(t, args.alpha) for t in args.traces},
    }
    text = json.dumps(result, indent=2)
    print(text)
    if args.json:
        args.json.write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
