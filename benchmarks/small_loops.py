"""Small loops: one compiled call against scipy's per-step products, and the 200-state check.

Two parts, side by side in one run (medians of ``--repeats``):

* products: 49 steps (a ``F<50`` property) on random CSR matrices of 7 successors a row and
  on their sparse-plus-rank-one form (the Bayes estimate's), at 30-2,000 states and 1-2
  columns, on the numba kernel and on scipy (``kernels.backend_products``); a loop whose step
  work is at most ``save_odd.engine.dispatch.ONE_CALL_STEP_WORK`` is one compiled call, and the
  dispatch runs it on numba wherever numba is loaded;
* check: ``check`` of the service benchmark's two properties on its synthetic SCG (benchmarks/
  runtime.py's ``model``) at 100-250 situations, stored dense (the layout rule) and sparse plus
  rank one (``layout="sparse"``, what the runtime keeps from ``RANK_ONE_STATES`` states);
* observe: ``observe_many`` of 4 transitions (what the service applies between two checks at
  its cadence) on the same two forms, then the check of the model it gives: the model work of
  one check cycle, the two forms timed alternately.

    python benchmarks/small_loops.py [--repeats 200]

Writes ``benchmarks/results/small-loops.json`` and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse as sp

from runtime import model  # benchmarks/runtime.py: the service benchmark's synthetic SCG
from save_odd.engine import check, dispatch, kernels
from save_odd.scg import storage
from save_odd.scg.lowrank import SparsePlusRankOne

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "small-loops.json"
PROPS = ('P<0.99 [ F<50 "f1" ]', 'P<0.95 [ F<50 "f2" ]')
STEPS = 49


def median_us(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``fn`` in microseconds, after two warm-up calls."""
    fn()
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times) * 1e6)


def matrices(n: int, seed: int = 0) -> dict[str, Any]:
    """A random row-stochastic CSR of 7 successors a row (0.9 of each row) and its rank-one form."""
    rng = np.random.default_rng(seed)
    rows = np.repeat(np.arange(n), 7)
    csr = sp.csr_array((rng.random(rows.size), (rows, rng.integers(0, n, rows.size))), (n, n))
    csr.sum_duplicates()
    csr = sp.csr_array(sp.diags_array(0.9 / np.asarray(csr.sum(axis=1)).ravel()) @ csr)
    csr.sort_indices()
    return {"csr": csr, "rank-one": SparsePlusRankOne(csr, np.full(n, 0.1 / n), np.ones(n))}


def product_rows(repeats: int) -> list[dict[str, Any]]:
    """The products part: numba (one call) against scipy, per size, form and columns."""
    dispatch.load_numba()
    rows = []
    for n in (30, 200, 2000):
        for form, matrix in matrices(n).items():
            for m in (1, 2):
                rng = np.random.default_rng(1)
                start = (rng.random((n, m)) < 0.1).astype(np.float64)
                reset = np.zeros((n, m), dtype=bool)
                work = (int(matrix.nnz) + n) * m  # the dispatch's step work

                def run(backend: str) -> Callable[[], object]:
                    return lambda: kernels.backend_products(
                        matrix,  # noqa: B023
                        start,  # noqa: B023
                        reset,  # noqa: B023
                        STEPS,
                        backend=backend,  # type: ignore[arg-type]
                    )

                fused = median_us(run("numba"), repeats)
                scipy = median_us(run("scipy"), repeats)
                rows.append(
                    {
                        "states": n,
                        "form": form,
                        "columns": m,
                        "step_work": work,
                        "one_call": work <= dispatch.ONE_CALL_STEP_WORK,
                        "fused_us": round(fused, 1),
                        "scipy_us": round(scipy, 1),
                        "scipy_over_fused": round(scipy / fused, 2),
                    }
                )
    return rows


