"""Model-file benchmark: UMB/DRN export of a 10^6-transition model, and one Storm run against
one run per situation on the PRISM export.

Run ``PYTHONPATH=src nice python benchmarks/formats.py`` (``--help`` for smaller runs).
Results go to ``benchmarks/results/formats.json`` and a table to stdout.

Part 1 (export): a model learnt (MLE) from sparse counts, ``--transitions`` in all; each
format is written in a fresh process, timed (wall clock of ``write_umb`` / ``write_drn``
alone), with the process's peak resident memory (model and export together, ``ru_maxrss``);
then read back by SAVE (``read_umb`` / ``read_drn``) and built by Storm
(``stormpy.build_model_from_umb`` / ``_drn``), each timed.

Part 2 (PRISM): a sparse ``--situations``-situation model exported with every situation
initial and its properties filtered over them: one parse, build and check through stormpy
(Storm's engine; no PRISM or Storm binary is installed here), against one run per situation
with that situation the only initial state (parse, build and check each time).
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
from pathlib import Path
from typing import Any

__all__ = ["main"]

PROPS = ['P<0.99 [ F<=50 "f1" ]', 'P<0.95 [ F<=50 "f2" ]']


def _args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--transitions", type=int, default=1_000_000, help="part 1 model size")
    parser.add_argument("--situations", type=int, default=1000, help="part 2 model size")
    parser.add_argument(
        "--per-situation", type=int, default=0, help="part 2: runs per situation to time (0: all)"
    )
    parser.add_argument("--skip-storm-drn", action="store_true", help="skip Storm's DRN build")
    parser.add_argument("--skip-prism", action="store_true", help="part 1 only")
    parser.add_argument("--repeats", type=int, default=1, help="part 1: exports per format")
    parser.add_argument(
        "--out", type=Path, default=Path(__file__).parent / "results" / "formats.json"
    )
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)  # kind, transitions, dir
    return parser.parse_args(argv)


def _learned(transitions: int, seed: int = 5) -> Any:
    import numpy as np
    import scipy.sparse as sp

    from save_odd.scg import AugmentedSCG

    per_row = 5
    n = transitions // per_row
    rng = np.random.default_rng(seed)
    rows = np.repeat(np.arange(n), per_row)
    # distinct successors per row: offsets from the row, so no two entries of a row coincide
    offsets = np.tile(np.arange(per_row), n) * (n // per_row + 1)
    cols = (rows + offsets + 1) % n
    cols[::per_row] = n + rng.integers(0, 2, size=n)  # one failure successor per row
    counts = sp.csr_array(
        (rng.integers(1, 40, size=rows.size).astype(float), (rows, cols)), shape=(n + 2, n + 2)
    )
    return AugmentedSCG.from_counts(
        counts, situations=[f"s{i + 1}" for i in range(n)], failures=["f1", "f2"], estimator="mle"
    )


def _child(kind: str, transitions: int, folder: Path) -> dict[str, Any]:
    """One format in this process: build the model, write it, report time and peak memory."""
    import resource

    import umbi.umb  # noqa: F401 - its import (about 1 s) is not part of the export

    from save_odd.scg.drn import write_drn
    from save_odd.scg.umb import write_umb

    scg = _learned(transitions)
    path = folder / f"model.{kind}"
    start = time.perf_counter()
    (write_umb if kind == "umb" else write_drn)(scg, path)
    seconds = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return {
        "format": kind,
        "states": scg.n_states,
        "transitions": scg.n_transitions,
        "export_s": seconds,
        "peak_rss_bytes": peak,
        "file_bytes": path.stat().st_size,
    }


def _export_part(args: argparse.Namespace) -> list[dict[str, Any]]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for kind in ("umb", "drn"):
            runs = []
            for _ in range(max(1, args.repeats)):  # each in a fresh process
                out = subprocess.run(
                    [sys.executable, __file__, "--child", kind, str(args.transitions), tmp],
                    check=True,
                    capture_output=True,
                    text=True,
                    env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
                )
                runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
            runs.sort(key=lambda r: r["export_s"])
            row = runs[len(runs) // 2]  # the median run
            row["export_s_all"] = [r["export_s"] for r in runs]
            path = folder / f"model.{kind}"
            from save_odd.scg.drn import read_drn
            from save_odd.scg.umb import read_umb

            start = time.perf_counter()
            back = (read_umb if kind == "umb" else read_drn)(path)
            row["save_import_s"] = time.perf_counter() - start
            assert back.n_states == row["states"]
            row["storm_build_s"] = None
            if kind == "umb" or not args.skip_storm_drn:
                import stormpy

                start = time.perf_counter()
                model = (
                    stormpy.build_model_from_umb(str(path))
                    if kind == "umb"
                    else stormpy.build_model_from_drn(str(path))
                )
                row["storm_build_s"] = time.perf_counter() - start
                assert model.nr_states == row["states"]
            rows.append(row)
    return rows


def _prism_part(args: argparse.Namespace) -> dict[str, Any]:
    import numpy as np
    import stormpy

    from save_odd.engine.check import check, normalise_properties
    from save_odd.engine.prism import export_prism, prism_model, prism_properties
    from save_odd.scg.labels import label_identifiers
    from save_odd.scg.synthetic import random_scg

    scg = random_scg(9, args.situations, sparse=True, successors=10)
    props = normalise_properties(PROPS)
    queries = normalise_properties([p.query() for p in props])
    native = check(scg, props)
    with tempfile.TemporaryDirectory() as tmp:
        model_path, props_path = Path(tmp) / "m.pm", Path(tmp) / "p.props"
        export_prism(scg, model_path, queries, props_path, every="storm")
        start = time.perf_counter()
        program = stormpy.parse_prism_program(str(model_path))
        parsed = stormpy.parse_properties(props_path.read_text(), program)
        model = stormpy.build_model(program)
        tables = [
            stormpy.model_checking(model, p, only_initial_states=False).get_value_vector()
            for p in parsed
        ]
        one_run = time.perf_counter() - start
        state_of = [next(iter(model.labeling.get_states(s))) for s in scg.situations]
        one_values = np.array([[t[s] for t in tables] for s in state_of])
        worst_one = float(np.max(np.abs(one_values - native.values)))
        idents = label_identifiers(scg.labels)
        plain = prism_properties(queries, idents)
        count = args.per_situation or scg.n_situations
        chosen = list(scg.situations)[:count]
        start = time.perf_counter()
        worst_each = 0.0
        for sid in chosen:
            model_path.write_text(prism_model(scg, initial=sid))
            program = stormpy.parse_prism_program(str(model_path))
            parsed = stormpy.parse_properties(plain, program)
            single = stormpy.build_model(program, parsed)
            (init,) = list(single.initial_states)
            for j, p in enumerate(parsed):
                value = stormpy.model_checking(single, p, only_initial_states=True).get_value(init)
                worst_each = max(worst_each, abs(float(value) - native.value(sid, j)))
        each = time.perf_counter() - start
    return {
        "situations": scg.n_situations,
        "transitions": scg.n_transitions,
        "properties": PROPS,
        "one_run_s": one_run,
        "per_situation_runs": count,
        "per_situation_s": each,
        "per_situation_extrapolated_s": each * scg.n_situations / count,
        "max_abs_diff_one_run_vs_native": worst_one,
        "max_abs_diff_per_situation_vs_native": worst_each,
    }


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print the table; write the JSON."""
    args = _args(argv)
    if args.child:
        kind, transitions, folder = args.child
        print(json.dumps(_child(kind, int(transitions), Path(folder))))
        return 0
    export = _export_part(args)
    prism = None if args.skip_prism else _prism_part(args)
    print(
        "| format | states | transitions | export s | peak RSS MiB | file MiB | import s "
        "| Storm build s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in export:
        storm = "-" if r["storm_build_s"] is None else f"{r['storm_build_s']:.2f}"
        print(
            f"| {r['format']} | {r['states']:,} | {r['transitions']:,} | {r['export_s']:.2f} | "
            f"{r['peak_rss_bytes'] / 2**20:.0f} | {r['file_bytes'] / 2**20:.1f} | "
            f"{r['save_import_s']:.2f} | {storm} |"
        )
    print(f"load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    if prism is not None:
        print(
            f"PRISM export, {prism['situations']} situations "
            f"({prism['transitions']:,} transitions), "
            f"Storm via stormpy: one run {prism['one_run_s']:.2f} s; one run per situation "
            f"{prism['per_situation_s']:.1f} s for {prism['per_situation_runs']} runs "
            f"({prism['per_situation_extrapolated_s']:.1f} s for all); largest difference from the "
            f"native engine {prism['max_abs_diff_one_run_vs_native']:.1e} (one run), "
            f"{prism['max_abs_diff_per_situation_vs_native']:.1e} (per situation)"
        )
    data = {
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "load_average_1min": os.getloadavg()[0],
        },
        "command": " ".join(["python", "benchmarks/formats.py", *(argv or sys.argv[1:])]),
        "export": export,
        "prism": prism,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
