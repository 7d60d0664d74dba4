"""The MAPE-K loop over HTTP on loopback: throughput, latency, and kill-restart durability.

Rows: the in-process loop (one by one and in batches), HTTP one by one, HTTP in batches, at 17
and 200 situations (real uvicorn in a subprocess, the sync client here), under both check
contracts: ``check_every=0`` (the model is checked after every observation that changed it)
and ``check_every=1`` s (4 vessels each reporting at 1 Hz, the maritime simulator's step and
`deploy`'s default: one check per second serves the 4). At 200 situations with the cadence,
HTTP also on plain asyncio + h11 beside uvloop + httptools (`uvicorn[standard]`). Where a
batch's time goes at 200 situations with the cadence (perf_counter spans, in process): client
encoding, JSON decoding and validation, the loop's stages, SQLite, encoding the decisions,
client decoding. Then 20 SIGKILLs at random points of a 10,000-observation stream sent to
`save-odd serve` (the maritime example, properties strict enough that the loop adapts), under
both contracts: acknowledged decisions lost, duplicated, and whether the final state and
decision log equal an uninterrupted run's.

    python benchmarks/service.py            # the full run (several minutes)
    python benchmarks/service.py --quick    # smaller samples, 3 kills on 2,000 observations
    python benchmarks/service.py --compare-src OLD/src [--rounds 3] [--in-process | --restart]
    python benchmarks/service.py --compare-src OLD/src --restart --counts 8000,32000

``--compare-src`` serves the 200-situation model with the cadence from another checkout's
``src`` and from this one, alternately in the same run (HTTP one by one and in batches; the
client is this checkout's), and writes ``service-compare.json``: a before/after that machine
load affects alike. With ``--in-process`` it runs the loop itself instead (batches of 100, no
HTTP, each checkout's package in a child process) and writes
``service-compare-in-process.json``. With ``--restart`` it times opening the loop again on a
knowledge base of 2,000 and 8,000 observations (200 situations, the cadence), each checkout
alternately in a child process: ``service-compare-restart.json``.
"""

from __future__ import annotations

import json
import os
import random
import re
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from runtime import model  # benchmarks/runtime.py: the same synthetic SCG, so figures compare
from save_odd.errors import ServiceError
from save_odd.runtime import Decision, Knowledge, Observation, RuntimeConfig
from save_odd.runtime.client import SaveClient, decision_from_json, observation_json
from save_odd.scg import AugmentedSCG
from save_odd.service import LoopHost, ServiceSetup
from save_odd.service.app import parse_observations
from save_odd.service.schemas import decision_json

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "service.json"
COMPARE_OUT = OUT.with_name("service-compare.json")
SCENARIO = ROOT / "examples" / "maritime" / "scenario.yaml"
STRICT = ('P<=0.05 [ F<=120 "f1" ]', 'P<=0.05 [ F<=120 "f2" ]')
TOKEN = "benchmark-token"
TARGETS = {"batch_obs_s": 2000.0, "single_obs_s": 300.0, "p99_ms": 20.0}
BATCH = 100
VESSELS = 4
CADENCE_S = 1.0  # each vessel reports at 1 Hz; one check per second serves every vessel
STACKS = {"uvloop+httptools": ("uvloop", "httptools"), "asyncio+h11": ("asyncio", "h11")}


def setup(n: int, knowledge: Path, every: float) -> ServiceSetup:
    cands = {f"c{j}": model(n, j, 0.3) for j in range(4)}
    config = RuntimeConfig(check_every=every)
    return ServiceSetup(knowledge, model(n, 0, 0.3), config, None, cands, "c0")


