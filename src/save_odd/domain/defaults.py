"""Every default of SAVE's commands, once: what a run uses when nobody says otherwise.

Properties (and the rule that picks them), look-ahead, mitigation names, step limits, seeds
and the names of what a design study writes are decided here and nowhere else; a domain's
own values are constants here too, so a reader finds each default by this module's name.

The paper's properties themselves are defined in :mod:`save_odd.runtime.config` (the runtime
sits below this seam and its configuration defaults to them); :data:`PAPER_PROPERTIES` is
that one definition.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from save_odd.errors import ScenarioError
from save_odd.runtime.config import DEFAULT_PROPERTIES, SelectionMethod

__all__ = [
    "AIS_PROPERTIES",
    "AUTO_DESIGNS",
    "AUTO_EPISODES",
    "DEFAULT_LOOKAHEAD_S",
    "DESIGNS_FOLDER",
    "DRIVING_LOOKAHEAD_S",
    "DRIVING_MITIGATION",
    "DRIVING_PROPERTIES",
    "DRIVING_SELECTION",
    "MARITIME_LOOKAHEAD_S",
    "MARITIME_MITIGATION",
    "MAX_EPISODES",
    "MAX_STEPS",
    "PAPER_PROPERTIES",
    "REPORT_FILE",
    "agent_noun",
    "batch_seed",
    "check_mitigation",
    "check_steps",
    "design_name",
    "design_scg_file",
    "design_seed",
    "lookahead_s",
    "portfolio",
    "resolve_properties",
    "step_limit",
    "stream_seed",
    "stress_worlds",
]

# -- properties --------------------------------------------------------------------------------

PAPER_PROPERTIES: tuple[str, ...] = DEFAULT_PROPERTIES
"""The paper's Φ1 and Φ2 of the maritime case study: ``P<0.99 [ F<50 "f1" ]`` and
``P<0.95 [ F<50 "f2" ]``, as the authors' artefacts write them (``P=?[F<50 s=f1]`` with bounds
``<0.99``, ``<0.95``: ``src/save_odd/data/paper/README.md``). The maritime domain's default and
the runtime's."""

DRIVING_PROPERTIES: tuple[str, ...] = ('P<=0.05 [ F<=10 "f1" ]', 'P<=0.04 [ F<=10 "f2" ]')
"""The requirements of a driving design study whose scenario names none: those of
``examples/driving/scenario.yaml`` (f1, then f2, within ten steps; docs/driving.md)."""

AIS_PROPERTIES: tuple[str, ...] = ('P<=0.1 [ F<=10 ("f1" | "f2") ]',)
"""Per-situation property of the AIS criticality figure: a failure (f1 or f2) within 10 steps
(10 minutes at a 60 s step) has probability at most 0.1."""


class _Domain(Protocol):
    """What the resolvers read of a :class:`~save_odd.domain.protocol.Domain`."""

    name: str
    mitigations: tuple[str, ...]
    default_properties: tuple[str, ...]


class _Scenario(Protocol):
    """What the resolvers read of a :class:`~save_odd.domain.protocol.DomainScenario`."""

    @property
    def properties(self) -> tuple[str, ...]: ...


def resolve_properties(
    domain: _Domain, scenario: _Scenario, given: Sequence[str] | None = None
) -> tuple[str, ...]:
    """The properties a run checks: ``given``, else the scenario's, else the domain's default.

    The one fallback rule of the design study, the deployment, ``serve`` and the campaigns:
    a scenario of one domain never falls back to another domain's properties.
    """
    return tuple(given or scenario.properties or domain.default_properties)


# -- look-ahead and mitigations ------------------------------------------------------------------

DEFAULT_LOOKAHEAD_S = 10.0
"""How far ahead (s) a deployment predicts the blocked-situation check on a domain that names
no look-ahead of its own (``default_lookahead_s``)."""
MARITIME_LOOKAHEAD_S = 10.0
"""The maritime look-ahead: ten seconds of a MASS on straight courses."""
DRIVING_LOOKAHEAD_S = 3.0
"""The driving look-ahead: three seconds at constant velocities (highway headways are 1-2 s)."""

MARITIME_MITIGATION = "slow-down"
"""The maritime default mitigation: among the fewest failures in every comparison measured, the
predictive one included (docs/maritime.md has what each one does to f1 and f2)."""
DRIVING_MITIGATION = "larger-gap"
"""The driving default mitigation: the time headway is what f1 watches, and a larger desired
gap keeps the ego's lane and speed otherwise."""


DRIVING_SELECTION: SelectionMethod = "robust"
"""The driving selection: robust, not the twin. The twin simulates every candidate
:attr:`~save_odd.runtime.RuntimeConfig.twin_episodes` episodes in each world seen, and on
highway-env one design's 32 episodes of 40 steps took 86 s (2 shared cores, load 3): minutes
per world for a handful of designs, longer than the 40 s deployment it would serve."""


def lookahead_s(domain: object, given: float | None = None) -> float:
    """The look-ahead of a deployment: ``given``, else the domain's ``default_lookahead_s``.

    Raises:
        ScenarioError: The look-ahead is negative or not a number.
    """
    value = float(
        given if given is not None else getattr(domain, "default_lookahead_s", DEFAULT_LOOKAHEAD_S)
    )
    if not value >= 0:
        raise ScenarioError(f"lookahead_s must be >= 0, got {value}")
    return value


