"""Commands over real AIS traffic: ``ais`` and ``ais-report``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, get_args

import typer
from rich.table import Table

from save_odd.cli.app import (
    console,
    err_console,
    fail,
    print_json,
    styled,
)
from save_odd.cli.common import progress_bar
from save_odd.errors import AisError

if TYPE_CHECKING:
    import pandas as pd

    from save_odd.odd import ODD

__all__ = ["NM", "OBSERVED", "ais", "ais_report", "register", "write_table"]


NM = 1852.0


OBSERVED = ("count_a", "count_b", "ttc_s")


def _check_table_name(path: Path, option: str) -> None:
    if not path.name.lower().endswith((".parquet", ".pq", ".csv", ".csv.gz")):
        fail(f"{option} {path}: output must end in .parquet, .csv or .csv.gz")


def write_table(frame: pd.DataFrame, path: Path) -> None:
    """Write a table as Parquet (``.parquet``, ``.pq``) or else CSV."""
    if path.suffix.lower() in (".parquet", ".pq"):
        frame.to_parquet(path, index=False)
    else:
        frame.to_csv(path, index=False)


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
    from save_odd.io.atomic import atomic_outputs
    from save_odd.io.numbers import check_option
    from save_odd.maritime.ais.pipeline import ais_to_traces, read_many
    from save_odd.maritime.ais.readers import AisFormat
    from save_odd.maritime.ais.situations import SituationConfig
    from save_odd.maritime.ais.tracks import check_step
    from save_odd.odd import ODD

    allowed = ("auto", *get_args(AisFormat))
    if fmt not in allowed:
        fail(f"--format must be one of {', '.join(allowed)}; got {fmt!r}")
    check_step(step, "--step")
    check_option(range_nm, "--range-nm", gt=0)
    check_option(max_gap, "--max-gap", gt=0)
    _check_table_name(output, "--output")
    if steps_out is not None:
        _check_table_name(steps_out, "--steps-out")
    odd = ODD.from_yaml(odd_file)
    _check_odd(odd)
    chosen: Any = None if fmt == "auto" else fmt
    with atomic_outputs() as outputs:
        traces_to = outputs.file(output, parents=True)
        steps_to = None if steps_out is None else outputs.file(steps_out, parents=True)
        with progress_bar(json_out) as progress:
            task = progress.add_task(f"reading {len(inputs)} file(s)", total=len(inputs))
            raw = read_many(inputs, chosen, progress=lambda p: progress.advance(task))
            progress.update(task, description=f"{len(raw.frame):,} reports -> traces")
            result = ais_to_traces(
                raw,
                step_s=step,
                max_gap_s=max_gap,
                config=SituationConfig(perception_range_m=range_nm * NM),
            )
        write_table(result.traces, traces_to)
        if steps_to is not None:
            write_table(result.steps, steps_to)
    _print_ais(result, odd, output, json_out)


def _print_ais(result: Any, odd: ODD, output: Path, json_out: bool) -> None:
    """The summary of ``ais``: JSON, or reports kept, vessels and tracks, situations seen."""
    from save_odd.maritime.ais.report import situation_counts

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
    from save_odd.io.atomic import atomic_outputs
    from save_odd.maritime.ais.report import write_report
    from save_odd.odd import ODD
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
    with atomic_outputs() as outputs:
        files = write_report(table, grid, odd, outputs.folder(out_dir), scg=scg, properties=(prop,))
        written = [outputs.name_targets(str(f)) for f in files.files]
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
                "files": written,
                "property": prop,
                "critical": ranking,
                "message": crit.message if crit else "",
            }
        )
        return
    for f in written:
        console.print(f"wrote {f}")
    if crit is not None and crit.message:
        err_console.print(styled("critical situations not drawn:", "yellow"), crit.message)
    elif ranking:
        t = Table(title=f"most critical situations: {prop}")
        for col in ("situation", "name", "value", "criticality"):
            t.add_column(col)
        for r in ranking[:5]:
            t.add_row(
                str(r["situation"]), str(r["name"]), f"{r['value']:.4f}", f"{r['criticality']:.4f}"
            )
        console.print(t)


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("ais")(ais)
    app.command("ais-report")(ais_report)
