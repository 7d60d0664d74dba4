"""CLI commands for real traffic: ``ais`` (AIS files to traces) and ``ais-report`` (figures)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, get_args

import pandas as pd
import typer
from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from save_odd.cli.app import app, console, err_console, fail, print_json
from save_odd.errors import AisError
from save_odd.maritime.ais.readers import AisFormat
from save_odd.odd import ODD

__all__ = ["ais", "ais_report"]

NM = 1852.0
OBSERVED = ("count_a", "count_b", "ttc_s")


def _write_table(frame: pd.DataFrame, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() in (".parquet", ".pq"):
        frame.to_parquet(path, index=False)
    elif path.name.lower().endswith((".csv", ".csv.gz")):
        frame.to_csv(path, index=False)
    else:
        fail(f"{path}: output must end in .parquet, .csv or .csv.gz")


def _read_table(path: Path) -> pd.DataFrame:
    from save_odd.scg import read_traces

    return read_traces(path)


def _check_odd(odd: ODD) -> None:
    observed = {a.bins.observe for a in odd.attributes if a.bins is not None}
    missing = [c for c in OBSERVED if c not in observed]
    if missing or not {"f1", "f2"} <= set(odd.failures):
        fail(
            f"ODD {odd.name!r} does not fit AIS traces: it must bin {list(OBSERVED)} "
            f"(missing {missing}) and declare failures f1, f2 (has {list(odd.failures)})"
        )


@app.command("ais")
def ais(
    inputs: Annotated[
        list[Path],
        typer.Argument(
            help="AIS files: MarineCadastre or DMA CSV (gzip or not), or NMEA sentences."
        ),
    ],
    odd_file: Annotated[Path, typer.Option("--odd", help="ODD specification (YAML).")],
    output: Annotated[Path, typer.Option("-o", "--output", help="Traces (.parquet or .csv).")],
    step: Annotated[float, typer.Option(help="Resampling step, seconds.")] = 60.0,
    fmt: Annotated[
        str, typer.Option("--format", help="auto, marinecadastre, dma or nmea.")
    ] = "auto",
    range_nm: Annotated[float, typer.Option(help="Perception range, nautical miles.")] = 2.0,
    max_gap: Annotated[float, typer.Option(help="Silence (s) that splits a track.")] = 600.0,
    steps_out: Annotated[
        Path | None,
        typer.Option(help="Also write every vessel's resampled positions (for the track map)."),
    ] = None,
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable summary.")] = False,
) -> None:
    """Turn AIS position reports into traces of ODD situations and close-quarters failures."""
    from save_odd.maritime.ais.pipeline import ais_to_traces, read_many
    from save_odd.maritime.ais.report import situation_counts
    from save_odd.maritime.ais.situations import SituationConfig
    from save_odd.maritime.ais.tracks import check_step

    allowed = ("auto", *get_args(AisFormat))
    if fmt not in allowed:
        fail(f"--format must be one of {', '.join(allowed)}; got {fmt!r}")
    if not step > 0 or not range_nm > 0 or not max_gap > 0:
        fail("--step, --range-nm and --max-gap must be > 0")
    check_step(step, "--step")
    odd = ODD.from_yaml(odd_file)
    _check_odd(odd)
    chosen: Any = None if fmt == "auto" else fmt
    with Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        BarColumn(),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
        disable=json_out,
    ) as progress:
        task = progress.add_task(f"reading {len(inputs)} file(s)", total=len(inputs))
        raw = read_many(inputs, chosen, progress=lambda p: progress.advance(task))
        progress.update(task, description=f"{len(raw.frame):,} reports -> traces")
        result = ais_to_traces(
            raw,
            step_s=step,
            max_gap_s=max_gap,
            config=SituationConfig(perception_range_m=range_nm * NM),
        )
    _write_table(result.traces, output)
    if steps_out is not None:
        _write_table(result.steps, steps_out)
    seen = situation_counts(result.traces, odd)
    summary = {
        "output": str(output),
        **result.summary(),
        "situations_seen": int((seen["rows"].to_numpy()[:-1] > 0).sum()),
        "out_of_odd_rows": int(seen["rows"].iloc[-1]),
    }
    if json_out:
        print_json(summary)
        return
    c = result.cleaning
    console.print(
        f"{c.read:,} reports read, {c.kept:,} kept ({c.dropped:,} dropped: "
        + ", ".join(f"{k} {v:,}" for k, v in c.as_dict().items() if k not in ("read", "kept") and v)
        + ")"
    )
    console.print(
        f"{summary['vessels']:,} vessels ({result.types.a:,} type A, {result.types.b:,} type B, "
        f"{result.types.unknown:,} unknown type), {summary['tracks']:,} tracks; "
        f"{summary['own_ship_tracks']:,} own-ship tracks -> {summary['episodes']:,} episodes, "
        f"{summary['rows']:,} rows, failures f1 {summary['failures']['f1']:,}, "
        f"f2 {summary['failures']['f2']:,}"
    )
    console.print(
        f"{summary['situations_seen']} of {len(odd.situations)} situations seen, "
        f"{summary['out_of_odd_rows']:,} rows out of the ODD -> {output}"
    )


@app.command("ais-report")
def ais_report(
    traces: Annotated[Path, typer.Argument(help="Traces written by `save-odd ais`.")],
    odd_file: Annotated[Path, typer.Option("--odd", help="ODD specification (YAML).")],
    out_dir: Annotated[Path, typer.Option("-o", "--output", help="Folder for the figures.")],
    scg_file: Annotated[
        Path | None,
        typer.Option("--scg", help="A learned SCG (JSON); learned from the traces if not given."),
    ] = None,
    steps: Annotated[
        Path | None,
        typer.Option(
            help="Resampled positions (`ais --steps-out`) to draw every vessel on the map."
        ),
    ] = None,
    prop: Annotated[
        str, typer.Option("--property", help="Property checked per situation.")
    ] = 'P<=0.1 [ F<=10 ("f1" | "f2") ]',
    json_out: Annotated[bool, typer.Option("--json", help="Machine-readable summary.")] = False,
) -> None:
    """Figures: track map, situation distribution, critical situations, row support."""
    from save_odd.maritime.ais.report import write_report
    from save_odd.scg import AugmentedSCG, load_any

    odd = ODD.from_yaml(odd_file)
    table = _read_table(traces)
    missing = [
        c
        for c in ("episode", "step", *OBSERVED, "failure", "track", "lat", "lon")
        if c not in table.columns
    ]
    if missing:
        raise AisError(f"{traces}: not AIS traces, missing columns {missing}")
    grid = _read_table(steps) if steps is not None else None
    scg = load_any(scg_file) if scg_file is not None else AugmentedSCG.from_traces(odd, table)
    files = write_report(table, grid, odd, out_dir, scg=scg, properties=(prop,))
    crit = files.criticality
    ranking = (
        []
        if crit is None
        else [
            {"situation": s, "name": n, "value": v, "criticality": c} for s, n, v, c in crit.ranking
        ]
    )
    if json_out:
        print_json(
            {
                "files": [str(f) for f in files.files],
                "property": prop,
                "critical": ranking,
                "message": crit.message if crit else "",
            }
        )
        return
    for f in files.files:
        console.print(f"wrote {f}")
    if crit is not None and crit.message:
        err_console.print(f"[yellow]critical situations not drawn:[/] {crit.message}")
    elif ranking:
        t = Table(title=f"most critical situations: {prop}")
        for col in ("situation", "name", "value", "criticality"):
            t.add_column(col)
        for r in ranking[:5]:
            t.add_row(
                str(r["situation"]), str(r["name"]), f"{r['value']:.4f}", f"{r['criticality']:.4f}"
            )
        console.print(t)