def check_rows(repeats: int) -> list[dict[str, Any]]:
    """The check part: the synthetic SCG stored dense and sparse plus rank one."""
    rows = []
    for n in (100, 150, 200, 250):
        dense = model(n, 0, 0.3)
        sparse = model(n, 0, 0.3, layout="sparse")
        assert storage.storage_layout(sparse.matrix) == "sparse"
        gap = np.abs(np.asarray(check(dense, PROPS).values) - check(sparse, PROPS).values)
        d = median_us(lambda: check(dense, PROPS), repeats)  # noqa: B023
        s = median_us(lambda: check(sparse, PROPS), repeats)  # noqa: B023
        rows.append(
            {
                "situations": n,
                "stored_dense": dense.storage,
                "dense_us": round(d, 1),
                "rank_one_us": round(s, 1),
                "dense_over_rank_one": round(d / s, 2),
                "max_value_difference": float(gap.max()),
            }
        )
    return rows


def observe_rows(repeats: int) -> list[dict[str, Any]]:
    """The observe part: ``observe_many`` of 4 transitions, and it with the check, per form."""
    rows = []
    for n in (100, 200):
        forms = {"dense": model(n, 0, 0.3), "rank-one": model(n, 0, 0.3, layout="sparse")}
        rng = np.random.default_rng(2)
        batches = [
            [(f"s{a + 1}", f"s{b + 1}", 0.995) for a, b in rng.integers(0, n, (4, 2))]
            for _ in range(64)
        ]
        times: dict[str, dict[str, list[float]]] = {f: {"observe": [], "cycle": []} for f in forms}
        for r in range(repeats + 2):
            batch = batches[r % len(batches)]
            for form, scg in forms.items():  # alternately, so both meet the same machine
                t = time.perf_counter()
                moved = scg.observe_many(batch)
                t_observe = time.perf_counter()
                check(moved, PROPS)
                t_cycle = time.perf_counter()
                if r >= 2:  # two warm-up rounds
                    times[form]["observe"].append(t_observe - t)
                    times[form]["cycle"].append(t_cycle - t)
        med = {f: {k: float(np.median(v) * 1e6) for k, v in ts.items()} for f, ts in times.items()}
        rows.append(
            {
                "situations": n,
                "observe_dense_us": round(med["dense"]["observe"], 1),
                "observe_rank_one_us": round(med["rank-one"]["observe"], 1),
                "cycle_dense_us": round(med["dense"]["cycle"], 1),
                "cycle_rank_one_us": round(med["rank-one"]["cycle"], 1),
                "cycle_dense_over_rank_one": round(
                    med["dense"]["cycle"] / med["rank-one"]["cycle"], 2
                ),
            }
        )
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--output", type=Path, default=OUT)
    args = parser.parse_args()
    result = {
        "benchmark": "small-loops",
        "cpus": os.cpu_count(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "steps": STEPS,
        "products": product_rows(args.repeats),
        "checks": check_rows(args.repeats),
        "observe": observe_rows(args.repeats),
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print("| states | form | columns | fused µs | scipy µs | scipy / fused |")
    print("|---|---|---|---|---|---|")
    for r in result["products"]:
        print(
            f"| {r['states']} | {r['form']} | {r['columns']} | {r['fused_us']} "
            f"| {r['scipy_us']} | {r['scipy_over_fused']} |"
        )
    print("| situations | dense µs | rank-one µs | dense / rank-one | max difference |")
    print("|---|---|---|---|---|")
    for r in result["checks"]:
        print(
            f"| {r['situations']} | {r['dense_us']} | {r['rank_one_us']} "
            f"| {r['dense_over_rank_one']} | {r['max_value_difference']:.1e} |"
        )
    print(
        "| situations | observe_many dense µs | rank-one µs | with check dense µs | rank-one µs |"
    )
    print("|---|---|---|---|---|")
    for r in result["observe"]:
        print(
            f"| {r['situations']} | {r['observe_dense_us']} | {r['observe_rank_one_us']} "
            f"| {r['cycle_dense_us']} | {r['cycle_rank_one_us']} |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
