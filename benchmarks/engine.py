"""Engine benchmark: native all-situations check versus Storm, per-situation Storm and synthesis.

Run ``PYTHONPATH=src python benchmarks/engine.py`` (``--help`` for CI-sized runs). Every ratio
is taken from timings of the same run. Results go to ``benchmarks/results/engine.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["main"]

PROPS = ['P<0.99 [ F<=50 "f1" ]', 'P<0.95 [ F<=50 "f2" ]']
DEFAULT_SIZES = "10,50,100,200,500,1000,2000,5000"


def copy_bandwidth(megabytes: int = 256, repeats: int = 5) -> float:
    """Measured memory bandwidth in bytes/s of a large ``np.copyto`` (read + write counted)."""
    import numpy as np

    from save_odd.experiments.timing import timed

    src = np.ones(megabytes * 2**20 // 8)
    dst = np.empty_like(src)
    seconds = timed(lambda: np.copyto(dst, src), repeats, warmup=False)
    return 2 * src.nbytes / seconds


def _args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=DEFAULT_SIZES, help="comma-separated N (situations)")
    parser.add_argument("--repeats", type=int, default=5, help="runs per median (>= 5 for reports)")
    parser.add_argument("--k", type=int, default=50, help="step bound of the two properties")
    parser.add_argument("--variants", default="dense,sparse", help="dense and/or sparse")
    parser.add_argument("--successors", type=int, default=10, help="per situation, sparse variant")
    parser.add_argument(
        "--per-situation-cap",
        type=int,
        default=10,
        help="per-situation Storm runs timed before extrapolating to N",
    )
    parser.add_argument("--storm-max", type=int, default=10**9, help="skip Storm above this N")
    parser.add_argument("--no-storm", action="store_true", help="skip every Storm column")
    parser.add_argument("--no-synthesis", action="store_true", help="skip the synthesis column")
    parser.add_argument(
        "--threads", type=int, default=0, help="BLAS and sparse-kernel threads (0: defaults)"
    )
    parser.add_argument(
        "--output", type=Path, default=Path(__file__).resolve().parent / "results" / "engine.json"
    )
    return parser.parse_args(argv)


def _synthesise() -> Callable[..., Any] | None:
    try:
        from save_odd.analysis import synthesise  # type: ignore[attr-defined]
    except ImportError:
        return None
    return synthesise  # type: ignore[no-any-return]


def run_one(
    variant: str, n: int, args: argparse.Namespace, bandwidth: float, synthesise: Any
) -> dict[str, Any]:
    import numpy as np

    from save_odd.engine import check
    from save_odd.engine.check import normalise_properties
    from save_odd.engine.dispatch import reads_per_column
    from save_odd.engine.native import prepare_matrix
    from save_odd.experiments.timing import timed
    from save_odd.scg.synthetic import random_scg

    props = normalise_properties([p.replace("<=50", f"<={args.k}") for p in PROPS])
    # f2 dominates (about 0.97 within 50 steps, violating P<0.95), so synthesis has work to do.
    scg = random_scg(
        n,
        n,
        sparse=variant == "sparse",
        successors=args.successors,
        density=1.0,
        failure_rates=(0.002, 0.1),
    )
    matrix = prepare_matrix(scg.matrix)
    dense = isinstance(matrix, np.ndarray)
    nnz = int(np.count_nonzero(matrix)) if dense else int(matrix.nnz)
    check(scg, props)  # warm up (labels are cached on the model)
    native = timed(lambda: check(scg, props), args.repeats, warmup=False)
    result = check(scg, props)
    # Memory-bandwidth bound: bytes of the matrix read per product, k products.
    matrix_bytes = matrix.nbytes if dense else matrix.data.nbytes + matrix.indices.nbytes
    passes = len(props) if dense and reads_per_column(matrix, len(props)) else 1
    vectors = 2 * 8 * scg.n_states * len(props)
    bound_one_pass = args.k * (matrix_bytes + vectors) / bandwidth
    row: dict[str, Any] = {
        "variant": variant,
        "situations": n,
        "states": scg.n_states,
        "nonzeros": nnz,
        "layout": "dense" if dense else "csr",
        "native_s": native,
        "bytes_per_step": matrix_bytes + vectors,
        "matrix_passes_per_step": passes,
        "bound_s": bound_one_pass,
        "bound_as_run_s": bound_one_pass * passes,
        "native_over_bound": native / bound_one_pass,
        "violations": int(result.violated.sum()),
    }
    if not args.no_storm and n <= args.storm_max:
        from save_odd.engine.storm import build_storm_model

        start = time.perf_counter()
        model = build_storm_model(scg, props)
        row["storm_build_s"] = time.perf_counter() - start
        storm_values = np.stack([model.state_values(p) for p in props], axis=1)
        row["max_abs_diff_vs_storm"] = float(np.abs(storm_values - result.state_values).max())
        row["storm_all_s"] = timed(
            lambda: [model.state_values(p) for p in props], args.repeats, warmup=False
        )
        row["speedup_vs_storm_all"] = row["storm_all_s"] / native
        cap = min(n, args.per_situation_cap)

        def per_situation() -> None:
            for i in range(cap):
                for p in props:
                    model.initial_value(p, i)

        per = timed(per_situation, args.repeats, warmup=False) * n / cap
        row["storm_per_situation_s"] = per
        row["per_situation_extrapolated"] = cap < n
        row["per_situation_timed"] = cap
        row["speedup_vs_per_situation"] = per / native
    if synthesise is not None and not args.no_synthesis:
        row["synthesis_s"] = timed(
            lambda: synthesise(scg, props, max_sinks=4), args.repeats, warmup=False
        )
    return row


def _fmt(value: Any, scale: float = 1e3, digits: int = 2) -> str:
    if value is None:
        return "-"
    return f"{value * scale:.{digits}f}"


def print_table(rows: list[dict[str, Any]]) -> None:
    head = (
        f"{'variant':7} {'N':>5} {'nnz':>9} {'native ms':>10} {'bound ms':>9} {'nat/bnd':>7} "
        f"{'storm ms':>10} {'x storm':>8} {'per-sit s':>11} {'x per-sit':>10} {'synth ms':>9}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        per = r.get("storm_per_situation_s")
        per_text = (
            "-" if per is None else f"{per:.3f}{'*' if r['per_situation_extrapolated'] else ''}"
        )
        print(
            f"{r['variant']:7} {r['situations']:>5} {r['nonzeros']:>9} {_fmt(r['native_s']):>10} "
            f"{_fmt(r['bound_s']):>9} {r['native_over_bound']:>7.2f} "
            f"{_fmt(r.get('storm_all_s')):>10} "
            f"{_fmt(r.get('speedup_vs_storm_all'), 1, 1):>8} {per_text:>11} "
            f"{_fmt(r.get('speedup_vs_per_situation'), 1, 0):>10} {_fmt(r.get('synthesis_s')):>9}"
        )
    print("* per-situation time extrapolated from the first --per-situation-cap situations")
    print("bound = k x (matrix bytes + 2 vectors per property) / measured copy bandwidth")


def main(argv: list[str] | None = None) -> int:
    args = _args(argv)
    if args.threads:
        for var in (
            "OPENBLAS_NUM_THREADS",
            "OMP_NUM_THREADS",
            "MKL_NUM_THREADS",
            "SAVE_ODD_NUM_THREADS",
        ):
            os.environ[var] = str(args.threads)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
    import numpy as np

    bandwidth = copy_bandwidth()
    synthesise = _synthesise()
    rows = []
    for variant in args.variants.split(","):
        for n in (int(s) for s in args.sizes.split(",")):
            rows.append(run_one(variant.strip(), n, args, bandwidth, synthesise))
            print(f"  done {variant} N={n}", file=sys.stderr, flush=True)
    print_table(rows)
    print(f"copy bandwidth {bandwidth / 1e9:.2f} GB/s; load average {os.getloadavg()[0]:.2f}")
    if synthesise is None:
        print("save_odd.analysis.synthesise not found: synthesis column skipped")
    args.output.parent.mkdir(parents=True, exist_ok=True)
    report = {
        "properties": PROPS,
        "k": args.k,
        "repeats": args.repeats,
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "load_average": os.getloadavg(),
            "copy_bandwidth_bytes_per_s": bandwidth,
            "threads": args.threads or "default",
        },
        "rows": rows,
    }
    args.output.write_text(json.dumps(report, indent=2) + "\n")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
