"""CLI commands ``monitor`` (live AIS to situations and decisions) and ``ais-replay``."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import IO, TYPE_CHECKING, Annotated, Any

import typer

from save_odd.cli.app import console, err_console, fail, print_json
from save_odd.cli.common import JsonSummaryOpt
from save_odd.io.numbers import check_option

if TYPE_CHECKING:
    from save_odd.maritime.ais.sinks import DecisionSink
    from save_odd.odd import ODD

__all__ = ["ais_replay", "monitor", "register"]

NM = 1852.0


_NmeaOpt = Annotated[
    str, typer.Option("--nmea", help="tcp://HOST:PORT, udp://HOST:PORT or an NMEA file.")
]
_LagOpt = Annotated[
    float | None,
    typer.Option(
        help="Seconds the stream must be past a step before it is classified "
        "(default: --max-gap + 2 steps, which classifies as `save-odd ais` offline)."
    ),
]
_ServeOpt = Annotated[
    str | None,
    typer.Option(
        "--serve",
        help="Feed a running SAVE service at this URL (token: SAVE_ODD_TOKEN or --token-file).",
    ),
]
_TokenFileOpt = Annotated[
    Path | None, typer.Option("--token-file", help="File holding the service token.")
]
_KnowledgeOpt = Annotated[
    Path | None,
    typer.Option("--knowledge", help="Feed a MAPE-K loop in process on this knowledge base."),
]
_ScgOpt = Annotated[
    Path | None,
    typer.Option(
        "--scg",
        help="Design-time SCG the in-process loop starts from (e.g. `save-odd learn` on "
        "`save-odd ais` traces; default: no counts, learnt from the stream).",
    ),
]
_TimeoutOpt = Annotated[
    float,
    typer.Option(help="Seconds of silence that count as a lost connection (UDP: the end)."),
]


def monitor(
    nmea: _NmeaOpt,
    mmsi: Annotated[int, typer.Option("--mmsi", help="MMSI of the own ship.")],
    odd_file: Annotated[Path, typer.Option("--odd", help="ODD specification (YAML).")],
    step: Annotated[float, typer.Option(help="Time step, seconds (as `save-odd ais`).")] = 60.0,
    lag: _LagOpt = None,
    range_nm: Annotated[float, typer.Option(help="Perception range, nautical miles.")] = 2.0,
    max_gap: Annotated[float, typer.Option(help="Silence (s) that splits a track.")] = 600.0,
    serve: _ServeOpt = None,
    token_file: _TokenFileOpt = None,
    knowledge: _KnowledgeOpt = None,
    scg_file: _ScgOpt = None,
    prop: Annotated[
        list[str] | None,
        typer.Option("--property", help="PCTL property of the loop (repeatable)."),
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="One JSON line per classified step.")
    ] = None,
    retries: Annotated[int, typer.Option(help="TCP reconnections in a row before giving up.")] = 5,
    timeout: _TimeoutOpt = 60.0,
    json_out: JsonSummaryOpt = False,
) -> None:
    """Classify the own ship's situation live from an AIS stream and feed the MAPE-K loop."""
    from save_odd.maritime.ais.live import LiveConfig, LiveTracker, track_lines
    from save_odd.maritime.ais.situations import SituationConfig
    from save_odd.maritime.ais.streams import Backoff, parse_source, source_lines
    from save_odd.odd import ODD

    if serve is not None and knowledge is not None:
        fail("give --serve or --knowledge, not both")
    if (scg_file is not None or prop) and knowledge is None:
        fail("--scg and --property set up the in-process loop: they need --knowledge")
    _check_stream_options(range_nm, max_gap, retries, timeout, lag, out)
    source = parse_source(nmea)
    odd = ODD.from_yaml(odd_file)
    config = LiveConfig(
        own_mmsi=mmsi,
        step_s=step,
        lag_s=lag,
        max_gap_s=max_gap,
        situation=SituationConfig(perception_range_m=range_nm * NM),
    )
    tracker = LiveTracker(config, odd)
    sink = _open_sink(serve, token_file, knowledge, scg_file, prop, odd)
    reconnections = 0

    def reconnect(attempt: int, why: str) -> None:
        nonlocal reconnections
        reconnections += 1
        err_console.print(f"{source.text}: {why}; reconnecting (attempt {attempt})", soft_wrap=True)

    started = time.perf_counter()
    lines = source_lines(
        source, backoff=Backoff(retries=retries, timeout_s=timeout), on_reconnect=reconnect
    )
    kinds = _follow(track_lines(lines, tracker), sink, out, show=not json_out and out is None)
    summary = {
        "source": source.text,
        "mmsi": mmsi,
        **tracker.counts.as_dict(),
        "reconnections": reconnections,
        "decisions": kinds,
        "wall_s": round(time.perf_counter() - started, 3),
        "out": None if out is None else str(out),
    }
    if json_out:
        print_json(summary)
        return
    c = tracker.counts
    err_console.print(
        f"{c.lines:,} messages ({c.positions:,} positions, {c.garbage:,} undecodable "
        f"of which {c.bad_checksum:,} with a bad checksum, "
        f"{c.other:,} other), {reconnections} reconnection(s); {c.steps:,} steps of "
        f"{mmsi} classified ({c.out_of_odd:,} out of the ODD, {c.failures:,} failures)"
        + (f" -> {out}" if out is not None else ""),
        soft_wrap=True,
    )


