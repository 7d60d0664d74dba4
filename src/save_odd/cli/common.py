"""Helpers shared by the command modules: property options, rankings, progress bars, run files."""

from __future__ import annotations

import dataclasses
import functools
import inspect
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, TypedDict, get_type_hints

import typer
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    SpinnerColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from save_odd.cli.app import console, err_console, no_progress, styled
from save_odd.errors import OptionError, PropertyParseError

if TYPE_CHECKING:
    from save_odd.engine.check import CheckResult
    from save_odd.experiments.executor import Executor
    from save_odd.pctl.ast import Property

__all__ = [
    "BoundsFileOpt",
    "CheckEveryOpt",
    "EngineOpt",
    "ForgettingOpt",
    "JsonOpt",
    "JsonSummaryOpt",
    "LoopDesignsOpt",
    "LoopPropOpt",
    "LoopSettings",
    "MaxSinksOpt",
    "OutOpt",
    "PropOpt",
    "PropsFileOpt",
    "SchedulerOpt",
    "SeedsAliasOpt",
    "ShipsOpt",
    "WorkersOpt",
    "executor_from",
    "gather_properties",
    "loop_settings",
    "print_ranking",
    "progress_bar",
    "save_experiment",
    "ships_from",
    "with_options",
]


JsonOpt = Annotated[bool, typer.Option("--json", help="Machine-readable output.")]
JsonSummaryOpt = Annotated[bool, typer.Option("--json", help="Machine-readable summary.")]
"""``--json`` of a command whose JSON is a summary of what it wrote (traces, tracks, events)."""
ShipsOpt = Annotated[
    int | None,
    typer.Option(
        "--ships",
        help="Ships (vehicles, for driving) of one deployment: its parallel episodes, one fleet "
        "and one knowledge base [default: 20].",
    ),
]
"""How many ships a deployment runs (``deploy``, ``experiment rq2``, ``sweep``, ``demo``)."""
SeedsAliasOpt = Annotated[
    int | None, typer.Option("--seeds", hidden=True, help="Deprecated spelling of --ships.")
]
"""The old spelling of :data:`ShipsOpt`, kept for one release (see :func:`ships_from`)."""


PropOpt = Annotated[
    list[str] | None, typer.Option("-p", "--property", help="A PCTL property (repeatable).")
]


PropsFileOpt = Annotated[
    Path | None, typer.Option("--props", help="Properties file, one per line.")
]


BoundsFileOpt = Annotated[
    Path | None, typer.Option("--bounds", help="Bounds file, one '<0.99' per line.")
]


EngineOpt = Annotated[str, typer.Option("--engine", help="native or storm.")]


LoopPropOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--property",
        help="PCTL property (repeatable; default: the scenario's, else the authors').",
    ),
]
"""The requirements of a SAVE loop (``deploy``, ``serve``)."""

LoopDesignsOpt = Annotated[
    str,
    typer.Option("--designs", help="`save-odd design` folder, or `auto` to make a small one."),
]
"""The designs a SAVE loop switches between (``deploy``, ``serve``)."""

ForgettingOpt = Annotated[
    float | None, typer.Option("--forgetting", help="Forgetting factor in (0, 1].")
]

MaxSinksOpt = Annotated[
    int | None, typer.Option("--max-sinks", min=0, help="Most situations blocked.")
]

CheckEveryOpt = Annotated[
    float | None,
    typer.Option(
        "--check-every",
        help="Seconds of observation time between model checks (default: the scenario's "
        "time step; 0: after every observation).",
    ),
]
"""The check cadence of a SAVE loop (``deploy``, ``serve``): ``RuntimeConfig.check_every``."""

OutOpt = Annotated[Path | None, typer.Option("--out", help="Folder for JSON and figures.")]

WorkersOpt = Annotated[
    int | None,
    typer.Option(
        "--workers",
        help="Processes for independent tasks (1: in this process; more: a pool of local "
        "processes).",
    ),
]
"""How many processes a many-run command uses (each command says its default)."""

