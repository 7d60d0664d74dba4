"""The maritime scenario YAML: vessels per type, ranges, perception, thresholds, time step."""

from __future__ import annotations

import math
from collections.abc import Collection
from pathlib import Path
from typing import Annotated, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from save_odd.errors import ScenarioError
from save_odd.io.numbers import SEED, Limits
from save_odd.io.yaml_lines import (
    LocatedYaml,
    describe_validation_error,
    load_located_yaml,
    read_located_yaml,
)
from save_odd.maritime.perturbations import (
    Perturbation,
    PerturbationKind,
    perturbation_problem,
)

__all__ = [
    "MAX_STEPS",
    "MassSpec",
    "PerturbationSpec",
    "Scenario",
    "ThresholdSpec",
    "VesselTypeSpec",
    "load_scenario_string",
    "read_scenario",
]

MAX_STEPS = 100_000
"""Most simulation steps per episode (``horizon_s / time_step_s``)."""

Positive = Annotated[float, AfterValidator(Limits(gt=0))]
"""A finite number > 0 (the same check as the CLI's numeric options)."""
NonNegative = Annotated[float, AfterValidator(Limits(ge=0))]
"""A finite number >= 0."""
Fraction = Annotated[float, AfterValidator(Limits(gt=0, le=1))]
"""A finite number in (0, 1]."""
Seed = Annotated[int, AfterValidator(SEED)]
"""A whole number in [0, 2^63 - 1], as ``--seed``."""


def _check_property(text: str) -> str:
    from save_odd.errors import PropertyParseError
    from save_odd.pctl.parser import parse_property

    try:
        parse_property(text)
    except PropertyParseError as exc:
        raise ValueError(f"not a PCTL property ({exc})") from None
    return text


PropertyText = Annotated[str, AfterValidator(_check_property)]
"""A PCTL property, e.g. ``P<=0.2 [ F<=120 "f1" ]`` (checked when the scenario is read)."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _check_range(v: tuple[float, float], name: str) -> tuple[float, float]:
    lo, hi = v
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise ValueError(f"{name} must be [low, high] with 0 < low <= high, got [{lo}, {hi}]")
    return v


class VesselTypeSpec(_Model):
    """One crewed vessel type: how many, and the ranges each vessel's parameters are drawn from."""

    count: int = Field(ge=0, le=64)
    length_m: tuple[float, float]
    max_speed_ms: tuple[float, float]
    cruise_fraction: tuple[float, float] = (0.6, 0.9)
    turn_rate_dps: tuple[float, float]
    perception_m: tuple[float, float]
    accel_ms2: Positive = 0.1
    give_way_turn_deg: Positive = 30.0
    give_way_slowdown: Fraction = 1.0
    risk_dcpa_m: Positive = 300.0
    risk_tcpa_s: Positive = 300.0
    emergency_tcpa_s: Positive = 60.0
    avoid_hold_s: NonNegative = 30.0

    @field_validator("length_m", "max_speed_ms", "turn_rate_dps", "perception_m")
    @classmethod
    def _ranges(cls, v: tuple[float, float], info: ValidationInfo) -> tuple[float, float]:
        return _check_range(v, str(info.field_name))

    @field_validator("cruise_fraction")
    @classmethod
    def _fraction(cls, v: tuple[float, float]) -> tuple[float, float]:
        _check_range(v, "cruise_fraction")
        if v[1] > 1:
            raise ValueError(f"cruise_fraction must lie in (0, 1], got {list(v)}")
        return v


class MassSpec(_Model):
    """The autonomous surface ship (MASS)."""

    length_m: Positive = 30.0
    max_speed_ms: Positive = 6.0
    cruise_speed_ms: Positive = 5.0
    turn_rate_dps: Positive = 5.0
    accel_ms2: Positive = 0.15
    max_decel_ms2: Positive = 0.4
    perception_m: Positive = 1500.0
    repulsion_range_m: Positive = 800.0
    lookahead_s: NonNegative = 60.0
    goal_tolerance_m: Positive = 150.0

    @model_validator(mode="after")
    def _speeds(self) -> MassSpec:
        if self.cruise_speed_ms > self.max_speed_ms:
            raise ValueError("cruise_speed_ms must not exceed max_speed_ms")
        return self


class ThresholdSpec(_Model):
    """Failure thresholds."""

    reaction_time_s: Positive = 20.0
    near_collision_m: Positive = 100.0
    collision_margin_m: NonNegative = 20.0
    crash_stop_ttc_s: Positive = 60.0