def _check_stream_options(
    range_nm: float, max_gap: float, retries: int, timeout: float, lag: float | None, out: Any
) -> None:
    """One line for the first of ``monitor``'s stream options that is out of range."""
    check_option(range_nm, "--range-nm", gt=0)
    check_option(max_gap, "--max-gap", gt=0)
    check_option(retries, "--retries", ge=0, integer=True)
    check_option(timeout, "--timeout", gt=0)
    if lag is not None:
        check_option(lag, "--lag", ge=0)
    if out is not None and out.suffix.lower() not in (".jsonl", ".json", ".ndjson"):
        fail(f"--out {out}: output must end in .jsonl")


def _follow(
    rows: Any, sink: DecisionSink | None, out: Path | None, *, show: bool
) -> dict[str, int]:
    """Feed every classified step to ``sink``, write its JSON line to ``out``, print it (``show``).

    Returns:
        How many decisions of each kind the sink made. The file and the sink are closed
        whatever happens.
    """
    from save_odd.maritime.ais.sinks import observation_of

    kinds: dict[str, int] = {}
    writer: IO[str] | None = None
    try:
        if out is not None:
            out.parent.mkdir(parents=True, exist_ok=True)
            writer = out.open("w", encoding="utf-8", buffering=1)
        for row in rows:
            decision: dict[str, Any] | None = None
            if sink is not None and not row.continues:
                got = sink.observe([observation_of(row)])
                decision = got[0].to_dict() if got else None
                if decision is not None:
                    kinds[decision["kind"]] = kinds.get(decision["kind"], 0) + 1
            if writer is not None:
                writer.write(json.dumps(row.to_dict() | {"decision": decision}) + "\n")
            if show:
                console.print(_line(row, decision))
    finally:
        if writer is not None:
            writer.close()
        close = getattr(sink, "close", None)
        if callable(close):
            close()
    return kinds


def _line(row: Any, decision: dict[str, Any] | None) -> str:
    where = row.situation + " " + row.name if row.situation else "out of ODD: " + row.reason
    fail_text = f" {row.failure}" if row.failure else ""
    verdict = "" if decision is None else f" -> {decision['kind']}"
    return f"{row.to_dict()['time']} {row.mmsi} {where}{fail_text}{verdict}"


def _open_sink(
    serve: str | None,
    token_file: Path | None,
    knowledge: Path | None,
    scg_file: Path | None,
    prop: list[str] | None,
    odd: ODD,
) -> DecisionSink | None:
    from save_odd.maritime.ais.sinks import LoopSink, ServiceSink, read_token

    if serve is not None:
        return ServiceSink(serve, token=read_token(dict(os.environ), token_file))
    if knowledge is None:
        return None
    from save_odd.scg import load_any

    model = load_any(scg_file) if scg_file is not None else None
    return LoopSink(knowledge, odd, model=model, properties=prop)


def ais_replay(
    input_file: Annotated[
        Path, typer.Argument(help="Recorded AIS: MarineCadastre or DMA CSV, or NMEA.")
    ],
    tcp: Annotated[int, typer.Option("--tcp", help="Port on 127.0.0.1 (0: any free one).")],
    speed: Annotated[
        float, typer.Option(help="Recorded seconds per second (0: as fast as read).")
    ] = 60.0,
    max_pause: Annotated[
        float, typer.Option(help="Longest wait between two lines, wall seconds.")
    ] = 5.0,
    wait: Annotated[
        float | None,
        typer.Option(help="Give up when no client connects for this long, seconds."),
    ] = None,
    json_out: JsonSummaryOpt = False,
) -> None:
    """Replay a recorded AIS file as NMEA over TCP on loopback, paced by its timestamps."""
    from save_odd.maritime.ais.replay import ReplayServer, replay_lines

    check_option(tcp, "--tcp", ge=0, le=65535, integer=True)
    check_option(speed, "--speed", ge=0)
    check_option(max_pause, "--max-pause", ge=0)
    if wait is not None:
        check_option(wait, "--wait", gt=0)
    # listen first: a monitor started at the same time connects while the file is encoded
    server = ReplayServer([], port=tcp, speed=speed, max_pause_s=max_pause, accept_timeout_s=wait)
    try:
        lines, unsent = replay_lines(input_file)
    except BaseException:
        server.stop()
        raise
    server.lines = lines
    err_console.print(
        f"replaying {len(lines):,} NMEA lines of {input_file} on tcp://127.0.0.1:{server.port} "
        f"at {speed:g}x",
        soft_wrap=True,
    )
    started = time.perf_counter()
    try:
        server.serve()
    finally:
        server.stop()
    summary = {
        "input": str(input_file),
        "port": server.port,
        "lines": len(lines),
        "sent": server.sent,
        "unsent_reports": unsent,
        "connections": server.connections,
        "finished": server.finished,
        "wall_s": round(time.perf_counter() - started, 3),
    }
    if json_out:
        print_json(summary)
    else:
        console.print(
            f"sent {server.sent:,} of {len(lines):,} lines to {server.connections} "
            f"connection(s) in {summary['wall_s']:g} s"
        )
    if not server.finished:
        fail(
            f"replay stopped after {server.sent:,} of {len(lines):,} lines: no client "
            f"connected within --wait {wait:g} s"
            if wait is not None
            else f"replay stopped after {server.sent:,} of {len(lines):,} lines"
        )


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("monitor")(monitor)
    app.command("ais-replay")(ais_replay)
