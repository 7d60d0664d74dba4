"""Commands over real AIS traffic: ``ais``, ``ais-report`` and ``calibrate``."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, get_args

import typer

from save_odd.cli.app import (
    console,
    err_console,
    fail,
    print_json,
    styled,
    table,
)
from save_odd.cli.common import JsonSummaryOpt, progress_bar
from save_odd.errors import AisError

if TYPE_CHECKING:
    import pandas as pd

    from save_odd.odd import ODD

__all__ = [
    "NM",
    "OBSERVED",
    "ais",
    "ais_report",
    "calibrate",
    "parse_area",
    "register",
    "write_table",
]


OddOpt = Annotated[Path, typer.Option("--odd", help="ODD specification (YAML).")]
StepOpt = Annotated[float, typer.Option(help="Resampling step, seconds.")]
FormatOpt = Annotated[str, typer.Option("--format", help="auto, marinecadastre, dma or nmea.")]
RangeOpt = Annotated[float, typer.Option(help="Perception range, nautical miles.")]
MaxGapOpt = Annotated[float, typer.Option(help="Silence (s) that splits a track.")]
"""The AIS commands' shared options (``ais``, ``ais-report``, ``calibrate``), declared once."""

BaseScenarioOpt = Annotated[
    Path | None,
    typer.Option(
        "--scenario", help="Base scenario (MASS, behaviour, properties kept); default built in."
    ),
]
RegimesOpt = Annotated[
    int,
    typer.Option(
        min=1,
        max=2,
        help="Traffic regimes: 2 a calm and a crowded sea (default), 1 one homogeneous sea.",
    ),
]
VerdictFigureOpt = Annotated[
    Path | None,
    typer.Option(help="Also plot occupancy and verdicts per situation, AIS beside simulator."),
]
"""``calibrate``'s options that need more than a line."""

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
    odd_file: OddOpt,
    output: Annotated[Path, typer.Option("-o", "--output", help="Traces (.parquet or .csv).")],
    step: StepOpt = 60.0,
    fmt: FormatOpt = "auto",
    range_nm: RangeOpt = 2.0,
    max_gap: MaxGapOpt = 600.0,
    steps_out: Annotated[
        Path | None,
        typer.Option(help="Also write every vessel's resampled positions (for the track map)."),
    ] = None,
    json_out: JsonSummaryOpt = False,
) -> None:
    """Turn AIS position reports into traces of ODD situations and close-quarters failures."""
    from save_odd.io.atomic import atomic_outputs
    from save_odd.odd import ODD

    _check_pipeline_options(fmt, step, range_nm, max_gap)
    _check_table_name(output, "--output")
    if steps_out is not None:
        _check_table_name(steps_out, "--steps-out")
    odd = ODD.from_yaml(odd_file)
    _check_odd(odd)
    with atomic_outputs() as outputs:
        traces_to = outputs.file(output, parents=True)
        steps_to = None if steps_out is None else outputs.file(steps_out, parents=True)
        with progress_bar(json_out) as progress:
            task = progress.add_task(f"reading {len(inputs)} file(s)", total=len(inputs))
            _, result = _ais_traces(inputs, fmt, (step, max_gap, range_nm), progress, task)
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
    odd_file: OddOpt,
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
    json_out: JsonSummaryOpt = False,
) -> None:
    """Figures: track map, situation distribution, critical situations, row support."""
    from save_odd.io.atomic import atomic_outputs
    from save_odd.maritime.ais.report import write_report
    from save_odd.odd import ODD
    from save_odd.scg import AugmentedSCG, load_any

    odd = ODD.from_yaml(odd_file)
    frame = _read_table(traces)
    missing = [
        c
        for c in ("episode", "step", *OBSERVED, "failure", "track", "lat", "lon")
        if c not in frame.columns
    ]
    if missing:
        raise AisError(f"{traces}: not AIS traces, missing columns {missing}")
    grid = _read_table(steps) if steps is not None else None
    scg = load_any(scg_file) if scg_file is not None else AugmentedSCG.from_traces(odd, frame)
    with atomic_outputs() as outputs:
        files = write_report(frame, grid, odd, outputs.folder(out_dir), scg=scg, properties=(prop,))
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
        columns = ("situation", "name", "value", "criticality")
        t = table(f"most critical situations: {prop}", columns)
        for r in ranking[:5]:
            t.add_row(
                str(r["situation"]), str(r["name"]), f"{r['value']:.4f}", f"{r['criticality']:.4f}"
            )
        console.print(t)


