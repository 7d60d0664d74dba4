"""A report from any run folder: the experiment, design and deploy files found in it."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from save_odd.analysis import data_needed, explain
from save_odd.domain.defaults import PAPER_PROPERTIES as DEFAULT_PROPERTIES
from save_odd.domain.defaults import REPORT_FILE
from save_odd.engine import CheckResult, check
from save_odd.engine.robust import robust_check
from save_odd.errors import ExperimentError
from save_odd.io.bounded import open_regular
from save_odd.io.json_input import read_json_file
from save_odd.report.campaign import config_table, rq2_section, single_run_lead, sweep_section
from save_odd.report.checks import read_png, validate_run_file
from save_odd.report.figures import (
    criticality_heatmap,
    png_bytes,
    rq1_figure,
    rq3_figure,
    scg_graph,
)
from save_odd.report.html import Figure, Section, Table, write_html
from save_odd.report.trial import trial_section
from save_odd.scg import AugmentedSCG, load_any

__all__ = ["DEFAULT_PROPERTIES", "build_report", "collect_sections"]

"""The paper's requirements, used for SCG files when the run names none."""


def _load(path: Path) -> Any:
    """A run folder's JSON file: bounded in size and depth (one line when it is not JSON)."""
    return read_json_file(path, what="run file", error=ExperimentError)


def _read(path: Path) -> Any:
    """A run folder's JSON file, checked against the schema of its name before rendering."""
    return validate_run_file(path, _load(path))


_DAMAGE = (KeyError, TypeError, ValueError, IndexError, AttributeError, ZeroDivisionError)
"""What a file that passed its schema may still raise while rendered (a field a schema does
not describe): one line naming the file, never a traceback."""


def _render(path: Path, handler: Callable[[Path, Any], Section], data: Any) -> Section:
    try:
        return handler(path, data)
    except _DAMAGE as exc:
        raise ExperimentError(
            f"{path}: cannot report on this file ({type(exc).__name__}: {exc})"
        ) from None


def _is_scg_file(path: Path) -> bool:
    with open_regular(path, what="run file", limit=None, error=ExperimentError) as fh:
        head = fh.read(40)
    return head.lstrip().startswith(b'{"format": "save-odd/augmented-scg"')


def _has_designs(path: Path) -> bool:
    data = _load(path)
    return isinstance(data, dict) and "designs" in data


def _rq1(path: Path, data: Any) -> Section:
    rows = data["rows"]
    summary = data.get("summary", {})
    table = Table(
        f"RQ1: {len(rows)} deployment variants, at most {data.get('max_sinks')} sinks "
        f"(seed {data.get('seed')}, source {data.get('source')})",
        (
            "ID",
            "violated",
            "worst criticality",
            "success",
            "avoided",
            "vacuous",
            "baseline violations",
        ),
        tuple(
            (
                r["id"],
                r["violated"],
                r["worst_criticality"],
                r["success"],
                r["avoided"],
                r["vacuous"],
                r.get("baseline", {}).get("violations"),
            )
            for r in rows
        ),
    )
    text = (
        f"SAVE made {summary.get('success', '?')} of {len(rows)} variants safe again "
        f"({summary.get('vacuous', 0)} of them vacuously, every situation sunk); the baseline "
        "without adaptation keeps every violation."
    )
    return Section(
        f"RQ1 ({path.name})",
        text,
        (table,),
        (Figure("worst criticality per variant", png_bytes(rq1_figure(rows))),),
    )


def _rq3(path: Path, data: Any) -> Section:
    rows = data["rows"]
    table = Table(
        "RQ3 timings (median seconds)",
        ("situations", "states", "transitions", "engine", "task", "variant", "seconds", "note"),
        tuple(
            (
                r["situations"],
                r["states"],
                r["transitions"],
                r["engine"],
                r["task"],
                r["variant"],
                r["seconds"],
                "their machine"
                if not r.get("measured_here", True)
                else ("extrapolated" if r.get("extrapolated") else ""),
            )
            for r in rows
        ),
    )
    skipped = "".join(f" Skipped: {item}." for item in data.get("skipped", ()))
    return Section(
        f"RQ3 ({path.name})",
        "Time to check every situation and to synthesise against the number of situations."
        + skipped,
        (table,),
        (Figure("seconds against situations (log-log)", png_bytes(rq3_figure(rows))),),
    )