class PerturbationSpec(_Model):
    """A perturbation as written in the scenario file (``name``, ``factor``, ``at_s``)."""

    name: PerturbationKind
    factor: float
    at_s: float = 0.0

    @model_validator(mode="after")
    def _rules(self) -> PerturbationSpec:
        problem = perturbation_problem(self.name, self.factor, self.at_s)
        if problem is not None:
            raise ValueError(problem)
        return self

    def to_perturbation(self) -> Perturbation:
        """The runtime :class:`~save_odd.maritime.perturbations.Perturbation`."""
        return Perturbation(name=self.name, factor=self.factor, at_s=self.at_s)


class Scenario(_Model):
    """A whole scenario: world, MASS, vessel types, thresholds, time step, horizon, requirements.

    ``domain`` is always ``maritime`` (:mod:`save_odd.domain.registry` reads it; a file
    without it is maritime). ``properties`` are the case study's PCTL requirements (checked
    by ``save-odd design`` and monitored by ``save-odd deploy`` unless ``--property``
    overrides them); each must parse.
    """

    domain: Literal["maritime"] = "maritime"
    name: str = "scenario"
    odd: str = "odd.yaml"
    seed: Seed = 0
    time_step_s: Positive = 1.0
    horizon_s: Positive = 600.0
    world_m: Annotated[float, AfterValidator(Limits(gt=0, le=1e6))] = 6000.0
    """Side of the square sea area: at most 1,000 km (beyond, positions lose their metres)."""
    spawn_clearance_m: NonNegative = 600.0
    mass: MassSpec = MassSpec()
    vessels: dict[Literal["A", "B"], VesselTypeSpec]
    thresholds: ThresholdSpec = ThresholdSpec()
    perturbations: tuple[PerturbationSpec, ...] = ()
    properties: tuple[PropertyText, ...] = ()
    source: str = Field(default="<string>", exclude=True)

    @model_validator(mode="after")
    def _types(self) -> Scenario:
        if set(self.vessels) != {"A", "B"}:
            raise ValueError("vessels must define both types A and B")
        if self.horizon_s < self.time_step_s:
            raise ValueError("horizon_s must be at least one time step")
        if self.horizon_s / self.time_step_s > MAX_STEPS + 0.5:
            steps = self.horizon_s / self.time_step_s
            raise ValueError(
                f"horizon_s / time_step_s must be at most {MAX_STEPS:,} steps, got "
                f"{self.horizon_s:g} / {self.time_step_s:g} = {steps:,.0f}"
            )
        for i, p in enumerate(self.perturbations):
            if p.at_s >= self.horizon_s:
                raise ValueError(
                    f"perturbations[{i}] ({p.name}) starts at {p.at_s:g} s, not before the "
                    f"horizon of {self.horizon_s:g} s: it would never act"
                )
        return self

    @property
    def steps(self) -> int:
        """Steps per episode (``horizon_s / time_step_s``, rounded)."""
        return max(1, round(self.horizon_s / self.time_step_s))

    def odd_path(self) -> Path:
        """The ODD file, relative to the scenario file's folder."""
        p = Path(self.odd)
        if p.is_absolute() or self.source.startswith("<"):
            return p
        return Path(self.source).parent / p

    def perturbation_list(self) -> list[Perturbation]:
        """The perturbations of the file, as runtime objects."""
        return [p.to_perturbation() for p in self.perturbations]

    def without_perturbations(self, names: Collection[str] | None = None) -> Scenario:
        """A copy without the perturbations named (None: without any)."""
        kept = () if names is None else tuple(p for p in self.perturbations if p.name not in names)
        return self.model_copy(update={"perturbations": kept})


def _validate(located: LocatedYaml) -> Scenario:
    if not isinstance(located.data, dict):
        raise ScenarioError(f"{located.source}: expected a mapping with vessels, mass, thresholds")
    try:
        return Scenario.model_validate({**located.data, "source": located.source})
    except ValidationError as exc:
        raise ScenarioError(describe_validation_error(located, exc)) from None


def load_scenario_string(text: str, *, source: str = "<string>") -> Scenario:
    """Parse a scenario from YAML text (errors name source, line and field).

    Raises:
        ScenarioError: The text is not valid YAML or not a valid scenario.
    """
    return _validate(load_located_yaml(text, source=source, error=ScenarioError))


def read_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario YAML file.

    Args:
        path: The file.

    Returns:
        The scenario; its ``odd`` path is resolved relative to the file's folder.

    Raises:
        ScenarioError: The file cannot be read or is malformed (the message names file, line
            and field).
    """
    return _validate(read_located_yaml(path, what="scenario file", error=ScenarioError))