def parse_area(text: str) -> tuple[float, float, float, float]:
    """``LAT_MIN,LAT_MAX,LON_MIN,LON_MAX`` (degrees) as four numbers, checked."""
    import math

    parts = text.split(",")
    try:
        box = tuple(float(p) for p in parts)
    except ValueError:
        box = ()
    if len(box) != 4 or not all(math.isfinite(v) for v in box):
        fail(f"--area {text!r}: expected LAT_MIN,LAT_MAX,LON_MIN,LON_MAX in degrees")
    lat0, lat1, lon0, lon1 = box
    if not (-90 <= lat0 < lat1 <= 90 and -180 <= lon0 < lon1 <= 180):
        fail(
            f"--area {text!r}: needs -90 <= LAT_MIN < LAT_MAX <= 90 and "
            "-180 <= LON_MIN < LON_MAX <= 180"
        )
    return lat0, lat1, lon0, lon1


def calibrate(
    inputs: Annotated[
        list[Path], typer.Argument(help="AIS files (as for `save-odd ais`) of one area.")
    ],
    odd_file: OddOpt,
    output: Annotated[Path, typer.Option("-o", "--output", help="Calibrated scenario (YAML).")],
    scenario_file: BaseScenarioOpt = None,
    area: Annotated[
        str | None,
        typer.Option(help="Only reports inside LAT_MIN,LAT_MAX,LON_MIN,LON_MAX (degrees)."),
    ] = None,
    episodes: Annotated[
        int, typer.Option(min=1, max=10_000, help="Simulated episodes per comparison.")
    ] = 100,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the bootstrap, split and runs.")] = 0,
    holdout: Annotated[
        float, typer.Option(help="Share of own-ship vessels held out of the fit (0: none).")
    ] = 0.0,
    regimes: RegimesOpt = 2,
    figure: VerdictFigureOpt = None,
    step: StepOpt = 60.0,
    fmt: FormatOpt = "auto",
    range_nm: RangeOpt = 2.0,
    max_gap: MaxGapOpt = 600.0,
    json_out: JsonSummaryOpt = False,
) -> None:
    """Fit the maritime scenario's traffic to real AIS and compare situation occupancies.

    With the scenario's properties, also the verdicts per situation of an SCG learnt from the
    AIS traces beside one learnt from the calibrated simulator, on the AIS clock.
    """
    import os

    from save_odd.io.atomic import atomic_outputs
    from save_odd.maritime.ais.calibrate import split_by_vessel
    from save_odd.maritime.ais.calibrated_scenario import default_base, scenario_yaml
    from save_odd.maritime.ais.verdicts import plot_verdicts
    from save_odd.maritime.scenario import read_scenario
    from save_odd.odd import ODD

    _check_calibrate_options(fmt, step, range_nm, max_gap, holdout, (output, figure), area)
    odd = ODD.from_yaml(odd_file)
    _check_odd(odd)
    base = default_base() if scenario_file is None else read_scenario(scenario_file)
    with progress_bar(json_out) as progress:
        task = progress.add_task(f"reading {len(inputs)} file(s)", total=len(inputs))
        raw, result = _ais_traces(inputs, fmt, (step, max_gap, range_nm), progress, task, area=area)
        fit, held = split_by_vessel(result.traces, holdout, seed=seed)
        if not len(fit):
            raise AisError(f"{inputs[0]}: no moving own ship in the reports to calibrate from")
        run = _fit_and_compare(
            (fit, held, result),
            odd,
            base,
            os.path.relpath(odd_file.resolve(), output.resolve().parent),
            (episodes, seed, regimes),
            lambda text: progress.update(task, description=text),
        )
    header = _calibration_header(raw, inputs, run.cal)
    with atomic_outputs() as outputs:
        outputs.file(output, parents=True).write_text(
            scenario_yaml(run.scenario, header=header), encoding="utf-8"
        )
        if figure is not None and run.verdicts is not None:
            plot_verdicts(run.verdicts, outputs.file(figure, parents=True))
    summary = _calibration_summary(run, output, (episodes, seed, holdout))
    if json_out:
        print_json(summary)
    else:
        _print_calibration(run, summary["tv"], output)