def _designs(path: Path, data: Any) -> Section:
    designs = data["designs"]
    # any domain's study: the failure columns are the names its traces use (f1, f2 in both
    # case studies), the design is its label (the maritime one ends in ",crash" for a crash stop)
    failures = sorted({name for d in designs for name in d.get("failures", {})}) or ["f1", "f2"]
    table = Table(
        f"pre-deployment designs ({data.get('episodes_per_design')} episodes each, seed "
        f"{data.get('seed')})",
        ("#", "controller", "safe", *failures, "most critical"),
        tuple(
            (
                d["index"],
                d["controller"],
                d["safe"],
                *(d.get("failures", {}).get(name, 0) for name in failures),
                d["ranking"][:3],
            )
            for d in designs
        ),
    )
    safe = data.get("safe_designs", [])
    return Section(
        f"Pre-deployment analysis ({path.parent.name})",
        f"Safe designs: {', '.join(map(str, safe)) or 'none'}. Properties: "
        + "; ".join(data.get("properties", [])),
        (table,),
    )


def _metrics(path: Path, data: Any) -> Section:
    keys = sorted(
        {
            k
            for side in ("baseline", "save")
            for k in data.get(side, {})
            if not isinstance(data[side][k], dict | list)
        }
    )
    table = Table(
        "deployment: baseline (no adaptation) vs SAVE, summed over seeds",
        ("metric", "baseline", "SAVE"),
        tuple((k, data.get("baseline", {}).get(k), data.get("save", {}).get(k)) for k in keys),
    )
    extra = {k: v for k, v in data.items() if k not in ("baseline", "save")}
    text = (
        f"One deployment of {data.get('seeds')} ship-episodes (seed {data.get('seed')}, "
        f"perturbations {', '.join(data.get('perturbations', [])) or 'none'}, mitigation "
        f"{data.get('mitigation')})."
    )
    return Section(
        f"Deployment ({path.parent.name})", text, (table,), details=(config_table(extra),)
    )


def _timeline(path: Path, data: Any) -> Section:
    def at(t: float | None) -> str:
        return "-" if t is None else f"{t:.0f} s"

    req = Table(
        "requirements over time (like the paper's Table 2)",
        (
            "requirement",
            "violation detected",
            "controller adapted",
            "held again",
            "baseline detected",
            "failures baseline",
            "failures SAVE",
        ),
        tuple(
            (
                r["property"],
                at(r["detected_s"]),
                at(r["adapted_s"]),
                at(r["held_again_s"]),
                at(r["baseline_detected_s"]),
                r["baseline_failures"],
                r["save_failures"],
            )
            for r in data["requirements"]
        ),
    )
    adapt = Table(
        "adaptations",
        ("time", "situation", "blocked", "controller", "violated"),
        tuple(
            (at(a["t_s"]), a["situation"], a["blocked"], a["controller"], a["violated"])
            for a in data["adaptations"]
        ),
    )
    seeds = data["seeds"]
    text = (
        f"Perturbations {', '.join(data['perturbations'])}. The worst failure "
        f"({data.get('worst_failure', 'f2')}) happened "
        f"in {sum(s['baseline_collision'] for s in seeds)} of {len(seeds)} baseline episodes "
        f"and {sum(s['save_collision'] for s in seeds)} of {len(seeds)} SAVE episodes."
    )
    png = path.with_suffix(".png")
    figures = (
        (
            Figure(
                "cumulative failures, baseline vs SAVE, with detection and adaptation",
                read_png(png),
            ),
        )
        if png.exists()
        else ()
    )
    return Section(f"Deployment timeline ({path.parent.name})", text, (req, adapt), figures)


def _scg(path: Path, properties: Sequence[str]) -> Section:
    scg = load_any(path)
    result = check(scg, list(properties))
    figures = (
        Figure(
            "criticality over the ODD", png_bytes(criticality_heatmap(scg, result, title=path.name))
        ),
        Figure("augmented SCG", png_bytes(scg_graph(scg, result, title=path.name))),
    )
    ranking = result.ranking()
    rows = []
    for sid in ranking[:5]:
        i = scg.index(sid)
        j = int(np.argmax(result.degrees[i]))  # the property it violates most
        e = explain(scg, result.properties[j], sid, paths=3)
        paths = "; ".join(f"{' > '.join(p.states)} ({p.probability:.3g})" for p in e.paths)
        helps = "; ".join(f"{t.change} {t.source} > {t.target}" for t in e.helpful(3))
        rows.append(
            (
                sid,
                scg.names[i],
                float(result.criticality[i]),
                str(result.properties[j]),
                paths,
                helps,
            )
        )
    tables = []
    if rows:
        tables.append(
            Table(
                "most critical situations: their most probable failure paths and the transitions "
                "whose change would help most",
                ("situation", "name", "criticality", "property", "paths", "would help"),
                tuple(rows),
            )
        )
    if scg.counts is not None:
        tables += _uncertainty(scg, properties, result)
    from save_odd.scg.dominance import prior_dominated_warning

    warning = prior_dominated_warning(scg)
    text = (
        f"{scg.n_situations} situations, properties "
        + "; ".join(properties)
        + (f"; sinks {', '.join(scg.sinks)}" if scg.sinks else "")
        + ("" if ranking else "; every situation satisfies every property.")
        + ("" if warning is None else f" {warning[0].upper()}{warning[1:]}.")
    )
    return Section(f"Augmented SCG {path.name}", text, tuple(tables), figures)


