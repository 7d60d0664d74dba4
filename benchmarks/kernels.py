"""Kernel benchmark: the fused products against a plain scipy loop and the engine's old loop.

Run ``PYTHONPATH=src python benchmarks/kernels.py`` (``--help`` for smaller runs). Sparse
part, two shapes: random CSR matrices with about 9 successors per row in uniformly random
columns (no locality: every gather may miss the caches), and the walk on a 6-attribute ODD grid
(the shape of a learned SCG: 13 neighbours a row, near in the grid order); N = 10^4, 117,651
and 10^6 states, m = 1, 2, 4, 8 columns, k = 50 steps; side by side in one run, per (N, m):
the fused kernel
(``save_odd.engine.kernels``, numba), a plain scipy ``M @ Y`` loop, and
``save_odd.engine.native.held_products`` as it ran before the kernels (the stacked scipy
strategy), with the memory-bandwidth bound (bytes read per step times k over the measured
copy bandwidth). Dense part: N = 1000, two properties: every property in one pass against
one gemv per property, and Storm's check alone. Check part: ``check`` of two properties on
the 117,651 and 10^6 state models, and Storm's check alone where asked. Also the first-call
cost of numba (import, cold and warm on-disk cache, each in a fresh process). Results go to
``benchmarks/results/kernels.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
from engine import copy_bandwidth  # benchmarks/engine.py: the same bandwidth measurement

__all__ = ["main"]

ROOT = Path(__file__).resolve().parents[1]
PROPS = ['P<0.99 [ F<=50 "f1" ]', 'P<0.95 [ F<=50 "f2" ]']


def _args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10000,117651,1000000", help="CSR states")
    parser.add_argument("--columns", default="1,2,4,8", help="value columns m")
    parser.add_argument("--k", type=int, default=50, help="steps")
    parser.add_argument("--successors", type=int, default=9, help="per row (random shape)")
    parser.add_argument(
        "--shapes",
        default="random,grid",
        help="random: uniform columns; grid: a walk on a 6-attribute ODD grid (N rounded to v^6)",
    )
    parser.add_argument("--repeats", type=int, default=5, help="runs per median")
    parser.add_argument("--dense", type=int, default=1000, help="dense N (0: skip)")
    parser.add_argument("--check-sizes", default="117649,1000000", help="situations (or '')")
    parser.add_argument("--storm-max", type=int, default=200_000, help="Storm up to this N")
    parser.add_argument("--no-first-call", action="store_true", help="skip the JIT costs")
    parser.add_argument("--output", type=Path, default=ROOT / "benchmarks/results/kernels.json")
    return parser.parse_args(argv)


def timed(fn: Callable[[], object], repeats: int) -> dict[str, float]:
    """Median and minimum wall time of ``repeats`` calls after one untimed call."""
    import statistics

    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return {"median": statistics.median(times), "min": min(times)}


def random_csr(n: int, successors: int, seed: int = 0) -> Any:
    """A row-stochastic CSR matrix with ``successors`` random columns per row (int32 indices)."""
    import numpy as np
    import scipy.sparse as sp

    rng = np.random.default_rng(seed)
    cols = rng.integers(0, n, size=(n, successors), dtype=np.int64)
    cols.sort(axis=1)
    vals = rng.random((n, successors)) + 0.01
    vals /= vals.sum(axis=1, keepdims=True)
    indptr = np.arange(0, n * successors + 1, successors, dtype=np.int64)
    matrix = sp.csr_array((vals.ravel(), cols.ravel(), indptr), shape=(n, n))
    matrix.sum_duplicates()  # repeated columns merge (a few per row at most)
    return matrix


def grid_csr(n: int, attributes: int = 6, seed: int = 0) -> Any:
    """A learned-SCG-shaped CSR matrix: the walk on an ODD grid of ``attributes`` attributes.

    ``v = round(n ** (1 / attributes))`` values each (N = v^attributes: 117,649 for 117,651,
    10^6 for 10^6); each row stays or moves one attribute to a neighbouring value (up to
    ``2 * attributes + 1`` successors, as ``benchmarks/scale.py``'s traces and the ODD support
    of ordered attributes give), with random weights.
    """
    import numpy as np
    import scipy.sparse as sp

    v = max(2, round(n ** (1 / attributes)))
    size = v**attributes
    rng = np.random.default_rng(seed)
    index = np.arange(size)
    rows, cols = [index], [index]
    for a in range(attributes):
        stride = v**a
        digit = (index // stride) % v
        for step in (-1, 1):
            ok = (digit + step >= 0) & (digit + step < v)
            rows.append(index[ok])
            cols.append(index[ok] + step * stride)
    r, c = np.concatenate(rows), np.concatenate(cols)
    matrix = sp.csr_array((rng.random(r.size) + 0.01, (r, c)), shape=(size, size))
    matrix = sp.csr_array(sp.diags_array(1.0 / np.asarray(matrix.sum(axis=1)).ravel()) @ matrix)
    matrix.sort_indices()
    matrix.indices = matrix.indices.astype(np.int32)
    matrix.indptr = matrix.indptr.astype(np.int32)
    return matrix


def scg_of(situations: int, successors: int, seed: int = 0) -> Any:
    """An augmented SCG: ``situations`` situations, ``successors`` each, rates to f1 and f2."""
    import numpy as np
    import scipy.sparse as sp

    from save_odd.scg import AugmentedSCG

    rng = np.random.default_rng(seed)
    n = situations
    rates = np.stack([rng.uniform(0.001, 0.003, n), rng.uniform(0.05, 0.15, n)], axis=1)
    vals = rng.random((n, successors)) + 0.01
    vals *= ((1.0 - rates.sum(axis=1)) / vals.sum(axis=1))[:, None]
    rows = np.concatenate([np.repeat(np.arange(n), successors + 2), [n, n + 1]])
    cols = np.concatenate(
        [
            np.concatenate(
                [rng.integers(0, n, size=(n, successors)), np.tile([n, n + 1], (n, 1))], axis=1
            ).ravel(),
            [n, n + 1],
        ]
    )
    data = np.concatenate(
        [np.concatenate([vals, rates], axis=1).ravel(), [1.0, 1.0]],
    )
    matrix = sp.csr_array((data, (rows, cols)), shape=(n + 2, n + 2))
    states = [f"s{i}" for i in range(n)] + ["f1", "f2"]
    return AugmentedSCG.from_matrix(matrix, states=states, failures=["f1", "f2"])


@contextmanager
def without_kernels() -> Iterator[None]:
    """native.held_products without the fused kernel: its own loops for CSR and dense."""
    from save_odd.engine import dispatch

    original = dispatch.fused
    dispatch.fused = lambda matrix, m, steps: False  # type: ignore[assignment]
    try:
        yield
    finally:
        dispatch.fused = original  # type: ignore[assignment]


@contextmanager
def one_pass_dense() -> Iterator[None]:
    """The dense one-pass kernel (``gemm``) from two columns up, where dispatch picks gemv."""
    import numpy as np

    from save_odd.engine import dispatch

    original = dispatch.strategy

    def dense_first(matrix: Any, m: int, steps: int) -> Any:
        if isinstance(matrix, np.ndarray) and m >= 2:
            return "gemm"
        return original(matrix, m, steps)

    dispatch.strategy = dense_first  # type: ignore[assignment]
    try:
        yield
    finally:
        dispatch.strategy = original  # type: ignore[assignment]


def sparse_rows(args: argparse.Namespace, bandwidth: float) -> list[dict[str, Any]]:
    import numpy as np

    from save_odd.engine import kernels, native

    rows = []
    sizes = [int(s) for s in args.sizes.split(",") if s]
    for shape, n_asked in ((h, n) for h in args.shapes.split(",") if h for n in sizes):
        matrix = grid_csr(n_asked) if shape == "grid" else random_csr(n_asked, args.successors)
        n = matrix.shape[0]
        rng = np.random.default_rng(1)
        for m in (int(s) for s in args.columns.split(",")):
            start = (rng.random((n, m)) < 0.01).astype(np.float64)
            reset = np.zeros((n, m), dtype=bool)
            k = args.k

            def plain(matrix: Any = matrix, start: Any = start, k: int = k) -> Any:
                x = start
                for _ in range(k):
                    x = matrix @ x
                return x

            def fused(matrix: Any = matrix, start: Any = start, reset: Any = reset) -> Any:
                return kernels.backend_products(matrix, start, reset, args.k, backend="numba")

            def old(matrix: Any = matrix, start: Any = start, reset: Any = reset) -> Any:
                with without_kernels():
                    return native.held_products(matrix, start, reset, args.k)

            fused_t = timed(fused, args.repeats)
            plain_t = timed(plain, args.repeats)
            old_t = timed(old, args.repeats)
            diff = float(np.abs(fused() - plain()).max())
            matrix_bytes = matrix.data.nbytes + matrix.indices.nbytes + matrix.indptr.nbytes
            step_bytes = matrix_bytes + 2 * 8 * n * m  # the matrix, x read and y written
            bound = k * step_bytes / bandwidth
            rows.append(
                {
                    "shape": shape,
                    "states": n,
                    "nonzeros": int(matrix.nnz),
                    "columns": m,
                    "k": k,
                    "fused_s": fused_t,
                    "plain_scipy_s": plain_t,
                    "native_before_s": old_t,
                    "bytes_per_step": step_bytes,
                    "bound_s": bound,
                    "fused_over_bound": fused_t["median"] / bound,
                    "within_2x_of_bound": fused_t["median"] <= 2 * bound,
                    "speedup_vs_plain": plain_t["median"] / fused_t["median"],
                    "speedup_vs_native_before": old_t["median"] / fused_t["median"],
                    "max_abs_diff_vs_plain": diff,
                }
            )
            print(f"  sparse {shape} N={n} m={m} done", file=sys.stderr, flush=True)
    return rows


def dense_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    import numpy as np

    from save_odd.engine import check
    from save_odd.engine.check import normalise_properties
    from save_odd.scg.synthetic import random_scg

    if not args.dense:
        return []
    props = normalise_properties([p.replace("<=50", f"<={args.k}") for p in PROPS])
    scg = random_scg(args.dense, args.dense, density=1.0, failure_rates=(0.002, 0.1))
    with one_pass_dense():
        one_pass = timed(lambda: check(scg, props), args.repeats)
        before = check(scg, props).state_values
    per_property = timed(lambda: check(scg, props), args.repeats)  # the engine's choice
    values = check(scg, props).state_values
    row: dict[str, Any] = {
        "situations": args.dense,
        "properties": len(props),
        "one_pass_check_s": one_pass,
        "per_property_gemv_check_s": per_property,
        "speedup_one_pass": per_property["median"] / one_pass["median"],
        "max_abs_diff": float(np.abs(values - before).max()),
    }
    try:
        from save_odd.engine.storm import build_storm_model

        model = build_storm_model(scg, props)
    except ImportError:
        return [row]
    storm = timed(lambda: [model.state_values(p) for p in props], args.repeats)
    storm_values = np.stack([model.state_values(p) for p in props], axis=1)
    row["storm_check_alone_s"] = storm
    row["speedup_vs_storm"] = storm["median"] / per_property["median"]  # the engine's check
    row["speedup_vs_storm_min"] = storm["min"] / per_property["min"]
    row["speedup_vs_storm_one_pass"] = storm["median"] / one_pass["median"]
    row["max_abs_diff_vs_storm"] = float(np.abs(storm_values - values).max())
    return [row]


def check_rows(args: argparse.Namespace) -> list[dict[str, Any]]:
    import numpy as np

    from save_odd.engine import check
    from save_odd.engine.check import normalise_properties

    props = normalise_properties([p.replace("<=50", f"<={args.k}") for p in PROPS])
    rows = []
    for n in (int(s) for s in args.check_sizes.split(",") if s):
        scg = scg_of(n, args.successors)
        fused = timed(lambda scg=scg: check(scg, props), args.repeats)
        with without_kernels():
            before = timed(lambda scg=scg: check(scg, props), args.repeats)
            old_values = check(scg, props).state_values
        values = check(scg, props).state_values
        row: dict[str, Any] = {
            "situations": n,
            "states": scg.n_states,
            "transitions": int(scg.matrix.nnz),
            "check_s": fused,
            "check_before_s": before,
            "max_abs_diff_vs_before": float(np.abs(values - old_values).max()),
        }
        if n <= args.storm_max:
            try:
                from save_odd.engine.storm import build_storm_model

                model = build_storm_model(scg, props)
            except ImportError:
                model = None
            if model is not None:
                storm = timed(lambda m=model: [m.state_values(p) for p in props], args.repeats)
                storm_values = np.stack([model.state_values(p) for p in props], axis=1)
                row["storm_check_alone_s"] = storm
                row["speedup_vs_storm"] = storm["median"] / fused["median"]
                row["max_abs_diff_vs_storm"] = float(np.abs(storm_values - values).max())
        rows.append(row)
        print(f"  check N={n} done", file=sys.stderr, flush=True)
    return rows


FIRST_CALL = """
import time
t = time.perf_counter()
import numba
t_import = time.perf_counter() - t
import numpy as np
import scipy.sparse as sp
from save_odd.engine import kernels
m = sp.random_array((1000, 1000), density=0.01, format="csr", rng=0)
x = np.ones((1000, 2)); r = np.zeros((1000, 2), bool)
t = time.perf_counter()
kernels.backend_products(m, x, r, 5, backend="numba")
print(t_import, time.perf_counter() - t)
"""


def first_call() -> dict[str, float]:
    """Seconds to import numba and for the first kernel call, cold and warm cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(ROOT / "src")}
        out = {}
        for name in ("cold", "warm"):
            run = subprocess.run(
                [sys.executable, "-c", FIRST_CALL],
                capture_output=True,
                text=True,
                check=True,
                env=env,
            )
            t_import, t_call = (float(v) for v in run.stdout.split())
            out["import_numba_s"] = t_import
            out[f"first_call_{name}_cache_s"] = t_call
    return out