@dataclass(frozen=True)
class _Calibration:
    """What ``calibrate`` found: the estimates, the scenario, occupancies and verdicts."""

    cal: Any
    scenario: Any
    occ: dict[str, Any]
    verdicts: Any


def _fit_and_compare(
    traces: tuple[Any, Any, Any],
    odd: ODD,
    base: Any,
    odd_ref: str,
    run: tuple[int, int, int],
    say: Callable[[str], None],
) -> _Calibration:
    """Estimate the traffic from the fitted traces, build the scenario, compare it with AIS.

    ``traces`` is ``(fit, held_out, pipeline result)``; ``run`` is ``(episodes, seed,
    regimes)``; ``say`` names each stage for the progress bar.
    """
    from save_odd.maritime.ais.calibrate import estimate
    from save_odd.maritime.ais.calibrated_scenario import calibrated_scenario
    from save_odd.maritime.ais.occupancy import occupancy
    from save_odd.maritime.ais.verdicts import compare_verdicts

    fit, held, result = traces
    episodes, seed, regimes = run
    say("estimating")
    cal = estimate(
        fit,
        result.steps,
        odd,
        range_m=result.config.perception_range_m,
        step_s=result.step_s,
        seed=seed,
        regimes=regimes,
    )
    scenario = calibrated_scenario(base, cal, odd=odd_ref)
    say(f"simulating {episodes} episodes twice")
    simulated = _simulated(scenario, episodes, seed)
    occ = {
        "ais": occupancy(fit, odd),
        "base": occupancy(_simulated(base, episodes, seed), odd),
        "calibrated": occupancy(simulated, odd),
    }
    if len(held):
        occ["ais_held_out"] = occupancy(held, odd)
    verdicts = None
    if scenario.properties:
        say("checking both SCGs per situation")
        verdicts = compare_verdicts(
            odd,
            fit,
            simulated,
            scenario.properties,
            ais_step_s=result.step_s,
            sim_step_s=scenario.time_step_s,
        )
    return _Calibration(cal, scenario, occ, verdicts)


def _check_calibrate_options(
    fmt: str,
    step: float,
    range_nm: float,
    max_gap: float,
    holdout: float,
    outputs: tuple[Path, Path | None],
    area: str | None,
) -> None:
    """One line for the first of ``calibrate``'s options out of range, before any file is read.

    ``outputs`` is ``(--output, --figure)``.
    """
    from save_odd.io.numbers import check_option

    _check_pipeline_options(fmt, step, range_nm, max_gap)
    check_option(holdout, "--holdout", ge=0, lt=1)
    output, figure = outputs
    if output.suffix.lower() not in (".yaml", ".yml"):
        fail(f"--output {output}: the scenario must end in .yaml or .yml")
    if area is not None:
        parse_area(area)
    if figure is not None and figure.suffix.lower() != ".png":
        fail(f"--figure {figure}: the plot must end in .png")


