"""Commands of the field's formats: ``odd export`` (OpenODD), ``import`` (UMB/DRN), ``assure``.

The UMB and DRN side of ``export`` is :func:`export_models`, called by ``cli.check``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from save_odd.cli.app import command_group, console
from save_odd.cli.common import PropOpt, PropsFileOpt

if TYPE_CHECKING:
    from collections.abc import Sequence

    from save_odd.analysis.assure import AssuranceCase
    from save_odd.engine import PropertyLike
    from save_odd.scg import AugmentedSCG

__all__ = [
    "assure_command",
    "export_models",
    "import_command",
    "odd_app",
    "odd_export",
    "register",
]

odd_app = command_group("odd", "ODD files: convert between SAVE's YAML and ASAM OpenODD 1.0.")


def export_models(
    scg_file: Path, umb: Path | None, drn: Path | None, confidence: float | None
) -> None:
    """Write the SCG as UMB and/or DRN (every situation initial), all files or none."""
    from save_odd.errors import OptionError
    from save_odd.io.atomic import atomic_outputs
    from save_odd.io.numbers import check_option
    from save_odd.scg import load_any
    from save_odd.scg.drn import write_drn
    from save_odd.scg.umb import write_umb

    if confidence is not None:
        check_option(confidence, "--confidence", gt=0, lt=1)
        if umb is None:
            raise OptionError("--confidence writes a robust model, which only --umb holds")
    with atomic_outputs() as outputs:
        umb_to = None if umb is None else outputs.file(umb)
        drn_to = None if drn is None else outputs.file(drn)
        scg = load_any(scg_file)
        if umb_to is not None:
            if confidence is not None and scg.counts is None:
                raise OptionError(f"{scg_file}: --confidence needs a model learnt from counts")
            bounds = None if confidence is None else scg.intervals(confidence)
            write_umb(scg, umb_to, intervals=bounds)
        if drn_to is not None:
            write_drn(scg, drn_to)
    written = [str(p) for p in (umb, drn) if p is not None]
    console.print(f"wrote {' and '.join(written)}", highlight=False)


def odd_export(
    odd_file: Annotated[Path, typer.Argument(help="ODD: SAVE's YAML or OpenODD 1.0.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="The file to write.")],
    openodd: Annotated[
        bool, typer.Option("--openodd", help="Write ASAM OpenODD 1.0 (default: SAVE's YAML).")
    ] = False,
) -> None:
    """Write an ODD as OpenODD 1.0 (--openodd) or as SAVE's YAML; the grid stays identical."""
    import yaml

    from save_odd.io.atomic import atomic_outputs
    from save_odd.odd import ODD
    from save_odd.odd.openodd import openodd_text

    odd = ODD.from_yaml(odd_file)
    if openodd:
        text = openodd_text(odd.spec)
    else:
        text = yaml.safe_dump(odd.to_dict(), sort_keys=False, allow_unicode=True, width=100)
    with atomic_outputs() as outputs:
        outputs.file(out).write_text(text, encoding="utf-8")
    console.print(f"wrote {out} ({odd.n_situations} situations)", highlight=False)