def print_tables(report: dict[str, Any]) -> None:
    head = (
        f"{'shape':>6} {'N':>8} {'nnz':>9} {'m':>2} {'fused ms':>9} {'scipy ms':>9} "
        f"{'before ms':>10} {'bound ms':>9} {'x bound':>7} {'<=2x':>5} {'x scipy':>7} "
        f"{'x before':>8}"
    )
    print(head)
    print("-" * len(head))
    for r in report["sparse"]:
        print(
            f"{r.get('shape', 'random'):>6} {r['states']:>8} {r['nonzeros']:>9} {r['columns']:>2} "
            f"{r['fused_s']['median'] * 1e3:>9.1f} {r['plain_scipy_s']['median'] * 1e3:>9.1f} "
            f"{r['native_before_s']['median'] * 1e3:>10.1f} {r['bound_s'] * 1e3:>9.1f} "
            f"{r['fused_over_bound']:>7.2f} {'yes' if r['within_2x_of_bound'] else 'no':>5} "
            f"{r['speedup_vs_plain']:>7.2f} {r['speedup_vs_native_before']:>8.2f}"
        )
    for r in report["dense"]:
        storm = r.get("storm_check_alone_s", {}).get("median")
        print(
            f"dense N={r['situations']} {r['properties']} props: one pass "
            f"{r['one_pass_check_s']['median'] * 1e3:.2f} ms, per-property gemv "
            f"{r['per_property_gemv_check_s']['median'] * 1e3:.2f} ms "
            f"({r['speedup_one_pass']:.2f}x)"
            + (
                f", Storm {storm * 1e3:.2f} ms: the engine (gemv) "
                f"{r['speedup_vs_storm']:.1f}x Storm "
                f"(one pass {r['speedup_vs_storm_one_pass']:.1f}x)"
                if storm
                else ""
            )
        )
    for r in report["check"]:
        storm = r.get("storm_check_alone_s", {}).get("median")
        print(
            f"check {r['situations']} situations ({r['transitions']} transitions): "
            f"{r['check_s']['median']:.3f} s (before {r['check_before_s']['median']:.3f} s)"
            + (f", Storm alone {storm:.3f} s = {r['speedup_vs_storm']:.1f}x" if storm else "")
        )
    if report.get("first_call"):
        print("first call: " + ", ".join(f"{k} {v:.2f}" for k, v in report["first_call"].items()))
    print(
        f"copy bandwidth {report['machine']['copy_bandwidth_bytes_per_s'] / 1e9:.2f} GB/s; "
        f"load average before/after {report['machine']['load_average_before'][0]:.2f}/"
        f"{report['machine']['load_average_after'][0]:.2f}"
    )
    print("bound = k x (CSR bytes + x read + y written per step) / measured copy bandwidth")