SchedulerOpt = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        help="Run the tasks on a running Dask scheduler, tcp://HOST:PORT (its workers must see "
        "the same files; overrides --workers).",
    ),
]


def ships_from(ships: int | None, seeds: int | None, default: int) -> int:
    """The ship count of ``--ships`` or its deprecated spelling ``--seeds`` (one warning line).

    Raises:
        OptionError: Both given, with different values.
    """
    if seeds is not None:
        err_console.print(
            "warning: --seeds is deprecated (it counts ships): use --ships; --seeds goes in "
            "the next release",
            markup=False,
            highlight=False,
            soft_wrap=True,
        )
        if ships is not None and ships != seeds:
            raise OptionError(f"--ships {ships} and --seeds {seeds} disagree: give --ships only")
        return seeds
    return default if ships is None else ships


class LoopSettings(TypedDict, total=False):
    """The SAVE-loop options as :func:`~save_odd.domain.deploy.deploy_config` takes them.

    ``deploy``, ``serve`` and the campaigns pass these on as they are; one left out or None
    is the default there.
    """

    properties: Sequence[str] | None
    """PCTL properties (default: the scenario's, else the domain's; maritime: the authors')."""
    forgetting: float | None
    """Forgetting factor in (0, 1] (default: the runtime's)."""
    max_sinks: int | None
    """Most situations blocked (default: the runtime's)."""
    check_every: float | None
    """Seconds of observation time between model checks (default: the scenario's time step)."""


def loop_settings(
    prop: list[str] | None,
    forgetting: float | None,
    max_sinks: int | None,
    check_every: float | None = None,
) -> LoopSettings:
    """The SAVE-loop options as :class:`LoopSettings`, once the ones with a range are checked.

    Raises:
        SaveOddError: ``--forgetting`` outside (0, 1], or ``--check-every`` below 0.
    """
    from save_odd.io.numbers import check_option

    if forgetting is not None:
        check_option(forgetting, "--forgetting", gt=0, le=1)
    if check_every is not None:
        check_option(check_every, "--check-every", ge=0)
    return LoopSettings(
        properties=prop, forgetting=forgetting, max_sinks=max_sinks, check_every=check_every
    )


def executor_from(workers: int | None, scheduler: str | None, *, default: int) -> Executor:
    """The executor of ``--workers`` / ``--scheduler`` (``default`` workers when not given).

    Raises:
        SaveOddError: ``--workers`` below 1 or a scheduler address that is not a URL.
    """
    from save_odd.experiments.executor import Executor
    from save_odd.io.numbers import check_option

    if workers is not None:
        check_option(workers, "--workers", ge=1, integer=True)
    if scheduler is not None and "://" not in scheduler:
        raise OptionError(f"--scheduler must be an address like tcp://HOST:PORT, got {scheduler!r}")
    return Executor(workers=default if workers is None else workers, scheduler=scheduler)


def gather_properties(
    texts: list[str] | None, props_file: Path | None, bounds_file: Path | None
) -> list[Property]:
    """Properties from ``-p`` options and/or a file, with a bounds file applied in order.

    Args:
        texts: Properties given on the command line.
        props_file: A properties file (one per line, ``//`` comments).
        bounds_file: A bounds file (one ``<0.99`` per line).

    Returns:
        The parsed properties.

    Raises:
        PropertyParseError: None given, one does not parse, or the bounds do not match.
    """
    from save_odd.io.text import read_text
    from save_odd.pctl.parser import apply_bounds, parse_bounds, parse_properties, parse_property

    props = [parse_property(t) for t in texts or []]
    if props_file is not None:
        props += parse_properties(
            read_text(props_file, what="properties file", error=PropertyParseError)
        )
    if not props:
        raise PropertyParseError("no properties: give -p PROP or a properties file")
    if bounds_file is not None:
        bounds = read_text(bounds_file, what="bounds file", error=PropertyParseError)
        props = apply_bounds(props, parse_bounds(bounds))
    return props


