"""The ``save-odd`` Typer application, its consoles and the one-line error policy."""

from __future__ import annotations

import json
import os
import sys
from typing import Any, NoReturn

import typer
from rich.console import Console

from save_odd.errors import SaveOddError

__all__ = ["app", "choice", "console", "err_console", "fail", "print_json", "run_app"]

app = typer.Typer(
    name="save-odd",
    help="SAVE: situation-aware verification and control synthesis for ODD-resilient systems.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)


def choice(value: str, allowed: tuple[Any, ...], option: str) -> Any:
    """Check a string option against its allowed values (pass ``typing.get_args(Literal)``)."""
    if value in allowed:
        return value
    raise SaveOddError(f"{option} must be one of {', '.join(allowed)}; got {value!r}")


def print_json(data: Any) -> None:
    """Write machine-readable output to stdout (plain JSON, no colour)."""
    sys.stdout.write(json.dumps(data, indent=2, allow_nan=False) + "\n")


def fail(message: str, code: int = 2) -> NoReturn:
    """Print one line to stderr and exit (2 = bad input)."""
    err_console.print(f"[bold red]error:[/] {message}", highlight=False, soft_wrap=True)
    raise SystemExit(code)


def run_app(argv: list[str] | None = None) -> int:
    """Run the CLI; any :class:`SaveOddError` becomes one line on stderr and exit code 2.

    Usage errors are Typer's own (exit code 2); a file that cannot be opened is one line too.
    Anything else is a bug: one line and exit code 3 (``SAVE_ODD_DEBUG=1`` shows the traceback).
    """
    try:
        result = app(args=argv, prog_name="save-odd")
    except SaveOddError as exc:
        err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        return 2
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        err_console.print(f"[bold red]error:[/] {exc.filename}: {exc.strerror}", highlight=False)
        return 2
    except KeyboardInterrupt:
        err_console.print("interrupted")
        return 130
    except Exception as exc:  # a bug, not bad input: one line, the traceback on request
        if os.environ.get("SAVE_ODD_DEBUG"):
            raise
        err_console.print(
            f"[bold red]internal error:[/] {type(exc).__name__}: {exc} "
            "(set SAVE_ODD_DEBUG=1 for the traceback, and please report it)",
            highlight=False,
            soft_wrap=True,
        )
        return 3
    return int(result) if isinstance(result, int) else 0