def _threading_layer(numba: Any) -> str | None:
    """numba's threading layer, or None where no parallel kernel ran (or no numba)."""
    if numba is None:
        return None
    try:
        return str(numba.threading_layer())
    except ValueError:  # "Threading layer is not initialized": no sparse rows were run
        return None


def main(argv: list[str] | None = None) -> int:
    args = _args(argv)
    import numpy as np

    from save_odd.engine import dispatch, kernels

    load_before = os.getloadavg()
    first = {} if args.no_first_call else first_call()
    bandwidth = copy_bandwidth()
    kernels.backend_products(random_csr(2000, 3), np.ones((2000, 1)), np.zeros((2000, 1), bool), 1)
    report: dict[str, Any] = {
        "k": args.k,
        "repeats": args.repeats,
        "first_call": first,
        "sparse": sparse_rows(args, bandwidth),
        "dense": dense_rows(args),
        "check": check_rows(args),
    }
    numba = dispatch.load_numba()
    report["machine"] = {
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "kernel_threads": dispatch.thread_cap(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": getattr(numba, "__version__", None),
        "threading_layer": _threading_layer(numba),
        "copy_bandwidth_bytes_per_s": bandwidth,
        "load_average_before": load_before,
        "load_average_after": os.getloadavg(),
    }
    print_tables(report)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