def walk(n: int, count: int, start: int = 1) -> list[Observation]:
    """4 vessels reporting at 1 Hz (the same ``t``), each changing situation 20 % of the time."""
    rng = np.random.default_rng(1)
    cur = [0] * VESSELS
    out = []
    for seq in range(start, start + count):
        v = seq % VESSELS
        cur[v] = int(rng.integers(n)) if rng.random() < 0.2 else cur[v]
        t = float((seq - 1) // VESSELS)
        out.append(Observation(seq, t, v, situation=f"s{cur[v] + 1}"))
    return out


def serve_synthetic(n: int, knowledge: str, every: float, stack: str) -> None:
    """Child mode: serve the synthetic ``n``-situation model on real uvicorn, port 0."""
    import uvicorn

    from save_odd.service import create_app

    app = create_app(setup(n, Path(knowledge), every), token=TOKEN)
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM, socket.IPPROTO_TCP)  # NODELAY
    sock.bind(("127.0.0.1", 0))
    sock.listen(128)
    print(f"listening http://127.0.0.1:{sock.getsockname()[1]}", file=sys.stderr, flush=True)
    loop, http = STACKS[stack]
    config = uvicorn.Config(app, log_level="warning", access_log=False, loop=loop, http=http)
    uvicorn.Server(config).run(sockets=[sock])


class Server:
    """A served process (synthetic child or `save-odd serve`); ``url`` once it answers."""

    def __init__(self, cmd: list[str], log: Path, src: Path = ROOT / "src") -> None:
        env = {**os.environ, "SAVE_ODD_TOKEN": TOKEN, "PYTHONPATH": str(src)}
        start = log.stat().st_size if log.exists() else 0
        with log.open("ab") as fh:
            self.proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env)
        deadline = time.monotonic() + 120
        self.url = ""
        while time.monotonic() < deadline and not self.url:
            found = re.findall(r"http://127\.0\.0\.1:(\d+)", log.read_bytes()[start:].decode())
            if found:
                self.url = f"http://127.0.0.1:{found[-1]}"
            elif self.proc.poll() is not None:
                raise SystemExit(f"server exited {self.proc.returncode}: {log.read_text()}")
            else:
                time.sleep(0.05)
        with SaveClient(self.url, token=TOKEN, timeout=5) as c:
            while time.monotonic() < deadline and not c.healthy():
                time.sleep(0.05)

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=30)


def pct(lat_s: list[float]) -> dict[str, float]:
    ms = np.asarray(lat_s) * 1000.0
    return {
        "p50_ms": round(float(np.percentile(ms, 50)), 3),
        "p99_ms": round(float(np.percentile(ms, 99)), 3),
    }


def in_process(n: int, every: float, count: int, tmp: Path, size: int = 1) -> dict[str, Any]:
    """The loop behind the service, called directly: ``size`` observations a call."""
    obs = walk(n, count)
    host = LoopHost(setup(n, tmp / f"inproc{n}_{every:g}_{size}.sqlite", every))
    lat = []
    t0 = time.perf_counter()
    for i in range(0, count, size):
        t1 = time.perf_counter()
        host.observe(obs[i : i + size])
        lat.append(time.perf_counter() - t1)
    wall = time.perf_counter() - t0
    host.close()
    mode = "in-process" if size == 1 else f"in-process batch {size}"
    return {"mode": mode, "n": count, "obs_s": count / wall} | pct(lat)


@contextmanager
def timed(owner: Any, name: str, spans: dict[str, float], label: str) -> Iterator[None]:
    """Add the wall time of every call of ``owner.name`` to ``spans[label]`` (then restore it)."""
    original = getattr(owner, name)

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spans[label] = spans.get(label, 0.0) + time.perf_counter() - t

    setattr(owner, name, wrapper)
    try:
        yield
    finally:
        setattr(owner, name, original)


@contextmanager
def timed_batch_end(spans: dict[str, float]) -> Iterator[None]:
    """Time the end of every ``Knowledge.batch``: its state rows and its COMMIT."""
    original = Knowledge.batch

    @contextmanager
    def batch(self: Knowledge) -> Iterator[None]:
        with original(self):
            yield
            t = time.perf_counter()
        spans["sqlite"] = spans.get("sqlite", 0.0) + time.perf_counter() - t

    Knowledge.batch = batch  # type: ignore[method-assign]
    try:
        yield
    finally:
        Knowledge.batch = original  # type: ignore[method-assign]


