"""The current operational domain (COD, as OpenODD calls it) of each step, as JSON lines.

OpenODD's COD is what the system observed of its domain as it ran; here, one line per
Monitor event: when (``t``, ``seq``, ``stream``), the situation (id, name and attribute values)
and whether it is inside the ODD (``in_odd``), or the failure reached, or why the observation
fell outside the ODD. Hook a :class:`CodWriter` to a loop with
``loop.step_listeners.append(writer)``; it sees each step once its outcome is stored.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

from save_odd.errors import OutputError
from save_odd.odd import ODD
from save_odd.runtime.events import MonitorEvent

__all__ = ["CodWriter", "cod_record"]


def cod_record(event: MonitorEvent, odd: ODD | None = None) -> dict[str, Any]:
    """One step's COD as plain data (see the module docstring)."""
    record: dict[str, Any] = {
        "t": event.t,
        "seq": event.seq,
        "stream": event.stream,
        "in_odd": event.kind == "situation",
        "situation": None,
    }
    if event.kind == "situation" and event.state is not None:
        record["situation"] = event.state
        if odd is not None:
            index = odd.situation_index(event.state)
            if index >= 0:
                situation = odd.situations[index]
                record["name"] = situation.name
                record["values"] = situation.as_dict()
    elif event.kind == "failure":
        record["failure"] = event.state
    else:
        record["outside"] = event.kind
        record["reason"] = event.reason
    return record


class CodWriter:
    """Appends each step's COD to a JSON-lines file (flushed per step, so a crash keeps it).

    Args:
        path: The ``.jsonl`` file (appended to).
        odd: The ODD, to name each situation and its attribute values.
    """

    def __init__(self, path: str | Path, odd: ODD | None = None) -> None:
        self.path = Path(path)
        self.odd = odd
        try:
            self._handle: IO[str] = self.path.open("a", encoding="utf-8")
        except OSError as exc:
            raise OutputError(f"{self.path}: cannot write the COD ({exc.strerror})") from None

    def __call__(self, events: Sequence[MonitorEvent]) -> None:
        """Write one step's events."""
        for event in events:
            self._handle.write(json.dumps(cod_record(event, self.odd), allow_nan=False) + "\n")
        self._handle.flush()

    def close(self) -> None:
        """Close the file."""
        self._handle.close()