def print_ranking(
    result: CheckResult,
    top: int,
    *,
    satisfied: str,
    extra: Callable[[int], str] | None = None,
) -> None:
    """The ranked critical situations (``extra(i)`` appends to situation ``i``'s line)."""
    ranking = result.ranking()
    if not ranking:
        console.print(styled(satisfied, "green"))
        return
    console.print(f"critical situations ({len(ranking)}), most critical first:")
    index = {s: i for i, s in enumerate(result.situations)}
    for rank, sid in enumerate(ranking[:top], start=1):
        i = index[sid]
        more = "" if extra is None else f", {extra(i)}"
        console.print(
            f"  {rank}. {sid} ({result.names[i]}): {result.criticality[i]:.6g}{more}",
            highlight=False,
        )
    if len(ranking) > top:
        console.print(f"  ... {len(ranking) - top} more (use --top or --json)")


def save_experiment(out: Path | None, name: str, data: object, png: bytes | None) -> None:
    """Write ``NAME.json`` (and ``NAME.png``) under ``out``, both or neither (nothing if None)."""
    from save_odd.io.atomic import atomic_outputs

    if out is None:
        return
    with atomic_outputs() as outputs:
        outputs.file(out / f"{name}.json", parents=True).write_text(
            json.dumps(data, indent=2) + "\n", encoding="utf-8"
        )
        if png is not None:
            outputs.file(out / f"{name}.png", parents=True).write_bytes(png)


def progress_bar(json_out: bool) -> Progress:
    """The one progress bar of every long command, on stderr; hidden for ``--json`` and pipes.

    Descriptions are shown as they are (never parsed as markup): they carry file names.
    A task without a total shows the spinner and the elapsed time.
    """
    return Progress(
        SpinnerColumn(),
        TextColumn("{task.description}", markup=False),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err_console,
        transient=True,
        disable=no_progress(json_out),
    )


def with_options(
    options: type[Any], **defaults: object
) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """A decorator giving a command the annotated fields of the dataclass ``options`` too.

    Typer reads a command's options from its signature, so commands sharing a long list of
    options would each spell it out: instead the list is declared once, as the fields of
    ``options`` (each annotated like a parameter, with its default). The decorated body takes
    an ``options`` instance first and its own parameters after it; the command typer sees
    has those own parameters first, then the fields, ``defaults`` overriding a field's default.

    Raises:
        TypeError: A key of ``defaults`` is no field of ``options``.
    """
    fields = _fields_as_parameters(options)
    unknown = set(defaults) - {p.name for p in fields}
    if unknown:
        raise TypeError(f"{options.__name__} has no field {', '.join(sorted(unknown))}")
    shared = [p.replace(default=defaults[p.name]) if p.name in defaults else p for p in fields]

    def decorate(body: Callable[..., None]) -> Callable[..., None]:
        own_hints = get_type_hints(body, include_extras=True)
        own = [
            p.replace(annotation=own_hints[p.name])
            for p in list(inspect.signature(body).parameters.values())[1:]
        ]

        @functools.wraps(body)
        def command(**kwargs: Any) -> None:
            body(options(**{p.name: kwargs.pop(p.name) for p in shared}), **kwargs)

        params = [*own, *shared]
        signature = inspect.Signature(params, return_annotation=None)
        command.__signature__ = signature  # type: ignore[attr-defined]
        command.__annotations__ = {p.name: p.annotation for p in params} | {"return": None}
        return command

    return decorate


_RESOLVED: dict[type[Any], tuple[inspect.Parameter, ...]] = {}


def _fields_as_parameters(options: type[Any]) -> tuple[inspect.Parameter, ...]:
    """The fields of the dataclass ``options`` as keyword-only parameters, annotations resolved.

    Kept in ``_RESOLVED``: resolving the annotations is most of the cost, paid when
    ``save-odd`` starts, so every command sharing ``options`` shares one resolution.
    """
    if options not in _RESOLVED:
        hints = get_type_hints(options, include_extras=True)
        _RESOLVED[options] = tuple(
            inspect.Parameter(
                f.name, inspect.Parameter.KEYWORD_ONLY, default=f.default, annotation=hints[f.name]
            )
            for f in dataclasses.fields(options)
        )
    return _RESOLVED[options]