def _uncertainty(scg: AugmentedSCG, properties: Sequence[str], point: CheckResult) -> list[Table]:
    """Situations whose worst case over the data violates a property, and the data needed."""
    robust = robust_check(scg, list(properties))
    needed = data_needed(scg, list(properties), result=robust).per_situation()

    def more(x: float) -> str:
        if x == 0:
            return "-"
        return "never from this row alone" if np.isinf(x) else f"{x:,.0f}"

    rows = tuple(
        (
            sid,
            float(robust.point[i].max()),
            float(robust.values[i].max()),
            bool(robust.violated[i].any()),
            bool(robust.undecided[i].any()),
            more(needed[i]),
        )
        for i, sid in enumerate(scg.situations)
        if robust.violated[i].any() or point.violated[i].any()
    )
    if not rows:
        return []
    shown = sorted(rows, key=lambda r: -r[2])[:8]
    return [
        Table(
            f"guarantees under uncertainty: {len(rows)} of {scg.n_situations} situations violate "
            f"a requirement in the worst case over the data (confidence {robust.confidence}), "
            f"the {len(shown)} worst shown; undecided: the best case holds, the worst does not",
            (
                "situation",
                "point value (max)",
                "worst case (max)",
                "violated (worst)",
                "undecided",
                "more transitions needed",
            ),
            tuple(shown),
        )
    ]


def collect_sections(
    run_dir: Path, *, properties: Sequence[str] = DEFAULT_PROPERTIES, max_scgs: int = 4
) -> list[Section]:
    """Sections for every known file in ``run_dir`` (and one level of sub-folders).

    The answer first: a campaign's ``rq2.json`` (one paragraph, one figure; without one, a
    paragraph on the deployment found, saying it is a single sample), then a sweep, then the
    deployment timeline and metrics, the pre-deployment designs and SCGs, and the other
    research questions.
    """
    files = sorted(run_dir.glob("*")) + sorted(run_dir.glob("*/*"))
    handlers: dict[str, tuple[int, Callable[[Path, Any], Section]]] = {
        "rq2.json": (-4, rq2_section),
        "sweep.json": (-3, sweep_section),
        "timeline.json": (-1, _timeline),
        "metrics.json": (0, _metrics),
        "rq1.json": (4, _rq1),
        "rq1-simulator.json": (5, _rq1),
        "rq3.json": (6, _rq3),
        "trial.json": (1, trial_section),
    }
    ranked: list[tuple[int, int, Section]] = []
    scgs = 0
    for k, f in enumerate(files):
        if f.name in handlers:
            rank, handler = handlers[f.name]
            ranked.append((rank, k, _render(f, handler, _read(f))))
        elif f.name.endswith(".gsn.yaml"):  # an assurance case (save-odd assure)
            from save_odd.report.assure import case_file_section

            ranked.append((3, k, _render(f, lambda g, _data: case_file_section(g), None)))
        elif f.name == REPORT_FILE and _has_designs(f):
            ranked.append((2, k, _render(f, _designs, _read(f))))
        elif f.suffix == ".json" and scgs < max_scgs and _is_scg_file(f):
            ranked.append((3, k, _scg(f, properties)))
            scgs += 1
    if not any(f.name == "rq2.json" for f in files):
        metrics = next((f for f in files if f.name == "metrics.json"), None)
        if metrics is not None:
            ranked.append((-5, -1, _render(metrics, single_run_lead, _read(metrics))))
    shown = {f.with_suffix(".png") for f in files if f.name in handlers}
    pictures = [f for f in files if f.suffix.lower() == ".png" and f not in shown]
    if pictures:
        figures = tuple(Figure(str(p.relative_to(run_dir)), read_png(p)) for p in pictures)
        ranked.append((1, len(files), Section("Figures from the run", "", (), figures)))
    return [section for _, _, section in sorted(ranked, key=lambda r: (r[0], r[1]))]


def build_report(
    run_dir: str | Path,
    *,
    output: str | Path | None = None,
    title: str = "SAVE-ODD report",
    properties: Sequence[str] = DEFAULT_PROPERTIES,
) -> Path:
    """Write ``report.html`` for a run folder (figures embedded); returns its path."""
    folder = Path(run_dir)
    if not folder.is_dir():
        raise ExperimentError(f"{folder}: not a run folder")
    sections = collect_sections(folder, properties=properties)
    if not sections:
        raise ExperimentError(f"{folder}: no experiment, design or deploy files to report on")
    return write_html(
        output or folder / "report.html", title, sections, subtitle=f"run folder {folder}"
    )
