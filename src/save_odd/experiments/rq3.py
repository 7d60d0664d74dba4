"""RQ3: time to score every situation and to synthesise, against the number of situations."""

from __future__ import annotations

import csv
import io
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from save_odd.analysis import synthesise
from save_odd.domain.defaults import PAPER_PROPERTIES
from save_odd.engine import check, normalise_properties
from save_odd.errors import ExperimentError, OptionError
from save_odd.experiments.timing import timed
from save_odd.io.text import read_text
from save_odd.scg import AugmentedSCG
from save_odd.scg.synthetic import random_scg

__all__ = ["DEFAULT_SIZES", "Rq3Row", "authors_prism_rows", "run_rq3", "timed"]

DEFAULT_SIZES = (5, 10, 50, 100, 200, 500, 1000, 2000, 5000)
PER_SITUATION_CAP = 20
"""Storm once per situation is timed on at most this many situations, then scaled."""


@dataclass(frozen=True)
class Rq3Row:
    """One timing: an engine on a model of a given size."""

    situations: int
    states: int
    transitions: int
    seconds: float
    engine: str
    variant: str
    task: str
    repeats: int
    extrapolated: bool = False
    measured_here: bool = True

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (the ``rows`` of the JSON output)."""
        return dict(self.__dict__)


def run_rq3(
    *,
    sizes: Sequence[int] = DEFAULT_SIZES,
    repeats: int = 5,
    seed: int = 0,
    storm: bool = True,
    storm_max: int = 2000,
    variants: Sequence[str] = ("dense", "sparse"),
    progress: Callable[[str], None] | None = None,
) -> list[Rq3Row]:
    """Time native checking of every situation, synthesis to 4 sinks, and Storm, per size.

    Dense models are the worst case (every situation reaches every state); the sparse variant
    has about 10 successors per situation. Storm is timed up to ``storm_max`` situations;
    Storm once per situation (the authors' scheme) on :data:`PER_SITUATION_CAP` situations,
    scaled to all of them (marked ``extrapolated``).

    Raises:
        DependencyNotInstalled: ``storm=True`` without stormpy (callers that would rather skip
            Storm ask :func:`save_odd.engine.storm.storm_missing` first).
    """
    props = normalise_properties(list(PAPER_PROPERTIES))
    rows: list[Rq3Row] = []
    if storm:
        from save_odd.engine.storm import require_stormpy

        require_stormpy()
    for variant in variants:
        if variant not in ("dense", "sparse"):
            raise OptionError(f"variant must be dense or sparse, got {variant!r}")
        for n in sizes:
            if progress is not None:
                progress(f"{variant} N={n}")
            scg = random_scg(seed + n, n, sparse=variant == "sparse", density=1.0)
            rows += _timings(scg, props, variant, repeats, storm=storm and n <= storm_max)
    return rows


def _timings(
    scg: AugmentedSCG, props: Sequence[Any], variant: str, repeats: int, *, storm: bool
) -> list[Rq3Row]:
    """The rows of one model: native check and synthesis, then (``storm``) Storm's two."""
    n = scg.n_situations

    def row(
        seconds: float,
        engine: str,
        task: str,
        *,
        repeats: int = repeats,
        extrapolated: bool = False,
    ) -> Rq3Row:
        return Rq3Row(
            situations=n,
            states=scg.n_states,
            transitions=scg.n_transitions,
            seconds=seconds,
            engine=engine,
            variant=variant,
            task=task,
            repeats=repeats,
            extrapolated=extrapolated,
        )

    rows = [
        row(timed(lambda: check(scg, props), repeats), "native", "check"),
        row(timed(lambda: synthesise(scg, props, max_sinks=4), repeats), "native", "synthesise-4"),
    ]
    if not storm:
        return rows
    from save_odd.engine.storm import build_storm_model, check_per_situation

    rows.append(row(timed(lambda: check(scg, props, engine="storm"), repeats), "storm", "check"))
    cap = min(n, PER_SITUATION_CAP)
    build_storm_model(scg, props)  # warm the import and bindings
    t0 = time.perf_counter()
    check_per_situation(scg, props, limit=cap)
    per = (time.perf_counter() - t0) / cap
    rows.append(row(per * n, "storm-per-situation", "check", repeats=1, extrapolated=cap < n))
    return rows


def authors_prism_rows(path: Path) -> list[Rq3Row]:
    """The authors' PRISM timings (median total seconds per size), measured on their machine."""
    by_size: dict[int, list[float]] = {}
    try:
        text = read_text(path, what="authors' PRISM timings", error=ExperimentError)
        with io.StringIO(text, newline="") as fh:
            for line, row in enumerate(csv.DictReader(fh), start=2):
                try:
                    by_size.setdefault(int(row["situations"]), []).append(
                        float(row["seconds_total"])
                    )
                except (KeyError, ValueError):
                    raise ExperimentError(
                        f"{path}, line {line}: expected situations and "
                        "seconds_total columns with numbers"
                    ) from None
    except OSError as exc:
        raise ExperimentError(f"{path}: cannot read ({exc.strerror})") from None
    return [
        Rq3Row(
            situations=n,
            states=n + 2,
            transitions=(n + 2) * (n + 2),
            seconds=statistics.median(v),
            engine="prism-authors",
            variant="dense",
            task="check",
            repeats=len(v),
            measured_here=False,
        )
        for n, v in sorted(by_size.items())
    ]
