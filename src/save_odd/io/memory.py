"""A memory check for the layers below the engine: refuse, before allocating, what would not fit."""

from __future__ import annotations

import os
from pathlib import Path

from save_odd.errors import LimitError

__all__ = ["available_memory", "format_bytes", "require_memory"]


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (``MemAvailable``), or None if unknown."""
    try:
        with Path("/proc/meminfo").open(encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def format_bytes(size: float) -> str:
    """``size`` bytes in binary units (``"6.7 GiB"``).

    Example:
        >>> format_bytes(7.2e9)
        '6.7 GiB'
    """
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024:
            return f"{size:.0f} {unit}" if unit == "B" else f"{size:.1f} {unit}"
        size /= 1024
    return f"{size:.1f} TiB"


def require_memory(what: str, nbytes: float, available: int | None = None) -> None:
    """Refuse, before allocating, something larger than the memory available.

    The same rule as :func:`save_odd.engine.budget.require_memory`, for the layers below the
    engine (ODDs and models), which may not import it.

    Args:
        what: What would be allocated, with its size (``"a dense 30000 x 30000 matrix"``).
        nbytes: Its size in bytes.
        available: The memory to compare with; :func:`available_memory` when None.

    Raises:
        LimitError: ``nbytes`` is more than the memory available (the message names both).

    Example:
        >>> require_memory("a small array", 8, available=1024)
    """
    free = available_memory() if available is None else available
    if free is not None and nbytes > free:
        raise LimitError(
            f"{what} needs {format_bytes(nbytes)}, more than the {format_bytes(free)} of "
            "memory available"
        )