def where_time_goes(n: int, every: float, count: int, tmp: Path) -> dict[str, Any]:
    """Microseconds an observation, in batches of ``BATCH``, by stage (in process, timed)."""
    spans: dict[str, float] = {}

    def span(label: str, since: float) -> float:
        now = time.perf_counter()
        spans[label] = spans.get(label, 0.0) + now - since
        return now

    def on_check(seconds: float) -> None:
        spans["loop: model check"] = spans.get("loop: model check", 0.0) + seconds

    host = LoopHost(setup(n, tmp / f"spans{n}_{every:g}.sqlite", every), on_check=on_check)
    obs = walk(n, count)
    patches: list[tuple[Any, str, str]] = [
        (AugmentedSCG, "observe", "loop: re-estimating the model"),
        (AugmentedSCG, "from_counts", "loop: re-estimating the model"),
        (Knowledge, "commit", "sqlite"),
        (Knowledge, "reject", "sqlite"),
    ]
    observe_s = 0.0
    with ExitStack() as stack:
        stack.enter_context(timed_batch_end(spans))
        for owner, name, label in patches:
            stack.enter_context(timed(owner, name, spans, label))
        for i in range(0, count, BATCH):
            t = time.perf_counter()
            body = json.dumps([observation_json(o) for o in obs[i : i + BATCH]]).encode()
            t = span("client: encoding the request", t)
            got, _ = parse_observations(body, 10_000)
            t = span("service: JSON decoding + pydantic validation", t)
            decisions = host.observe(got)
            observe_s += time.perf_counter() - t
            t = time.perf_counter()
            text = json.dumps([decision_json(d) for d in decisions], allow_nan=False)
            t = span("service: encoding the decisions", t)
            [decision_from_json(d) for d in json.loads(text)]
            span("client: decoding the decisions", t)
    host.close()
    inner = sum(v for k, v in spans.items() if k.startswith("loop: ") or k == "sqlite")
    spans["loop: the rest (monitor, counting, judging, planning, decisions)"] = observe_s - inner
    return {k: round(v / count * 1e6, 1) for k, v in spans.items()}


def over_http(
    n: int, every: float, single: int, batched: int, tmp: Path, stack: str, src: Path = ROOT / "src"
) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    obs = walk(n, single)
    db = tmp / f"http{n}_{every:g}_{stack}_{time.monotonic_ns()}.sqlite"
    cmd = [sys.executable, __file__, "--serve", str(n), str(db), str(every), stack]
    server = Server(cmd, tmp / "serve.log", src)
    try:
        with SaveClient(server.url, token=TOKEN) as client:
            lat = []
            t0 = time.perf_counter()
            for o in obs:
                t1 = time.perf_counter()
                client.observe(o)
                lat.append(time.perf_counter() - t1)
            wall = time.perf_counter() - t0
            rows.append({"mode": "http single", "n": single, "obs_s": single / wall} | pct(lat))
            more = walk(n, batched, start=single + 1)
            lat = []
            t0 = time.perf_counter()
            for i in range(0, batched, BATCH):
                t1 = time.perf_counter()
                client.observe(more[i : i + BATCH])
                lat.append(time.perf_counter() - t1)
            wall = time.perf_counter() - t0
            rows.append({"mode": f"http batch {BATCH}", "n": batched, "obs_s": batched / wall})
            rows[-1] |= pct(lat)
    finally:
        server.kill()
    for r in rows:
        r["server"] = stack
    return rows


def throughput(n: int, every: float, single: int, batched: int, tmp: Path) -> list[dict[str, Any]]:
    """In process, then over HTTP (both server stacks at 200 situations with the cadence)."""
    rows = [in_process(n, every, single, tmp), in_process(n, every, batched, tmp, BATCH)]
    stacks = list(STACKS) if n == 200 and every > 0 else ["uvloop+httptools"]
    for stack in stacks:
        rows += over_http(n, every, single, batched, tmp, stack)
    for r in rows:
        r["obs_s"] = round(r["obs_s"], 1)
        r |= {"situations": n, "check_every_s": every}
    return rows