def _check_pipeline_options(fmt: str, step: float, range_nm: float, max_gap: float) -> None:
    """One line for the first AIS pipeline option (``ais``, ``calibrate``) out of range."""
    from save_odd.io.numbers import check_option
    from save_odd.maritime.ais.readers import AisFormat
    from save_odd.maritime.ais.tracks import check_step

    allowed = ("auto", *get_args(AisFormat))
    if fmt not in allowed:
        fail(f"--format must be one of {', '.join(allowed)}; got {fmt!r}")
    check_step(step, "--step")
    check_option(range_nm, "--range-nm", gt=0)
    check_option(max_gap, "--max-gap", gt=0)


def _ais_traces(
    inputs: list[Path],
    fmt: Any,
    sampling: tuple[float, float, float],
    progress: Any,
    task: Any,
    *,
    area: str | None = None,
) -> tuple[Any, Any]:
    """``(reports, traces)`` of ``inputs`` (only reports inside ``--area`` when one is given).

    ``fmt`` is ``--format`` (``auto``: by content); ``sampling`` is ``(step_s, max_gap_s,
    range_nm)``; the progress task advances per file.
    """
    from save_odd.maritime.ais.pipeline import ais_to_traces, read_many
    from save_odd.maritime.ais.readers import RawReports
    from save_odd.maritime.ais.situations import SituationConfig

    chosen = None if fmt == "auto" else fmt
    raw = read_many(inputs, chosen, progress=lambda p: progress.advance(task))
    if area is not None:
        box = parse_area(area)
        f = raw.frame
        inside = f["lat"].between(box[0], box[1]) & f["lon"].between(box[2], box[3])
        if not inside.any():
            raise AisError(f"--area {area}: none of the {len(f):,} AIS reports lies inside it")
        raw = RawReports(f.loc[inside].reset_index(drop=True), raw.undecodable, raw.skipped)
    progress.update(task, description=f"{len(raw.frame):,} reports -> traces")
    step, max_gap, range_nm = sampling
    config = SituationConfig(perception_range_m=range_nm * NM)
    return raw, ais_to_traces(raw, step_s=step, max_gap_s=max_gap, config=config)


def _calibration_header(raw: Any, inputs: list[Path], cal: Any) -> str:
    """The comment at the top of a calibrated scenario: where it came from."""
    return (
        f"Calibrated by save-odd calibrate from {len(raw.frame):,} AIS reports "
        f"({', '.join(p.name for p in inputs)}), {cal.rows:,} own-ship rows of "
        f"{cal.own_vessels:,} vessels.\nFitted Poisson means in range "
        f"{cal.range_m:g} m: A {cal.types['A'].intensity.value:.3f}, "
        f"B {cal.types['B'].intensity.value:.3f}."
        + "".join(
            f"\nRegime {k + 1}: share {r.share.value:.3f}, Poisson means in range "
            f"A {r.intensity['A'].value:.3f}, B {r.intensity['B'].value:.3f}."
            for k, r in enumerate(cal.regimes or ())
        )
    )


def _simulated(scenario: Any, episodes: int, seed: int) -> Any:
    """Traces of ``episodes`` simulated episodes of ``scenario`` (no perturbation, 1,1,1)."""
    from save_odd.maritime.controller import ControllerDesign
    from save_odd.maritime.traces import simulate_traces

    return simulate_traces(
        scenario.without_perturbations(),
        ControllerDesign(1.0, 1.0, 1.0),
        episodes=episodes,
        seed=seed,
    )


