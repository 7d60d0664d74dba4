"""Robust-check benchmark: interval DTMC check against the point check and Storm's interval models.

Run ``OPENBLAS_NUM_THREADS=1 PYTHONPATH=src python benchmarks/robust.py`` (``--help`` for
smaller runs; on a shared machine multi-threaded BLAS makes the point check's timings erratic).
Every ratio is taken from timings of the same run. Results go to ``benchmarks/results/robust.json``.

Columns: ``point`` is :func:`save_odd.engine.check` on the point estimate; ``robust`` is
:func:`save_odd.engine.robust.robust_check` end to end (intervals from the counts, minimum and
maximum of both properties, the point values; the intervals' quantiles are cached per count
matrix, as in a synthesis loop, and their one-off cost is the ``intervals`` column); ``core``
is the interval DTMC part alone (:func:`robust_state_values` on given intervals), which is
what Storm is given; ``storm`` is
Storm's interval-model check (minimise and maximise, both properties) on the same intervals,
model building excluded (``storm build`` lists it).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["main"]

PROPS = ['P<0.99 [ F<=50 "f1" ]', 'P<0.95 [ F<=50 "f2" ]']
DEFAULT_SIZES = "10,100,500,1000"


def _args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--sizes", default=DEFAULT_SIZES, help="comma-separated N (situations)")
    parser.add_argument("--repeats", type=int, default=5, help="runs per median")
    parser.add_argument("--k", type=int, default=50, help="step bound of the two properties")
    parser.add_argument("--confidence", type=float, default=0.95, help="1 - delta")
    parser.add_argument("--per-row", type=int, default=2000, help="observations per situation")
    parser.add_argument("--no-storm", action="store_true", help="skip the Storm columns")
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).parent / "results" / "robust.json"
    )
    return parser.parse_args(argv)


def _model(n: int, per_row: int) -> Any:
    import numpy as np

    from save_odd.scg import AugmentedSCG
    from save_odd.scg.synthetic import random_scg

    base = random_scg(n, n)  # dense, 70 % non-zeros
    counts = np.round(base.dense_matrix() * per_row)
    counts[n:] = 0.0
    return AugmentedSCG.from_counts(
        counts, situations=base.situations, failures=base.failures, estimator="bayes"
    )


def _measure(n: int, args: argparse.Namespace, props: Any) -> dict[str, Any]:
    import numpy as np

    from save_odd.engine import check
    from save_odd.engine.robust import interval_matrices, robust_check, robust_state_values
    from save_odd.experiments.timing import timed

    scg = _model(n, args.per_row)
    start = time.perf_counter()
    lo, hi = interval_matrices(scg, args.confidence)  # cold: quantiles from the counts
    intervals_s = time.perf_counter() - start
    check(scg, props)  # warm the prepared-matrix cache like a repeated check would
    row: dict[str, Any] = {"n": n, "states": scg.n_states, "intervals_s": intervals_s}
    row["point_s"] = timed(lambda: check(scg, props), args.repeats, warmup=False)
    row["robust_s"] = timed(
        lambda: robust_check(scg, props, args.confidence), args.repeats, warmup=False
    )
    row["core_s"] = timed(
        lambda: robust_state_values(scg, props, lo, hi), args.repeats, warmup=False
    )
    row["robust_over_point"] = row["robust_s"] / row["point_s"]
    row["core_over_point"] = row["core_s"] / row["point_s"]
    if args.no_storm:
        return row
    from save_odd.engine.storm_interval import StormIntervalModel

    start = time.perf_counter()
    model = StormIntervalModel(scg, lo, hi, ["f1", "f2"])
    row["storm_build_s"] = time.perf_counter() - start

    def storm() -> list[Any]:
        return [model.state_values(p, m) for p in props for m in (False, True)]

    row["storm_s"] = timed(storm, args.repeats, warmup=False)
    low, high = robust_state_values(scg, props, lo, hi)
    theirs = storm()
    row["max_difference"] = float(
        max(
            max(
                np.abs(low[:, j] - theirs[2 * j]).max(),
                np.abs(high[:, j] - theirs[2 * j + 1]).max(),
            )
            for j in range(len(props))
        )
    )
    row["storm_over_core"] = row["storm_s"] / row["core_s"]
    row["storm_over_robust"] = row["storm_s"] / row["robust_s"]
    return row


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Time every column for every size; return the JSON document."""
    from save_odd.engine.check import normalise_properties

    props = normalise_properties([p.replace("<=50", f"<={args.k}") for p in PROPS])
    rows: list[dict[str, Any]] = []
    for n in [int(s) for s in args.sizes.split(",") if s]:
        row = _measure(n, args, props)
        rows.append(row)
        _print_row(row)
    return {
        "benchmark": "robust",
        "properties": [str(p) for p in props],
        "confidence": args.confidence,
        "observations_per_situation": args.per_row,
        "repeats": args.repeats,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS", "default"),
        "rows": rows,
    }


_HEADER = (
    f"{'N':>6} {'intervals s':>11} {'point s':>10} {'robust s':>10} {'core s':>10} "
    f"{'robust/pt':>10} {'core/pt':>9} {'storm s':>10} {'storm/core':>10} {'max diff':>9}"
)


def _print_row(row: dict[str, Any]) -> None:
    storm = f"{row['storm_s']:10.4f}" if "storm_s" in row else f"{'-':>10}"
    ratio = f"{row['storm_over_core']:10.1f}" if "storm_s" in row else f"{'-':>10}"
    diff = f"{row['max_difference']:9.1e}" if "storm_s" in row else f"{'-':>9}"
    print(
        f"{row['n']:>6} {row['intervals_s']:11.4f} {row['point_s']:10.4f} "
        f"{row['robust_s']:10.4f} {row['core_s']:10.4f} {row['robust_over_point']:10.1f} "
        f"{row['core_over_point']:9.1f} {storm} {ratio} {diff}",
        flush=True,
    )


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table and write the JSON."""
    args = _args(argv)
    print(_HEADER, flush=True)
    document = run(args)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(document, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
