"""Benchmark: how fast the command line starts, beside ``python -c "import numpy"``.

Each command runs ``--repeats`` times in a fresh process, interleaved (one of each per round, so
a slow phase of the machine hits every command alike); the table gives the median wall time
and the peak memory (max RSS, from ``os.wait4``) per command. Prints a table and writes JSON.

    python benchmarks/startup.py --repeats 15
    python benchmarks/startup.py --compare-src /path/to/old/checkout/src   # before/after, one run

With ``--compare-src`` every command also runs against that source tree (``PYTHONPATH``), in the
same rounds, so the before/after ratio comes from one run.

Python caches compiled modules (``__pycache__``) as it does for any user, in a temporary
``PYTHONPYCACHEPREFIX`` written by the warm-up run, even where the environment sets
``PYTHONDONTWRITEBYTECODE`` (this sandbox does: every start then compiles the package's ~40
modules again, about 0.15-0.25 s); ``--no-bytecode-cache`` measures that condition instead.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"save-odd --help": 0.3, "save-odd check (17 situations)": 0.5}
"""The newcomer issue's targets, in seconds on this machine."""


def child_env(
    base: dict[str, str], pycache: Path | None, pythonpath: Path | None = None
) -> dict[str, str]:
    """The environment of a measured process: a bytecode cache in ``pycache`` (None: none)."""
    env = {
        k: v for k, v in base.items() if k not in ("PYTHONDONTWRITEBYTECODE", "PYTHONPYCACHEPREFIX")
    }
    if pycache is None:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    else:
        env["PYTHONPYCACHEPREFIX"] = str(pycache)
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    return env


def sub(folder: Path | None, name: str) -> Path | None:
    """``folder / name``, or None without a folder."""
    return None if folder is None else folder / name


def run_once(argv: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """Wall seconds and peak RSS (MB) of one fresh process."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    seconds = time.perf_counter() - start
    code = os.waitstatus_to_exitcode(status)
    if code not in (0, 1):  # check exits 1 when a property is violated
        raise SystemExit(f"{' '.join(argv)} exited {code}")
    return seconds, usage.ru_maxrss / 1024


def commit_of(folder: Path) -> str | None:
    """The commit checked out where ``folder`` lies (None outside a git work tree)."""
    out = subprocess.run(
        ["git", "-C", str(folder), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
    )
    return out.stdout.strip() or None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/startup.json")
    parser.add_argument("--compare-src", type=Path, help="another checkout's src/ (before)")
    parser.add_argument(
        "--no-bytecode-cache",
        action="store_true",
        help="compile every module at every start (PYTHONDONTWRITEBYTECODE=1)",
    )
    args = parser.parse_args()

    exe = shutil.which("save-odd", path=str(Path(sys.executable).parent)) or "save-odd"
    with tempfile.TemporaryDirectory() as tmp:
        pycache = None if args.no_bytecode_cache else Path(tmp) / "pycache"
        base = dict(os.environ)
        variants: dict[str, dict[str, str]] = {"": child_env(base, pycache)}
        if args.compare_src is not None:  # one cache a tree: their modules share paths
            variants = {
                "now: ": child_env(base, sub(pycache, "now"), ROOT / "src"),
                "before: ": child_env(base, sub(pycache, "before"), args.compare_src.resolve()),
            }
        scg_path = Path(tmp) / "scg17.json"
        # made in a child, so this process stays small: a forked child's peak RSS counts the
        # parent's pages until it execs
        subprocess.run(
            [
                sys.executable,
                "-c",
                "import sys; from save_odd.scg.synthetic import random_scg; "
                "from save_odd.scg import write_json; write_json(random_scg(0, 17), sys.argv[1])",
                str(scg_path),
            ],
            check=True,
        )
        commands = {
            'python -c "import numpy"': [sys.executable, "-c", "import numpy"],
            'python -c "import save_odd"': [sys.executable, "-c", "import save_odd"],
            "save-odd --help": [exe, "--help"],
            "save-odd check (17 situations)": [
                exe,
                "check",
                str(scg_path),
                "-p",
                'P<0.99 [ F<=50 "f1" ]',
                "-p",
                'P<0.95 [ F<=50 "f2" ]',
            ],
        }
        baseline = 'python -c "import numpy"'  # the same whatever the source tree: run once
        runs = {
            (name if name == baseline else prefix + name, tuple(argv)): env
            for name, argv in commands.items()
            for prefix, env in variants.items()
        }
        samples: dict[str, list[tuple[float, float]]] = {k: [] for k, _ in runs}
        for (_, argv), env in runs.items():  # warm the page cache (and write the bytecode) once
            run_once(list(argv), env)
        for _ in range(args.repeats):
            for (name, argv), env in runs.items():
                samples[name].append(run_once(list(argv), env))

    rows = []
    for name, runs in samples.items():
        secs = [s for s, _ in runs]
        rows.append(
            {
                "command": name,
                "median_s": statistics.median(secs),
                "min_s": min(secs),
                "max_s": max(secs),
                "peak_rss_mb": max(m for _, m in runs),
                "target_s": TARGETS.get(name.removeprefix("now: ")),
            }
        )
    cache = "no bytecode cache" if args.no_bytecode_cache else "bytecode cached"
    table = Table(
        title=f"start-up, median of {args.repeats} fresh processes (interleaved, {cache})"
    )
    for col in ("command", "median s", "min s", "max s", "peak RSS MB", "target s"):
        table.add_column(col, justify="right" if col != "command" else "left")
    for r in rows:
        table.add_row(
            r["command"],
            f"{r['median_s']:.3f}",
            f"{r['min_s']:.3f}",
            f"{r['max_s']:.3f}",
            f"{r['peak_rss_mb']:.0f}",
            "-" if r["target_s"] is None else f"{r['target_s']:.1f}",
        )
    Console().print(table)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {
                "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
                "repeats": args.repeats,
                "bytecode_cache": not args.no_bytecode_cache,
                "compare_src": None if args.compare_src is None else str(args.compare_src),
                "compare_commit": None if args.compare_src is None else commit_of(args.compare_src),
                "rows": rows,
            },
            indent=2,
        )
        + "\n"
    )


if __name__ == "__main__":
    main()
