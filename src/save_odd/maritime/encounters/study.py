"""Encounter sets as a scenario: the design study, ``simulate`` and RQ1 on Imazu's or DNV's cases.

A scenario file with ``encounters:`` (files, folders or ``*`` patterns, relative to the file)
instead of ``vessels:`` is an :class:`EncounterScenario`. Its simulator,
:class:`EncounterSimulator`, plays the cases in turn with the MASS in own ship's slot: episode
``e`` starts with case ``e mod N`` and, when a case ends (the MASS at its goal, the case's
horizon) or fails (a failure ends a trace episode, as in every simulator), goes on with the
next case. The cases are deterministic, so the seed changes nothing. The generic trace
recorder and design study then run on it as on random traffic, and ``save-odd experiment rq1
--designs`` on the study's SCGs. A deployment is refused: the targets are scripted, no
mitigation can change their runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import ClassVar, Literal, Self

import numpy as np
from numpy.typing import NDArray
from pydantic import model_validator

from save_odd.domain.protocol import Design, FleetStep, Perturbation
from save_odd.domain.scenario import Positive, ScenarioBase
from save_odd.domain.simulated import EpisodeBatch
from save_odd.errors import ScenarioError
from save_odd.maritime.controller import ControllerDesign
from save_odd.maritime.encounters.case import EncounterCase
from save_odd.maritime.encounters.files import encounter_files
from save_odd.maritime.encounters.run import run_case
from save_odd.maritime.scenario import MassSpec, PerturbationSpec, ThresholdSpec

__all__ = ["MAX_CASES", "EncounterScenario", "EncounterSimulator"]

MAX_CASES = 1000
"""The most encounter cases one scenario may name (each is simulated once per design)."""
_PATTERN = frozenset("*?[")


class EncounterScenario(ScenarioBase):
    """A maritime scenario whose world is a set of encounter cases, not random traffic.

    ``encounters`` lists encounter files (colav-simulator YAML or DNV traffic-situation JSON),
    folders of them, or ``*`` patterns (``encounters/imazu*.yaml``; no ``**``), relative to the
    scenario file; the MASS and the failure thresholds are the random-traffic scenario's
    fields. ``horizon_s`` is one trace episode (the cases run in turn within it); the file takes
    no perturbations.
    """

    expected: ClassVar[str] = "a mapping with encounters, mass, thresholds"

    domain: Literal["maritime"] = "maritime"
    horizon_s: Positive = 2000.0
    mass: MassSpec = MassSpec()
    thresholds: ThresholdSpec = ThresholdSpec()
    encounters: tuple[str, ...]
    perturbations: tuple[PerturbationSpec, ...] = ()

    @model_validator(mode="after")
    def _encounters(self) -> Self:
        if not self.encounters:
            raise ValueError("encounters: name at least one file, folder or pattern")
        for k, entry in enumerate(self.encounters):
            if "**" in entry:
                raise ValueError(f"encounters[{k}]: {entry!r}: '**' is not allowed")
        if self.perturbations:
            raise ValueError(
                "perturbations: an encounter set takes none (its targets are scripted)"
            )
        return self

    def case_paths(self) -> list[Path]:
        """The files and folders ``encounters`` names, patterns expanded (sorted), in order.

        Raises:
            ScenarioError: A pattern matches nothing.
        """
        base = Path() if self.source.startswith("<") else Path(self.source).parent
        out: list[Path] = []
        for entry in self.encounters:
            p = Path(entry)
            if not _PATTERN.intersection(entry):
                out.append(p if p.is_absolute() else base / p)
                continue
            root, pattern = (
                (Path(p.anchor), str(p.relative_to(p.anchor))) if p.is_absolute() else (base, entry)
            )
            found = sorted(root.glob(pattern))
            if not found:
                raise ScenarioError(f"{self.source}: encounters: {entry!r} matches no file")
            out.extend(found)
        return out

    def cases(self) -> list[EncounterCase]:
        """Every case, in the order of :meth:`case_paths` (one line naming a wrong file).

        Raises:
            ScenarioError: A file is missing or wrong, a folder holds none, or there are more
                than :data:`MAX_CASES`.
        """
        cases = encounter_files(self.case_paths())
        if len(cases) > MAX_CASES:
            raise ScenarioError(
                f"{self.source}: encounters: {len(cases):,} cases, more than {MAX_CASES:,}"
            )
        return cases


class EncounterSimulator(EpisodeBatch[EncounterScenario]):
    """The domain interface's vectorised simulator over an encounter set (module docstring).

    Every case is run once per design (:func:`~save_odd.maritime.encounters.run.run_case`)
    when the simulator is made or its controller changes; stepping reads those runs.
    """

    def __init__(
        self,
        scenario: EncounterScenario,
        design: ControllerDesign,
        episodes: int,
        seed: int = 0,
        perturbations: Sequence[Perturbation] | None = None,
    ) -> None:
        if perturbations:
            raise ScenarioError(
                f"scenario {scenario.name!r}: an encounter set takes no perturbations, got "
                f"{', '.join(p.spec() for p in perturbations)}"
            )
        super().__init__(scenario, episodes)
        self._cases = scenario.cases()
        self.set_controller(design)
        self.reset(seed=seed)

    def set_controller(self, design: Design) -> None:
        """Run every case with ``design`` (a maritime controller); each episode restarts its case.

        The runs are kept end to end (one array per observation, ``_start``/``_end`` per case),
        so a step is an index per episode.
        """
        if not isinstance(design, ControllerDesign):
            raise ScenarioError(f"design {design.label!r} is not a maritime controller")
        sc = self.scenario
        runs = [
            run_case(case, design, mass=sc.mass, thresholds=sc.thresholds, dt=self.dt)
            for case in self._cases
        ]
        lengths = np.array([len(r.t) for r in runs], dtype=np.int64)
        self._end = np.cumsum(lengths)
        self._start = self._end - lengths
        self._observed = {
            name: np.concatenate([r.observed[name] for r in runs]) for name in runs[0].observed
        }
        self._failure = np.concatenate([r.failure for r in runs])
        if hasattr(self, "_case"):
            self._at = self._start[self._case]

    def reset(self, *, seed: int | None = None) -> FleetStep:
        """Episode ``e`` back at the start of case ``e mod N`` (the seed changes nothing)."""
        self._case = np.arange(self._n) % len(self._cases)
        self._at = self._start[self._case]
        self._step = 0
        return self._observe()

    def step(self, action: NDArray[np.int8] | None = None) -> FleetStep:
        """The observation of the state this step starts from; then every episode moves on.

        ``action`` is ignored: the runs are fixed once the controller is (no mitigation acts).
        """
        obs = self._observe()
        self._at = self._at + 1
        done = (obs.failure != 0) | (self._at >= self._end[self._case])  # the next case
        self._case[done] = (self._case[done] + 1) % len(self._cases)
        self._at[done] = self._start[self._case[done]]
        self._step += 1
        return obs

    def _observe(self) -> FleetStep:
        values = {name: column[self._at] for name, column in self._observed.items()}
        return FleetStep(step=self._step, values=values, failure=self._failure[self._at])