def maritime_stream(n: int, seed: int = 5, streams: int = 8) -> list[Observation]:
    """Raw readings of several vessels; close encounters among many ships often fail."""
    rng = np.random.default_rng(seed)
    out = []
    for seq in range(1, n + 1):
        a, b = int(rng.integers(0, 4)), int(rng.integers(0, 4))
        ttc = float(rng.choice([30.0, 90.0, 400.0, 2000.0, np.inf]))
        fail = None
        if ttc < 60 and a + b >= 3 and rng.random() < 0.5:
            fail = "f1" if rng.random() < 0.5 else "f2"
        values = {"count_a": a, "count_b": b, "ttc_s": ttc}
        out.append(Observation(seq, seq * 0.25, seq % streams, values=values, failure=fail))
    return out


def kill_restart(total: int, kills: int, every: float, tmp: Path) -> dict[str, Any]:
    from save_odd.cli.serve import build_setup
    from save_odd.domain.deploy import auto_designs
    from save_odd.maritime.domain import MARITIME
    from save_odd.maritime.scenario import read_scenario

    designs = tmp / "designs"
    if not designs.is_dir():
        auto_designs(MARITIME, read_scenario(SCENARIO), designs, n_designs=2, episodes=2)
    obs = maritime_stream(total)
    ref_db = tmp / f"ref{every:g}.sqlite"
    ref = LoopHost(
        build_setup(SCENARIO, str(designs), ref_db, properties=[*STRICT], check_every=every)
    )
    expected = ref.observe(obs)
    expected_log, expected_state = ref.decisions(), ref.state()
    ref.close()
    by_seq = {d.seq: d for d in expected}
    db, log = tmp / f"killed{every:g}.sqlite", tmp / "kill.log"
    cmd = [sys.executable, "-c", "from save_odd.cli import main; main()", "serve", str(SCENARIO)]
    cmd += ["--designs", str(designs), "--knowledge", str(db), "--port", "0"]
    cmd += ["--check-every", str(every)]
    cmd += [a for p in STRICT for a in ("--property", p)]
    rng = random.Random(20)
    batches = [obs[i : i + 50] for i in range(0, total, 50)]
    kill_at = set(rng.sample(range(1, len(batches)), kills))
    acknowledged: list[Decision] = []
    killed = restarts = 0
    started = time.perf_counter()
    server = Server(cmd, log)
    client = SaveClient(server.url, token=TOKEN)
    try:
        for k, batch in enumerate(batches):
            if k in kill_at:  # SIGKILL while this batch is in flight
                threading.Timer(rng.uniform(0.0, 0.05), server.proc.kill).start()
                killed += 1
            for _ in range(5):
                try:
                    acknowledged += client.observe(batch)
                    break
                except ServiceError:
                    client.close()
                    server.kill()
                    server = Server(cmd, log)
                    restarts += 1
                    client = SaveClient(server.url, token=TOKEN)
            else:
                raise SystemExit(f"batch {k} never acknowledged")
        stored = [d.to_dict() for d in client.decisions()]
        state = client.state()
    finally:
        client.close()
        server.kill()
    fresh = [d for d in acknowledged if not d.replayed]
    lost = sum(1 for d in fresh if d.kind != "keep" and d.to_dict() not in stored)
    wrong = sum(1 for d in acknowledged if d.kind != "replay" and d != by_seq[d.seq])
    return {
        "check_every_s": every,
        "observations": total,
        "kills": killed,
        "restarts": restarts,
        "adaptations": sum(1 for d in expected if d.kind == "adapt"),
        "decisions_logged": len(expected_log),
        "acknowledged_lost": lost,
        "processed_twice": len(fresh) - len({d.seq for d in fresh}),
        "answers_differing": wrong,
        "log_equal": stored == expected_log,
        "state_equal": state == expected_state,
        "wall_s": round(time.perf_counter() - started, 1),
    }


def compare(other: Path, rounds: int) -> int:
    """HTTP at 200 situations with the cadence, served from ``other`` and from this checkout."""
    sources = {"this": ROOT / "src", "other": other.resolve()}
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as d:
        for k in range(rounds):
            for name, src in sources.items() if k % 2 == 0 else reversed(sources.items()):
                load = round(os.getloadavg()[0], 2)
                for r in over_http(200, CADENCE_S, 1000, 10_000, Path(d), "uvloop+httptools", src):
                    rows.append(r | {"src": name, "round": k, "load_1min": load})
                    print(
                        f"round {k} {name:5s} {r['mode']:15s} {r['obs_s']:8.1f} obs/s", flush=True
                    )
    modes = ("http single", f"http batch {BATCH}")
    write_comparison(COMPARE_OUT, "service-compare", sources, rows, modes)
    return 0