def _calibration_summary(
    run: _Calibration, output: Path, settings: tuple[int, int, float]
) -> dict[str, Any]:
    """``calibrate``'s JSON summary; ``settings`` is ``(episodes, seed, holdout)``."""
    from save_odd.maritime.ais.occupancy import occupancy_distance

    episodes, seed, holdout = settings
    occ, scenario = run.occ, run.scenario
    return {
        "output": str(output),
        "scenario": {
            "world_m": scenario.world_m,
            "perception_m": scenario.mass.perception_m,
            "counts": {k: v.count for k, v in scenario.vessels.items()},
            "regimes": [r.model_dump(mode="json") for r in scenario.regimes],
            "max_speed_ms": {k: list(v.max_speed_ms) for k, v in scenario.vessels.items()},
        },
        "estimates": run.cal.as_dict(),
        "episodes": episodes,
        "seed": seed,
        "holdout": holdout,
        "occupancy": {k: v.as_dict() for k, v in occ.items()},
        "tv": {
            f"{sim}_vs_{data}": occupancy_distance(occ[data], occ[sim]).as_dict()
            for sim in ("base", "calibrated")
            for data in ("ais", "ais_held_out")
            if data in occ
        },
        "verdicts": None if run.verdicts is None else run.verdicts.as_dict(),
    }


def _print_calibration(run: _Calibration, tv: dict[str, Any], output: Path) -> None:
    """``calibrate``'s summary for a person: estimates, scenario, TV distances, verdicts."""
    _print_estimates(run.cal, run.scenario)
    scenario = run.scenario
    console.print(
        f"world {scenario.world_m:,.0f} m, perception {scenario.mass.perception_m:,.0f} m "
        f"-> {output}"
    )
    for key, d in tv.items():
        inside = "n/a" if d["in_odd"] is None else f"{d['in_odd']:.3f}"
        every = "n/a" if d["with_out_of_odd"] is None else f"{d['with_out_of_odd']:.3f}"
        console.print(f"TV {key}: {inside} in the ODD, {every} with out-of-ODD rows")
    if run.verdicts is not None:
        _print_verdicts(run.verdicts)


def _print_estimates(cal: Any, scenario: Any) -> None:
    """The fitted traffic per vessel type and regime, and the counts the scenario took."""
    for name, t in cal.types.items():
        speed = "no underway vessel" if t.speed_kn is None else f"speed {t.speed_kn.value:.1f} kn"
        console.print(
            f"type {name}: {t.mean_in_range.value:.2f} in range on average "
            f"({t.density_per_km2.value:.4f}/km²), fitted Poisson mean {t.intensity.value:.3f} "
            f"[{t.intensity.low:.3f}, {t.intensity.high:.3f}], {speed} -> "
            f"{scenario.vessels[name].count} vessels"
        )
    for k, r in enumerate(cal.regimes or ()):
        means = ", ".join(
            f"{t} {i.value:.3f} [{i.low:.3f}, {i.high:.3f}]" for t, i in r.intensity.items()
        )
        console.print(
            f"regime {k + 1}: share {r.share.value:.3f} [{r.share.low:.3f}, {r.share.high:.3f}]"
            f", Poisson means in range {means}"
        )
    for g in scenario.regimes:
        counts = ", ".join(f"{t} {n:g}" for t, n in g.counts.items())
        console.print(f"-> {g.share:.1%} of episodes with vessels {counts}")
    if cal.regimes_tv is not None:
        console.print(
            f"density bins' TV: {cal.homogeneous_tv:.3f} for one sea, "
            f"{cal.regimes_tv:.3f} for two regimes"
        )


def _print_verdicts(verdicts: Any) -> None:
    """How many situations' verdicts agree, AIS beside simulator, and each that does not."""
    agree, total = verdicts.agreement
    console.print(
        f"verdicts per situation on {verdicts.step_s:g} s steps "
        f"({'; '.join(verdicts.properties)}): {agree} of {total} agree where both sides "
        "have rows"
    )
    for s in verdicts.situations:
        for prop, (a, b), (va, vb) in zip(verdicts.properties, s.values, s.violated, strict=True):
            if va != vb:
                seen = "" if s.rows[1] else " (no simulated row)"
                console.print(
                    f"  {s.situation} {prop}: AIS {a:.3f}{' violated' if va else ''}, "
                    f"simulator {b:.3f}{' violated' if vb else ''}{seen}"
                )


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    app.command("ais")(ais)
    app.command("ais-report")(ais_report)
    app.command("calibrate")(calibrate)
