"""Commands of the field's formats: ``odd export`` (OpenODD), ``import`` (UMB/DRN), ``assure``.

The UMB and DRN side of ``export`` is :func:`export_models`, called by ``cli.check``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from save_odd.cli.app import console

__all__ = ["export_models", "import_command", "odd_app", "odd_export", "register"]

odd_app = typer.Typer(
    name="odd",
    help="ODD files: convert between SAVE's YAML and ASAM OpenODD 1.0.",
    no_args_is_help=True,
    rich_markup_mode=None,
)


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


def register(app: typer.Typer) -> None:
    """Add this module's commands to ``app``."""
    odd_app.command("export")(odd_export)
    app.add_typer(odd_app, name="odd")
    app.command("import")(import_command)
