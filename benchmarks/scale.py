"""Benchmark: large ODDs, from trace files to a model on disk (issue 14's targets).

Synthetic ODDs of ``k`` attributes with ``v`` values each (6 x 7 = 117,649 situations with 2 M
trace rows; 6 x 10 = 10^6 situations with 10^7 rows). Episodes walk the grid: each step stays
or moves one attribute to a neighbouring value (13 possible successors, about 9 observed per
situation), and ends in a failure now and then. The traces are written once per seed as
Parquet (row groups of 2^20) in ``--data`` and reused.

Each measurement runs in its own Python process (so each peak is that of one stage alone):

* ``learn``: ``count_transitions`` streaming the Parquet file, then ``AugmentedSCG.from_counts``
  with ``mle``, ``bayes`` over all states (rank-one) and ``bayes`` with the ODD's support,
  then ``save`` to ``.npz``: time of each step and the peak RSS of the process;
* ``load``: ``AugmentedSCG.load`` of that ``.npz`` in a fresh process.

Imports (pandas, pyarrow, pydantic for the embedded ODD) are done and timed before each stage
(``imports_s``), so the stage times are the work itself.

* ``check``: in a fresh process, the loaded model checked against 2 properties, k = 50 (median
  of 3 after a warm-up), synthesis to 4 sinks, and Storm's check of the same model through
  our adapter (warm, median of 3) where it can hold the model explicitly; then, with numba
  loaded in that process (as in a long-lived one), the check again (median of 5).

    python benchmarks/scale.py                      # both sizes
    python benchmarks/scale.py --sizes 6x7 --estimators mle bayes-all
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SIZES = {"6x7": (6, 7, 2_000_000), "6x10": (6, 10, 10_000_000)}
ESTIMATORS = ("mle", "bayes-all", "bayes-possible")
TARGETS = {  # issue 14: learn time (s) and peak memory (GB)
    "6x7": {"learn_s": 20.0, "peak_gb": 2.0, "check_s": 0.15, "x_storm": 5.0, "synth_x": 8.0},
    "6x10": {"learn_s": 180.0, "peak_gb": 6.0, "check_s": 2.0, "synth_x": 8.0},
}
EPISODE = 200
ROW_GROUP = 1 << 20


def odd_spec(k: int, v: int, *, support: bool) -> dict[str, Any]:
    """The synthetic ODD; with ``support``, its attributes are ordered, one change a step."""
    attrs: list[dict[str, Any]] = [
        {"name": f"a{i}", "values": [f"v{j}" for j in range(v)]} for i in range(k)
    ]
    spec: dict[str, Any] = {"name": f"scale-{k}x{v}", "failures": {"f1": "", "f2": ""}}
    if support:
        for a in attrs:
            a["ordered"] = True
        spec["max_changes"] = 1
    spec["attributes"] = attrs
    return spec


def make_odd(k: int, v: int, *, support: bool = False) -> Any:
    """The ODD, with the support fields where this version's ODD spec has them."""
    from save_odd import ODD, OddSpecError

    if support:
        try:
            return ODD.from_dict(odd_spec(k, v, support=True))
        except OddSpecError:
            return None  # the ODD spec has no ordered / max_changes yet
    return ODD.from_dict(odd_spec(k, v, support=False))