def write_comparison(
    path: Path,
    benchmark: str,
    sources: dict[str, Path],
    rows: list[dict[str, Any]],
    modes: tuple[str, ...] | None,
) -> None:
    """A before/after's JSON: its rows and each source's median obs/s (per mode, if given)."""
    result: dict[str, Any] = {
        "benchmark": benchmark,
        "this": str(sources["this"]),
        "other": str(sources["other"]),
        "situations": 200,
        "check_every_s": CADENCE_S,
        "cpus": os.cpu_count(),
        "rows": [r | {"obs_s": round(r["obs_s"], 1)} for r in rows],
    }
    for name in sources:
        for mode in modes or (None,):
            got = [r["obs_s"] for r in rows if r["src"] == name and mode in (None, r["mode"])]
            key = f"median_obs_s: {name}" + ("" if mode is None else f": {mode}")
            result[key] = round(float(np.median(got)), 1)
    path.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print({k: v for k, v in result.items() if k.startswith("median")})


def in_process_child(count: int, folder: Path) -> None:
    """Child mode: the in-process batch row at 200 situations with the cadence, as JSON.

    A warm-up of 400 observations first (JIT and caches), each run on a fresh knowledge base.
    """
    in_process(200, CADENCE_S, 400, folder / "warm", BATCH)
    (folder / "run").mkdir()
    print(json.dumps(in_process(200, CADENCE_S, count, folder / "run", BATCH)))


def reopen(count: int, folder: Path) -> dict[str, Any]:
    """Seconds to open the loop again on a knowledge base of ``count`` observations (cadence)."""
    db = folder / "restart.sqlite"
    obs = walk(200, count)
    host = LoopHost(setup(200, db, CADENCE_S))
    for i in range(0, count, BATCH):
        host.observe(obs[i : i + BATCH])
    host.close()
    t = time.perf_counter()
    LoopHost(setup(200, db, CADENCE_S)).close()
    return {"mode": "restart", "n": count, "reopen_s": round(time.perf_counter() - t, 3)}


def compare_restart(other: Path, rounds: int, counts: tuple[int, ...] = (2000, 8000)) -> int:
    """Reopening after ``counts`` observations on ``other``'s code and this one's, alternately."""
    sources = {"this": ROOT / "src", "other": other.resolve()}
    rows: list[dict[str, Any]] = []
    for k in range(rounds):
        for name, src in sources.items() if k % 2 == 0 else reversed(sources.items()):
            for count in counts:
                with tempfile.TemporaryDirectory() as d:
                    env = {**os.environ, "PYTHONPATH": str(src)}
                    cmd = [sys.executable, __file__, "--restart-child", str(count), d]
                    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
                    r: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
                rows.append(
                    r | {"src": name, "round": k, "load_1min": round(os.getloadavg()[0], 2)}
                )
                print(f"round {k} {name:5s} restart after {count:6d}: {r['reopen_s']:.3f} s")
    out_file = OUT.with_name("service-compare-restart.json")
    result = {
        "benchmark": "service-compare-restart",
        "sources": {k: str(v) for k, v in sources.items()},
    }
    result |= {"cpus": os.cpu_count(), "rows": rows}
    out_file.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    return 0


