"""What a run folder's files must hold before a report renders them.

A report shows numbers as they are, so a damaged file (``"f1": -5``, a NaN rate, an interval
``[null, null]``, a timeline without requirements, an arm missing) is refused here, in one
line naming the file and the field, instead of being printed or failing half-way through a
table. Images are embedded only if they are PNG files.

Each file kind has a schema made of the small checks below; fields a schema does not name
are allowed (newer writers add some) but every number anywhere must be finite.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from save_odd.errors import ExperimentError
from save_odd.io.bounded import IMAGE_LIMIT, read_bytes

__all__ = ["RUN_FILE_SCHEMAS", "read_png", "validate_run_file"]

Check = Callable[[Any, str], None]
"""Raises :class:`_Bad` naming the field ``at`` when the value does not fit."""

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class _Bad(Exception):
    """A value that does not fit, with the field it is at."""


def _name(at: str) -> str:
    return at or "the top level"


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def anything(v: Any, at: str) -> None:
    """Any value (numbers inside are still checked to be finite)."""


def count(v: Any, at: str) -> None:
    """A whole number >= 0."""
    if not (isinstance(v, int) and not isinstance(v, bool) and v >= 0):
        raise _Bad(f"{_name(at)}: {v!r} is not a count (a whole number >= 0)")


def nonneg(v: Any, at: str) -> None:
    """A finite number >= 0 (a rate, a time, a criticality)."""
    if not (_number(v) and math.isfinite(v) and v >= 0):
        raise _Bad(f"{_name(at)}: {v!r} is not a finite number >= 0")


def finite(v: Any, at: str) -> None:
    """A finite number (a difference may be negative)."""
    if not (_number(v) and math.isfinite(v)):
        raise _Bad(f"{_name(at)}: {v!r} is not a finite number")


def probability(v: Any, at: str) -> None:
    """A number in [0, 1]."""
    if not (_number(v) and 0 <= v <= 1):
        raise _Bad(f"{_name(at)}: {v!r} is not a probability in [0, 1]")


def text(v: Any, at: str) -> None:
    """A string."""
    if not isinstance(v, str):
        raise _Bad(f"{_name(at)}: {v!r} is not text")


def flag(v: Any, at: str) -> None:
    """``true``/``false`` (or 0/1)."""
    if not (isinstance(v, bool) or v in (0, 1)):
        raise _Bad(f"{_name(at)}: {v!r} is not true or false")


def optional(check: Check) -> Check:
    """``null`` or what ``check`` accepts."""

    def run(v: Any, at: str) -> None:
        if v is not None:
            check(v, at)

    return run


def interval(v: Any, at: str) -> None:
    """``null`` (too few replicates) or ``[low, high]``, finite, low <= high."""
    if v is None:
        return
    if not (isinstance(v, list) and len(v) == 2 and all(_number(x) for x in v)):
        raise _Bad(f"{_name(at)}: {v!r} is not an interval [low, high] or null")
    if not (math.isfinite(v[0]) and math.isfinite(v[1]) and v[0] <= v[1]):
        raise _Bad(f"{_name(at)}: {v!r} is not an interval with finite low <= high")


def items(check: Check, *, nonempty: bool = False) -> Check:
    """A list whose every item ``check`` accepts."""

    def run(v: Any, at: str) -> None:
        if not isinstance(v, list):
            raise _Bad(f"{_name(at)}: expected a list, got {type(v).__name__}")
        if nonempty and not v:
            raise _Bad(f"{_name(at)}: the list is empty")
        for i, x in enumerate(v):
            check(x, f"{at}[{i}]")

    return run


def _join(at: str, key: str) -> str:
    return f"{at}.{key}" if at else key


def record(
    required: Mapping[str, Check],
    optional_fields: Mapping[str, Check] | None = None,
    *,
    by_key: Callable[[str], Check | None] | None = None,
) -> Check:
    """An object with the ``required`` fields, and ``optional_fields`` checked when present.

    ``by_key`` checks the other fields by their name (None: any value).
    """
    extra = dict(optional_fields or {})

    def run(v: Any, at: str) -> None:
        if not isinstance(v, dict):
            raise _Bad(f"{_name(at)}: expected an object, got {type(v).__name__}")
        for key, check in required.items():
            if key not in v:
                raise _Bad(f"{_name(at)}: the field {key!r} is missing")
            check(v[key], _join(at, key))
        for key, value in v.items():
            if key in required:
                continue
            known = extra.get(key) or (by_key(str(key)) if by_key is not None else None)
            if known is not None:
                known(value, _join(at, str(key)))

    return run


def mapping(check: Check, *, must: tuple[str, ...] = ()) -> Check:
    """An object of any keys, each value accepted by ``check``; ``must`` keys present."""

    def run(v: Any, at: str) -> None:
        if not isinstance(v, dict):
            raise _Bad(f"{_name(at)}: expected an object, got {type(v).__name__}")
        for key in must:
            if key not in v:
                raise _Bad(f"{_name(at)}: the field {key!r} is missing")
        for key, value in v.items():
            check(value, _join(at, str(key)))

    return run


_COUNT_KEY = re.compile(
    r"f\d+|violations|detections|adaptations|recoveries|mitigation_steps|controller_switches"
    r"|episodes|replicates|failures|ships|seeds|steps|iterations"
)


def _arm_field(key: str) -> Check | None:
    if _COUNT_KEY.fullmatch(key):
        return count
    if key.endswith("_s"):
        return optional(nonneg)
    return None


_DEPLOY_ARM = record({}, by_key=_arm_field)
_METRICS = record(
    {"baseline": _DEPLOY_ARM, "save": _DEPLOY_ARM},
    {"perturbations": items(text), "latency_ms": mapping(nonneg)},
    by_key=_arm_field,
)
_TIMELINE = record(
    {
        "requirements": items(
            record(
                {
                    "property": text,
                    "detected_s": optional(nonneg),
                    "adapted_s": optional(nonneg),
                    "held_again_s": optional(nonneg),
                    "baseline_detected_s": optional(nonneg),
                    "baseline_failures": count,
                    "save_failures": count,
                }
            )
        ),
        "adaptations": items(
            record(
                {
                    "t_s": optional(nonneg),
                    "situation": anything,
                    "blocked": anything,
                    "controller": anything,
                    "violated": anything,
                }
            )
        ),
        "seeds": items(record({"baseline_collision": flag, "save_collision": flag})),
        "perturbations": items(text),
    },
    {"worst_failure": text},
)
_RQ1 = record(
    {
        "rows": items(
            record(
                {
                    "id": anything,
                    "violated": anything,
                    "worst_criticality": nonneg,
                    "success": flag,
                    "avoided": anything,
                    "vacuous": flag,
                },
                {"baseline": record({}, {"violations": optional(count)})},
            )
        )
    },
    {"summary": mapping(count), "seed": optional(count), "max_sinks": optional(count)},
)
_TRIAL = record(
    {
        "cases": items(
            record(
                {
                    "design": text,
                    "name": text,
                    "targets": count,
                    "min_separation_m": finite,
                    "cpa_m": nonneg,
                    "f1": flag,
                    "f2": flag,
                    "collision": flag,
                    "time_to_goal_s": optional(nonneg),
                    "colregs": record({"violations": items(record({"rule": text}))}),
                }
            ),
            nonempty=True,
        )
    }
)
_RQ3 = record(
    {
        "rows": items(
            record(
                {
                    "situations": count,
                    "states": count,
                    "transitions": count,
                    "engine": text,
                    "task": text,
                    "variant": text,
                    "seconds": nonneg,
                }
            )
        )
    },
    {"skipped": items(text)},
)
_DESIGNS = record(
    {
        "designs": items(
            record(
                {"index": count, "controller": anything, "safe": flag, "ranking": items(anything)},
                {"failures": mapping(count)},
            )
        )
    },
    {"safe_designs": items(count), "properties": items(text)},
)
_RQ2_ARM = record(
    {
        "replicates": count,
        "episodes": count,
        "f1": count,
        "f2": count,
        "failures": count,
        "rate": nonneg,
        "ci95": interval,
        "per_ship_hour": nonneg,
        "per_ship_hour_ci95": interval,
    },
    {
        "efficiency": optional(finite),  # progress to goal per ship-hour (may be negative)
        "efficiency_ci95": interval,
        "first_adaptation_s": optional(
            record(
                {"median": optional(nonneg), "replicates_adapted": count},
                {"per_replicate": items(optional(nonneg))},
            )
        ),
        "failures_after_adaptation": optional(count),
    },
    by_key=_arm_field,
)
_DIFFERENCE = record(
    {"value": finite, "ci95": interval},
    {"p_value": optional(probability), "wilcoxon_p": optional(probability)},
)
_RQ2_FIELDS = record(
    {
        "arms": mapping(_RQ2_ARM),
        "replicates": count,
        "ships": count,
        "seed": count,
        "perturbations": items(text),
    },
    {  # the difference is SAVE against the baseline: null when a campaign ran without one
        "difference": optional(_DIFFERENCE),
        "p_value": optional(probability),
        "differences": mapping(_DIFFERENCE),
        "agent": text,  # what one system is called: ship, vehicle
    },
)


def _rq2(v: Any, at: str) -> None:
    """An RQ2 summary: some arm, and SAVE's difference from the baseline when it has both."""
    _RQ2_FIELDS(v, at)
    arms = v["arms"]
    if not arms:
        raise _Bad(f"{_name(_join(at, 'arms'))}: no arm")
    if "baseline" in arms and "save" in arms and v.get("difference") is None:
        raise _Bad(f"{_name(_join(at, 'difference'))}: missing, with both baseline and save")