def write_traces(path: Path, k: int, v: int, rows: int, seed: int) -> None:
    """Random walks on the k x v grid, written as Parquet in row groups (never all in memory)."""
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    rng = np.random.default_rng(seed)
    episodes = rows // EPISODE
    per_block = max(1, ROW_GROUP // EPISODE)
    values = [f"v{j}" for j in range(v)]
    tmp = path.with_suffix(".part")
    writer = None
    try:
        for first in range(0, episodes, per_block):
            e = min(per_block, episodes - first)
            codes = np.empty((EPISODE, e, k), dtype=np.int8)
            state = rng.integers(0, v, (e, k), dtype=np.int8)
            for t in range(EPISODE):
                codes[t] = state
                move = rng.integers(0, 2 * k + 1, e)  # 0: stay, else attribute (m-1)//2 +-1
                moving = move > 0
                attr = (move - 1) // 2
                delta = np.where(move % 2 == 1, 1, -1).astype(np.int8)
                rows_m = np.flatnonzero(moving)
                new = state[rows_m, attr[rows_m]] + delta[rows_m]
                state[rows_m, attr[rows_m]] = np.clip(new, 0, v - 1)
            codes = codes.transpose(1, 0, 2).reshape(e * EPISODE, k)
            failure = np.zeros(e * EPISODE, dtype=np.int8)
            last = np.arange(EPISODE - 1, e * EPISODE, EPISODE)
            failure[last] = rng.choice([0, 0, 1, 2], e)
            frame = pd.DataFrame(
                {
                    "episode": np.repeat(np.arange(first, first + e, dtype=np.int64), EPISODE),
                    "step": np.tile(np.arange(EPISODE, dtype=np.int64), e),
                    **{
                        f"a{i}": pd.Categorical.from_codes(codes[:, i], categories=values)
                        for i in range(k)
                    },
                    "failure": pd.Categorical.from_codes(failure - 1, categories=["f1", "f2"]),
                }
            )
            table = pa.Table.from_pandas(frame, preserve_index=False)
            if writer is None:
                writer = pq.ParquetWriter(tmp, table.schema)
            writer.write_table(table, row_group_size=ROW_GROUP)
    finally:
        if writer is not None:
            writer.close()
    tmp.replace(path)


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _import_all() -> float:
    """Import what learning and loading use, so that the stages time work, not imports."""
    t0 = time.perf_counter()
    import pandas  # noqa: F401
    import pyarrow.parquet  # noqa: F401
    import scipy.sparse  # noqa: F401

    import save_odd.odd.spec  # pydantic: an embedded ODD is parsed on load
    import save_odd.scg.formats  # noqa: F401

    return time.perf_counter() - t0


def _estimate(odd: Any, counted: Any, estimator: str, support_odd: Any) -> tuple[Any, str]:
    """The model by ``from_counts`` (a note says what was not possible in this version)."""
    from save_odd import AugmentedSCG

    kwargs: dict[str, Any] = {
        "situations": odd.situation_ids(),
        "failures": odd.failures,
        "names": odd.situation_names(),
        "odd": odd,
        "out_of_odd_rows": counted.out_of_odd_rows,
    }
    if estimator == "mle":
        kwargs["estimator"] = "mle"
    elif estimator == "bayes-all":
        kwargs.update(estimator="bayes", alpha=1.0)
    else:  # the ODD's support: ordered attributes, one change a step
        kwargs.update(estimator="bayes", alpha=1.0, prior_support="possible", odd=support_odd)
    return AugmentedSCG.from_counts(counted.counts, **kwargs), ""


def worker_learn(spec: dict[str, Any]) -> dict[str, Any]:
    """One learn measurement (runs in its own process)."""
    import scipy.sparse as sp

    from save_odd.scg import count_transitions

    k, v = spec["k"], spec["v"]
    imports_s = _import_all()
    base_mb = _peak_mb()
    t0, c0 = time.perf_counter(), time.process_time()
    odd = make_odd(k, v)
    counted = count_transitions(odd, spec["traces"])
    count_s = time.perf_counter() - t0
    out: dict[str, Any] = {
        "count_s": count_s,
        "count_cpu_s": time.process_time() - c0,
        "rows": counted.rows,
        "episodes": counted.episodes,
        "transitions": int(
            counted.counts.nnz if sp.issparse(counted.counts) else np.count_nonzero(counted.counts)
        ),
        "count_peak_mb": _peak_mb(),
        "import_mb": base_mb,
        "imports_s": imports_s,
    }
    observed = np.diff(sp.csr_array(counted.counts).indptr)[: odd.n_situations]
    out["observed_successors_mean"] = float(observed.mean())
    support_odd = make_odd(k, v, support=True) if spec["estimator"] == "bayes-possible" else None
    scg, note = _estimate(odd, counted, spec["estimator"], support_odd)
    out["learn_s"] = time.perf_counter() - t0
    out["learn_cpu_s"] = time.process_time() - c0
    out["peak_mb"] = _peak_mb()
    out["note"] = note[:200]
    if scg is not None:
        out["storage"] = scg.describe()["storage"]
        out["prior_dominated"] = len(getattr(scg, "prior_dominated", ()))
        t1 = time.perf_counter()
        scg.save(spec["npz"])
        out["save_s"] = time.perf_counter() - t1
        out["npz_mb"] = Path(spec["npz"]).stat().st_size / 2**20
    return out


def worker_load(spec: dict[str, Any]) -> dict[str, Any]:
    """Load the .npz in a fresh process."""
    from save_odd import AugmentedSCG

    load_imports_s = _import_all()
    base_mb = _peak_mb()
    t0, c0 = time.perf_counter(), time.process_time()
    scg = AugmentedSCG.load(spec["npz"])
    load_s = time.perf_counter() - t0
    return {
        "load_s": load_s,
        "load_cpu_s": time.process_time() - c0,
        "load_imports_s": load_imports_s,
        "load_peak_mb": _peak_mb(),
        "load_import_mb": base_mb,
        "states": scg.n_states,
    }


PROPERTIES = ('P<0.99 [ F<=50 "f1" ]', 'P<0.95 [ F<=50 "f2" ]')
"""The check of the targets: two bounded properties, k = 50."""


def _median_time(run: Any, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def worker_check(spec: dict[str, Any]) -> dict[str, Any]:
    """Check, synthesis and (where Storm can hold the model) Storm's check, in one process."""
    from save_odd import AugmentedSCG
    from save_odd.analysis import synthesise
    from save_odd.engine import check

    scg = AugmentedSCG.load(spec["npz"])
    check(scg, PROPERTIES)  # warm: the first call prepares the matrix and its caches
    out: dict[str, Any] = {"check_s": _median_time(lambda: check(scg, PROPERTIES), 3)}
    out["synthesis_s"] = _median_time(lambda: synthesise(scg, PROPERTIES, max_sinks=4), 1)
    out["synthesis_per_check"] = out["synthesis_s"] / out["check_s"]
    from save_odd.engine.check import normalise_properties
    from save_odd.engine.explicit import MAX_EXPLICIT_TRANSITIONS, explicit_transitions
    from save_odd.engine.storm import build_storm_model, storm_missing

    out["explicit_transitions"] = explicit_transitions(scg.matrix)
    if storm_missing() is None and out["explicit_transitions"] <= MAX_EXPLICIT_TRANSITIONS:
        props = normalise_properties(PROPERTIES)
        t0 = time.perf_counter()
        model = build_storm_model(scg, props)
        out["storm_build_s"] = time.perf_counter() - t0
        storm = np.stack([model.state_values(p) for p in props], axis=1)  # also the warm-up
        ours = check(scg, PROPERTIES).state_values
        out["max_abs_diff_vs_storm"] = float(np.abs(storm - ours).max())
        out["storm_check_s"] = _median_time(lambda: [model.state_values(p) for p in props], 3)
        out["speedup_vs_storm"] = out["storm_check_s"] / out["check_s"]
    out.update(_check_with_numba_loaded(scg, out.get("storm_check_s")))
    return out


def _check_with_numba_loaded(scg: Any, storm_s: float | None) -> dict[str, Any]:
    """The check in a process that has numba loaded (one that imported it, or whose big loops
    have run 2 x 10^9 multiply-adds on scipy): the fused kernel runs from ``NUMBA_WORK`` up
    there. Import and compile are outside the timing, as Storm's model building is outside its.
    """
    from save_odd.engine import check
    from save_odd.engine.dispatch import load_numba, strategy
    from save_odd.engine.native import prepared_matrix

    if load_numba() is None:
        return {"check_numba_note": "numba not installed"}
    t0 = time.perf_counter()
    check(scg, PROPERTIES)  # compiles or loads the cached kernel
    out: dict[str, Any] = {"numba_first_check_s": time.perf_counter() - t0}
    out["check_numba_backend"] = strategy(prepared_matrix(scg.matrix)[0], 2, 50)
    out["check_numba_s"] = _median_time(lambda: check(scg, PROPERTIES), 5)
    if storm_s is not None:
        out["speedup_vs_storm_numba"] = storm_s / out["check_numba_s"]
    return out


def run_worker(stage: str, spec: dict[str, Any]) -> dict[str, Any]:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    proc = subprocess.run(
        [sys.executable, __file__, "--worker", stage, json.dumps(spec)],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    if proc.returncode != 0:
        tail = " ".join(proc.stderr.strip().splitlines()[-1:])
        return {f"{stage}_error": tail[:300]}
    return dict(json.loads(proc.stdout.strip().splitlines()[-1]))


def _commit() -> str | None:
    """The checked-out commit the figures were measured on (None outside a git checkout)."""
    proc = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True, check=False
    )
    return proc.stdout.strip() or None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", nargs="+", default=list(SIZES), choices=list(SIZES))
    parser.add_argument("--estimators", nargs="+", default=list(ESTIMATORS), choices=ESTIMATORS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rows", type=int, default=None, help="trace rows (default: per size)")
    parser.add_argument("--data", type=Path, default=Path(tempfile.gettempdir()) / "save-odd-scale")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/scale.json")
    parser.add_argument("--worker", nargs=2, metavar=("STAGE", "SPEC"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        stage, spec = args.worker[0], json.loads(args.worker[1])
        workers = {"learn": worker_learn, "load": worker_load, "check": worker_check}
        result = workers[stage](spec)
        print(json.dumps(result))
        return

    from rich.console import Console
    from rich.table import Table

    args.data.mkdir(parents=True, exist_ok=True)
    rows_out: list[dict[str, Any]] = []
    for size in args.sizes:
        k, v, n_rows = SIZES[size]
        n_rows = args.rows or n_rows
        traces = args.data / f"traces-{size}-{n_rows}-seed{args.seed}.parquet"
        generate_s = None
        if not traces.exists():
            t0 = time.perf_counter()
            write_traces(traces, k, v, n_rows, args.seed)
            generate_s = time.perf_counter() - t0
        for estimator in args.estimators:
            npz = args.data / f"model-{size}-{estimator}.npz"
            npz.unlink(missing_ok=True)
            spec = {"k": k, "v": v, "traces": str(traces), "estimator": estimator}
            spec["npz"] = str(npz)
            row: dict[str, Any] = {"size": size, "situations": v**k, "estimator": estimator}
            row["trace_rows"] = n_rows
            row["trace_mb"] = traces.stat().st_size / 2**20
            row["generate_s"] = generate_s
            row.update(run_worker("learn", spec))
            if npz.exists():
                row.update(run_worker("load", spec))
                row.update(run_worker("check", spec))
            row["targets"] = TARGETS[size]
            rows_out.append(row)
            print(json.dumps(row), flush=True)

    tab = Table(title="scale: trace files -> model -> .npz (one process per measurement)")
    cols = ("size", "estimator", "rows", "transitions", "succ/sit", "count s", "learn s")
    cols += ("learn cpu s", "peak MB", "npz MB", "save s", "load s", "check s", "synth s")
    cols += ("synth/check", "storm s", "x storm", "check s (numba)", "x storm (numba)")
    for col in cols:
        tab.add_column(col, justify="left" if col in ("size", "estimator") else "right")

    def fmt(value: Any, spec: str = ".2f") -> str:
        return "-" if value is None else format(value, spec)

    notes = []
    for r in rows_out:
        tab.add_row(
            r["size"],
            r["estimator"],
            f"{r['trace_rows']:,}",
            fmt(r.get("transitions"), ","),
            fmt(r.get("observed_successors_mean"), ".1f"),
            fmt(r.get("count_s")),
            fmt(r.get("learn_s")),
            fmt(r.get("learn_cpu_s")),
            fmt(r.get("peak_mb"), ".0f"),
            fmt(r.get("npz_mb"), ".1f"),
            fmt(r.get("save_s")),
            fmt(r.get("load_s"), ".3f"),
            fmt(r.get("check_s")),
            fmt(r.get("synthesis_s")),
            fmt(r.get("synthesis_per_check"), ".1f"),
            fmt(r.get("storm_check_s")),
            fmt(r.get("speedup_vs_storm"), ".1f"),
            fmt(r.get("check_numba_s"), ".3f"),
            fmt(r.get("speedup_vs_storm_numba"), ".1f"),
        )
        note = r.get("note") or r.get("learn_error") or r.get("load_error") or r.get("check_error")
        if note:
            notes.append(f"{r['size']} {r['estimator']}: {note}")
    Console(width=220).print(tab)
    for note in notes:
        print(note)
    result = {
        "rows": rows_out,
        "commit": _commit(),
        "seed": args.seed,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