def compare_in_process(other: Path, rounds: int, count: int = 4000) -> int:
    """The loop in process (no HTTP) on ``other``'s code and this checkout's, alternately."""
    sources = {"this": ROOT / "src", "other": other.resolve()}
    rows: list[dict[str, Any]] = []
    for k in range(rounds):
        for name, src in sources.items() if k % 2 == 0 else reversed(sources.items()):
            with tempfile.TemporaryDirectory() as d:
                (Path(d) / "warm").mkdir()
                load = round(os.getloadavg()[0], 2)
                env = {**os.environ, "PYTHONPATH": str(src)}
                cmd = [sys.executable, __file__, "--in-process-child", str(count), d]
                out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
                r: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
            rows.append(r | {"src": name, "round": k, "load_1min": load})
            print(f"round {k} {name:5s} {r['mode']:22s} {r['obs_s']:8.1f} obs/s", flush=True)
    out_file = OUT.with_name("service-compare-in-process.json")
    write_comparison(out_file, "service-compare-in-process", sources, rows, None)
    return 0


def main() -> int:
    if sys.argv[1:2] == ["--serve"]:
        serve_synthetic(int(sys.argv[2]), sys.argv[3], float(sys.argv[4]), sys.argv[5])
        return 0
    if sys.argv[1:2] == ["--in-process-child"]:
        in_process_child(int(sys.argv[2]), Path(sys.argv[3]))
        return 0
    if sys.argv[1:2] == ["--restart-child"]:
        print(json.dumps(reopen(int(sys.argv[2]), Path(sys.argv[3]))))
        return 0
    if "--compare-src" in sys.argv:
        at = sys.argv.index("--compare-src")
        rounds = int(sys.argv[sys.argv.index("--rounds") + 1]) if "--rounds" in sys.argv else 3
        if "--in-process" in sys.argv:
            return compare_in_process(Path(sys.argv[at + 1]), rounds)
        if "--restart" in sys.argv:
            counts = (2000, 8000)
            if "--counts" in sys.argv:  # e.g. --counts 8000,32000
                counts = tuple(int(c) for c in sys.argv[sys.argv.index("--counts") + 1].split(","))
            return compare_restart(Path(sys.argv[at + 1]), rounds, counts)
        return compare(Path(sys.argv[at + 1]), rounds)
    quick = "--quick" in sys.argv
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        rows = []
        for every in (0.0, CADENCE_S):
            for n in (17, 200):
                rows += throughput(n, every, 300 if quick else 2000, 2000 if quick else 10_000, tmp)
        spans = where_time_goes(200, CADENCE_S, 2000 if quick else 10_000, tmp)
        durability = [
            kill_restart(2000 if quick else 10_000, 3 if quick else 20, every, tmp)
            for every in (0.0, CADENCE_S)
        ]
    checks = {}
    for every in (0.0, CADENCE_S):
        at200 = {
            r["mode"]: r
            for r in rows
            if r["situations"] == 200
            and r["check_every_s"] == every
            and r.get("server", "uvloop+httptools") == "uvloop+httptools"
        }
        checks[f"check_every={every:g}"] = {
            "batch_obs_s": at200[f"http batch {BATCH}"]["obs_s"] >= TARGETS["batch_obs_s"],
            "single_obs_s": at200["http single"]["obs_s"] >= TARGETS["single_obs_s"],
            "p99_ms": at200["http single"]["p99_ms"] <= TARGETS["p99_ms"],
        }
    result = {
        "benchmark": "service",
        "quick": quick,
        "cpus": os.cpu_count(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "vessels": VESSELS,
        "cadence_s": CADENCE_S,
        "rows": rows,
        "targets_at_200": TARGETS,
        "meets_targets_at_200": checks,
        "us_per_observation_at_200_cadence_batch": spans,
        "kill_restart": durability,
        "wall_s": round(time.perf_counter() - started, 1),
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print("| check_every | situations | mode | server | n | obs/s | p50 ms | p99 ms |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        cells = [r["check_every_s"], r["situations"], r["mode"], r.get("server", "")]
        cells += [r["n"], r["obs_s"], r["p50_ms"], r["p99_ms"]]
        print("| " + " | ".join(str(c) for c in cells) + " |")
    print(f"targets at 200 situations {TARGETS}: {checks}")
    print(f"µs an observation, 200 situations, check_every={CADENCE_S:g}, batches of {BATCH}:")
    for k, v in sorted(spans.items(), key=lambda kv: -kv[1]):
        print(f"  {v:8.1f}  {k}")
    for k in durability:
        print("kill-restart: " + json.dumps(k))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