# -- portfolio ---------------------------------------------------------------------------------

AUTO_DESIGNS = 4
"""Designs ``--designs auto`` samples for a domain without a :func:`portfolio` of its own."""
AUTO_EPISODES = 16
"""Episodes per design (and per stress world) of the ``--designs auto`` study."""


def portfolio(domain: object) -> tuple[str, ...]:
    """The designs (labels) ``--designs auto`` studies: the domain's ``portfolio``, else none.

    A domain's portfolio spans its design space (efficient to cautious); without one the
    study samples :data:`AUTO_DESIGNS` designs.
    """
    return tuple(str(d) for d in getattr(domain, "portfolio", ()))


def agent_noun(domain: object) -> str:
    """What one system of the domain is called in reports: its ``agent`` (``ship``), else ``agent``.

    Campaign reports count ship-episodes at sea and vehicle-episodes on the road.

    >>> agent_noun(object())
    'agent'
    """
    return str(getattr(domain, "agent", "agent"))


def stress_worlds(domain: object) -> tuple[tuple[str, ...], ...]:
    """The held-out stress worlds of ``--designs auto``: the domain's ``stress_worlds``.

    Perturbation texts per world; the study also simulates every design in each (none when
    the domain has none).
    """
    return tuple(tuple(str(t) for t in w) for w in getattr(domain, "stress_worlds", ()))


def check_mitigation(
    known: Sequence[str], name: str, *, domain: str, option: str | None = None
) -> str:
    """``name`` if it is one of the ``known`` mitigations of ``domain`` (one line otherwise).

    Args:
        known: The domain's mitigations.
        name: The one asked for.
        domain: The domain's name (for the message).
        option: The command-line option that named it (the message then starts with it).

    Raises:
        ScenarioError: ``name`` is not among ``known``.
    """
    if name in known:
        return name
    listed = ", ".join(known)
    if option is not None:
        raise ScenarioError(f"{option} must be one of {listed} (the {domain} domain); got {name!r}")
    raise ScenarioError(f"unknown mitigation {name!r} of the {domain} domain (known: {listed})")


# -- step limits ----------------------------------------------------------------------------------

MAX_STEPS = 100_000
"""Most steps per episode (``horizon_s / time_step_s``) unless a domain's scenario says less."""

MAX_EPISODES = 1_000_000
"""Most episodes one trace table simulates unless the domain allows fewer."""


def step_limit(scenario: object) -> int:
    """The most steps one episode of ``scenario`` may take (its class's ``max_steps``)."""
    return int(getattr(type(scenario), "max_steps", MAX_STEPS))


def check_steps(scenario: object, steps: int, *, what: str = "steps") -> int:
    """``steps`` if one episode of ``scenario`` may take that many (one line otherwise).

    Raises:
        ScenarioError: ``steps`` is below 1 or above :func:`step_limit`.
    """
    limit = step_limit(scenario)
    if not 1 <= steps <= limit:
        raise ScenarioError(f"{what} must be 1 to {limit:,}, got {steps}")
    return steps


# -- seeds ----------------------------------------------------------------------------------------


def stream_seed(seed: int, *key: int) -> int:
    """The seed of the stream ``key`` of a run seeded ``seed``: ``SeedSequence(seed, key)``.

    Streams of different keys (replicates, batches) are independent and never coincide,
    unlike ``seed + k``, which runs into the next stream once ``k`` is large.

    >>> stream_seed(0, 1) == stream_seed(0, 1) != stream_seed(0, 2)
    True
    """
    return int(np.random.SeedSequence(seed, spawn_key=key).generate_state(1)[0])


def design_seed(seed: int, index: int) -> int:
    """The simulation seed of design ``index`` in a study seeded ``seed``.

    ``seed + 1000 (index + 1)``: the design study's recorded results (the regression data of
    ``tests/domain/data``, the figures of docs/) are made with it, so it stays; the batches of
    one design's simulation are spawned from it (:func:`batch_seed`), never ``+ b``.
    """
    return seed + 1000 * (index + 1)


def batch_seed(seed: int, batch: int) -> int:
    """The seed of batch ``batch`` of a simulation seeded ``seed``.

    The first batch runs on ``seed`` itself (every run of one batch keeps its numbers); the
    others on :func:`stream_seed` ``(seed, batch)``, so no batch of one design meets another
    design's seed however many batches there are.
    """
    return seed if batch == 0 else stream_seed(seed, batch)


# -- output names ---------------------------------------------------------------------------------

DESIGNS_FOLDER = "designs"
"""The design study's folder inside a deployment's run folder (``--designs auto``)."""
REPORT_FILE = "report.json"
"""The design study's report (what ``load_portfolio`` reads)."""


def design_name(index: int) -> str:
    """The name of design ``index`` in a portfolio: ``design_00``, ``design_01``, ..."""
    return f"design_{index:02d}"


def design_scg_file(index: int) -> str:
    """The file the SCG of design ``index`` is saved in (relative to the study's folder)."""
    return f"{design_name(index)}.scg.json"