def import_command(
    model_file: Annotated[Path, typer.Argument(help="A DTMC: UMB archive or Storm DRN.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="The SCG to write (.json or .npz).")],
    failure: Annotated[
        list[str] | None,
        typer.Option(
            "--failure",
            help="A label whose states are a failure (repeatable; default: the "
            "labels inside 'failure', as SAVE writes them).",
        ),
    ] = None,
) -> None:
    """Import a UMB or DRN DTMC as an augmented SCG (labels to failures, states to situations)."""
    from save_odd.io.atomic import atomic_outputs
    from save_odd.scg.formats import write_scg
    from save_odd.scg.imports import read_markov_file

    with atomic_outputs() as outputs:
        target = outputs.file(out)
        scg = read_markov_file(model_file, failure or None)
        write_scg(scg, target)
    console.print(
        f"wrote {out}: {scg.n_situations} situations, failures {', '.join(scg.failures)}",
        highlight=False,
    )


def _verified_case(
    scg: AugmentedSCG,
    props: Sequence[PropertyLike],
    *,
    confidence: float | None,
    max_sinks: int | None,
    evidence: str,
    report: str | None,
    model_name: str,
) -> tuple[AssuranceCase, dict[str, object]]:
    """The assurance case of ``scg``'s verification and its evidence (the check's JSON).

    ``confidence``: argue robustly at it (None: on the point values); ``max_sinks``:
    synthesise first (None: no synthesis).
    """
    from save_odd.analysis.assure import assurance_case, case_problems
    from save_odd.engine.check import check
    from save_odd.errors import OutputError

    synthesis = None
    model = scg
    if max_sinks is not None:
        from save_odd.analysis import synthesise as run_synthesis

        synthesis = run_synthesis(scg, props, max_sinks=max_sinks)
        model = scg.with_sinks(synthesis.sinks)
    result = check(model, props)
    robust_result = needed = None
    if confidence is not None:
        from save_odd.analysis.data_needed import data_needed
        from save_odd.engine.robust import robust_check

        robust_result = robust_check(model, props, confidence)
        needed = data_needed(model, props, confidence, result=robust_result)
    case = assurance_case(
        model,
        result,
        robust=robust_result,
        needed=needed,
        synthesis=synthesis,
        evidence=evidence,
        report=report,
        model_name=model_name,
    )
    problems = case_problems(case.elements)
    if problems:  # a bug, not bad input: the case must be well formed
        raise OutputError(f"the assurance case is malformed: {problems[0]}")
    facts: dict[str, object] = result.to_dict()
    if robust_result is not None:
        facts["robust"] = robust_result.to_dict()
    if synthesis is not None:
        facts["synthesis"] = {
            "sinks": list(synthesis.sinks),
            "success": synthesis.success,
            "iterations": len(synthesis.iterations),
        }
    return case, facts


def assure_command(
    scg_file: Annotated[Path, typer.Argument(help="SCG: our JSON/NPZ or the authors' CSV.")],
    out: Annotated[Path, typer.Option("-o", "--out", help="The GSN case (gsn2x YAML).")],
    prop: PropOpt = None,
    props_file: PropsFileOpt = None,
    robust: Annotated[
        bool, typer.Option("--robust", help="Argue on the worst case over the data's intervals.")
    ] = False,
    confidence: Annotated[float, typer.Option(help="Confidence of --robust.")] = 0.95,
    synthesise: Annotated[
        bool, typer.Option("--synthesise", help="Synthesise first: the sinks are the strategy.")
    ] = False,
    max_sinks: Annotated[int, typer.Option(help="With --synthesise: most sinks.")] = 4,
    html: Annotated[
        Path | None, typer.Option("--html", help="Also write the case as an HTML report.")
    ] = None,
) -> None:
    """Write a GSN assurance case (gsn2x YAML) from a verification, and its evidence (JSON)."""
    import json

    from save_odd.cli.common import gather_properties
    from save_odd.io.atomic import atomic_outputs
    from save_odd.io.numbers import check_option
    from save_odd.scg import load_any

    check_option(confidence, "--confidence", gt=0, lt=1)
    check_option(max_sinks, "--max-sinks", ge=0, integer=True)
    props = gather_properties(prop, props_file, None)
    evidence_path = out.with_name(out.name.removesuffix(".yaml") + ".evidence.json")
    with atomic_outputs() as outputs:
        case_to = outputs.file(out)
        evidence_to = outputs.file(evidence_path)
        html_to = None if html is None else outputs.file(html)
        case, evidence = _verified_case(
            load_any(scg_file),
            props,
            confidence=confidence if robust else None,
            max_sinks=max_sinks if synthesise else None,
            evidence=evidence_path.name,
            report=None if html is None else html.name,
            model_name=scg_file.name,
        )
        case_to.write_text(case.to_yaml(), encoding="utf-8")
        evidence_to.write_text(json.dumps(evidence, indent=1, allow_nan=False), encoding="utf-8")
        if html_to is not None:
            from save_odd.report.assure import write_assurance_html

            write_assurance_html(html_to, case, title=f"Assurance case: {scg_file.name}")
    counts = case.counts()
    solved = sum(c["solved"] for c in counts.values())
    total = sum(sum(c.values()) for c in counts.values())
    console.print(
        f"wrote {out} and {evidence_path}: {solved} of {total} situation goals supported",
        highlight=False,
    )


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    odd_app.command("export")(odd_export)
    app.add_typer(odd_app, name="odd")
    app.command("import")(import_command)
    app.command("assure")(assure_command)
