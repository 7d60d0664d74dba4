"""The ``save-odd`` Typer application, its consoles and the one-line error policy."""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any, NoReturn

import typer
from rich.console import Console
from rich.text import Text

from save_odd.errors import OptionError, SaveOddError

if TYPE_CHECKING:
    from rich.table import Table

__all__ = [
    "Terminated",
    "app",
    "choice",
    "command_group",
    "console",
    "err_console",
    "fail",
    "no_progress",
    "print_json",
    "run_app",
    "styled",
    "table",
]


def command_group(name: str | None, help: str, **settings: Any) -> typer.Typer:
    """A Typer group of commands as every group of ``save-odd`` is made (``settings`` added).

    Called bare, a group prints its help; help text prints as written, since it is no rich
    markup ("save-odd[distributed]" is a package extra, not a style).
    """
    return typer.Typer(
        name=name, help=help, no_args_is_help=True, rich_markup_mode=None, **settings
    )


app = command_group(
    "save-odd",
    "SAVE: situation-aware verification and control synthesis for ODD-resilient systems.",
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console(markup=False, emoji=False, highlight=False)
"""Standard output. Strings print as they are (no markup, emoji codes or highlighting), so
file names, properties and situation names with ``[...]`` or ``:x:`` in them stay intact;
style a piece with :func:`styled`."""
err_console = Console(stderr=True, markup=False, emoji=False, highlight=False)
"""Standard error (progress bars, warnings, errors); as literal as :data:`console`."""


def styled(text: object, style: str) -> Text:
    """``text`` as a rich ``Text`` in ``style`` (e.g. ``"red"``): styling that parses nothing."""
    return Text(str(text), style=style)


def table(
    title: str | None, columns: Iterable[str], *, rows: Iterable[Iterable[Any]] = (), **options: Any
) -> Table:
    """A rich table titled ``title`` with these columns, each added with ``options``.

    E.g. ``overflow="fold"``. ``rows`` (each cell a string or rich renderable) are added in
    order; the caller may add more.
    """
    from rich.table import Table

    out = Table(title=title)
    for col in columns:
        out.add_column(col, **options)
    for row in rows:
        out.add_row(*row)
    return out


def no_progress(json_out: bool) -> bool:
    """Whether to hide progress bars: for ``--json`` and when stderr is no terminal.

    A transient bar still leaves a blank line on a file or pipe, before the one-line error.
    """
    return json_out or not err_console.is_terminal


def _error_line(message: str, label: str = "error:") -> None:
    err_console.print(
        Text.assemble((label, "bold red"), " ", " ".join(message.split("\n"))),
        soft_wrap=True,
    )


def choice(value: str, allowed: tuple[Any, ...], option: str) -> Any:
    """Check a string option against its allowed values (pass ``typing.get_args(Literal)``)."""
    if value in allowed:
        return value
    raise OptionError(f"{option} must be one of {', '.join(allowed)}; got {value!r}")


def print_json(data: Any) -> None:
    """Write machine-readable output to stdout (plain JSON, no colour)."""
    sys.stdout.write(json.dumps(data, indent=2, allow_nan=False) + "\n")


def fail(message: str, code: int = 2) -> NoReturn:
    """Print one line to stderr and exit (2 = bad input)."""
    _error_line(message)
    raise SystemExit(code)


class Terminated(BaseException):
    """SIGTERM arrived: unwinds like Ctrl-C (pools stop their workers, files stay whole)."""


def _terminate(signum: int, frame: object) -> NoReturn:
    raise Terminated


def _catch_sigterm() -> Any:
    """Turn SIGTERM into :class:`Terminated` while the command runs; the old handler back."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    if signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        return None  # someone (a test harness, an embedding program) handles it already
    return signal.signal(signal.SIGTERM, _terminate)


def run_app(argv: list[str] | None = None) -> int:
    """Run the CLI; bad input of any kind becomes one line on stderr and exit code 2.

    That covers a :class:`SaveOddError`, a usage error (a missing or malformed option, shown
    as ``error: Invalid value for '--episodes': ...``) and a file that cannot be read or
    written. Anything else is a bug: one line and exit code 3 (``SAVE_ODD_DEBUG=1`` shows the
    traceback). SIGTERM unwinds the command (worker pools are stopped) and exits 143 with one
    line.
    """
    import signal

    previous = _catch_sigterm()
    try:
        return _run(argv)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run(argv: list[str] | None) -> int:
    try:
        result = app(args=argv, prog_name="save-odd", standalone_mode=False)
    except Terminated:
        _error_line("terminated by SIGTERM")
        return 143
    except SaveOddError as exc:
        _error_line(str(exc))
        return 2
    except typer.Exit as exc:
        return exc.exit_code
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except typer.TyperException as exc:  # click's usage errors: one line, not a box
        if type(exc).__name__ == "NoArgsIsHelpError":  # bare `save-odd` or a bare group
            err_console.print(exc.format_message())
            return 2
        _error_line(exc.format_message())
        return 2
    except typer.Abort:
        _error_line("aborted")
        return 1
    except OSError as exc:  # the file system refused: a missing file, a full disk
        where = f"{exc.filename}: " if exc.filename else ""
        _error_line(f"{where}{exc.strerror or exc}")
        return 2
    except KeyboardInterrupt:
        err_console.print("interrupted")
        return 130
    except Exception as exc:  # a bug, not bad input: one line, the traceback on request
        if type(exc).__module__ == "sqlite3" and not os.environ.get("SAVE_ODD_DEBUG"):
            # a knowledge base damaged past what its own checks name (sqlite3 not imported)
            _error_line(f"knowledge base: SQLite says {' '.join(str(exc).split())}")
            return 2
        if os.environ.get("SAVE_ODD_DEBUG"):
            raise
        _error_line(
            f"{type(exc).__name__}: {exc} "
            "(set SAVE_ODD_DEBUG=1 for the traceback, and please report it)",
            label="internal error:",
        )
        return 3
    return int(result) if isinstance(result, int) else 0