_RQ2 = _rq2
_SWEEP = record(
    {
        "points": items(
            record(
                {
                    "strength": finite,
                    "arms": mapping(
                        record({"rate": nonneg, "ci95": interval}), must=("baseline", "save")
                    ),
                    "difference": _DIFFERENCE,
                    "p_value": optional(probability),
                }
            )
        ),
        "perturbation": text,
        "at_s": nonneg,
    },
    {"replicates": optional(count)},
)

RUN_FILE_SCHEMAS: dict[str, tuple[str, Check]] = {
    "metrics.json": ("deployment metrics", _METRICS),
    "timeline.json": ("deployment timeline", _TIMELINE),
    "rq1.json": ("RQ1 results", _RQ1),
    "rq1-simulator.json": ("RQ1 results", _RQ1),
    "rq3.json": ("RQ3 timings", _RQ3),
    "trial.json": ("sea trial results", _TRIAL),
    "report.json": ("design report", _DESIGNS),
    "rq2.json": ("RQ2 campaign summary", _RQ2),
    "sweep.json": ("sweep summary", _SWEEP),
}
"""File name -> (what it is, its schema)."""


def _all_finite(v: Any, at: str) -> None:
    if isinstance(v, float) and not math.isfinite(v):
        raise _Bad(f"{_name(at)}: {v!r} is not a finite number")
    if isinstance(v, dict):
        for key, value in v.items():
            _all_finite(value, _join(at, str(key)))
    elif isinstance(v, list):
        for i, value in enumerate(v):
            _all_finite(value, f"{at}[{i}]")


def validate_run_file(path: Path, data: Any) -> Any:
    """Check a run folder file's parsed JSON against the schema of its name.

    Returns:
        ``data``, unchanged.

    Raises:
        ExperimentError: A field is missing, of the wrong type, negative where it counts,
            or a number is not finite (one line naming the file and the field).
    """
    what, schema = RUN_FILE_SCHEMAS.get(path.name, ("run file", anything))
    try:
        _all_finite(data, "")
        schema(data, "")
    except _Bad as exc:
        raise ExperimentError(f"{path}: not a valid {what} file: {exc}") from None
    return data


def read_png(path: Path) -> bytes:
    """A PNG image to embed: a regular file of at most :data:`IMAGE_LIMIT` bytes, PNG-signed.

    Raises:
        ExperimentError: The file is not a PNG image (one line naming it).
    """
    data = read_bytes(path, what="image", limit=IMAGE_LIMIT, error=ExperimentError)
    if not data.startswith(PNG_SIGNATURE) or data[12:16] != b"IHDR" or b"IEND" not in data[-12:]:
        raise ExperimentError(f"{path}: not a PNG image (no PNG signature, header or end)")
    return data
