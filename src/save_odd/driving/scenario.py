"""The driving scenario YAML: road, traffic, frequencies, thresholds, perturbations, properties."""

from __future__ import annotations

import math
from collections.abc import Collection
from pathlib import Path
from typing import Annotated, Literal, Self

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

from save_odd.domain.protocol import Perturbation
from save_odd.driving.perturbations import (
    DrivingPerturbation,
    PerturbationKind,
    perturbation_problem,
)
from save_odd.errors import ScenarioError
from save_odd.io.numbers import SEED, Limits
from save_odd.io.yaml_lines import (
    LocatedYaml,
    describe_validation_error,
    load_located_yaml,
    read_located_yaml,
)

__all__ = [
    "MAX_STEPS",
    "DrivingScenario",
    "MitigationSpec",
    "PerturbationSpec",
    "ThresholdSpec",
    "TrafficSpec",
    "load_scenario_string",
    "read_scenario",
]

MAX_STEPS = 100_000
"""Most policy steps per episode (``horizon_s / time_step_s``)."""

Positive = Annotated[float, AfterValidator(Limits(gt=0))]
"""A finite number > 0."""
NonNegative = Annotated[float, AfterValidator(Limits(ge=0))]
"""A finite number >= 0."""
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
"""A PCTL property, e.g. ``P<=0.1 [ F<=10 "f2" ]`` (checked when the scenario is read)."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class TrafficSpec(_Model):
    """The other vehicles: highway-env IDM/MOBIL vehicles with these parameters.

    ``speed_ms`` is the range their initial and desired speeds are drawn from, uniformly.
    """

    speed_ms: tuple[float, float] = (20.0, 26.0)
    time_gap_s: Positive = 1.5
    accel_ms2: Positive = 3.0
    decel_ms2: Positive = 5.0
    politeness: Annotated[float, AfterValidator(Limits(ge=0, le=1))] = 0.0
    lane_change_gain_ms2: NonNegative = 0.2

    @field_validator("speed_ms")
    @classmethod
    def _range(cls, v: tuple[float, float], info: ValidationInfo) -> tuple[float, float]:
        lo, hi = v
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi <= 60):
            raise ValueError(f"{info.field_name} must be [low, high] with 0 < low <= high <= 60")
        return v


class ThresholdSpec(_Model):
    """Failure thresholds and what the ego perceives.

    Attributes:
        headway_s: f1: the time headway to the leader in the ego's lane falls below this.
        perception_m: The ego perceives vehicles within this longitudinal distance, ahead and
            behind (``density``; the leader of ``headway_s`` / ``ttc_s``).
    """

    headway_s: Positive = 1.0
    perception_m: Positive = 60.0


class MitigationSpec(_Model):
    """How strong the mitigations are (the deployment's ``larger-gap`` and ``slow-down``).

    Attributes:
        larger_gap_s: ``larger-gap`` adds this to the design's desired time gap.
        slow_down_ms: ``slow-down`` lowers the design's desired speed by this.
    """

    larger_gap_s: Positive = 1.0
    slow_down_ms: Positive = 5.0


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

    def to_perturbation(self) -> DrivingPerturbation:
        """The runtime perturbation."""
        return DrivingPerturbation(name=self.name, factor=self.factor, at_s=self.at_s)


class DrivingScenario(_Model):
    """A driving scenario: highway-env's highway with an IDM/MOBIL ego among seeded traffic.

    ``time_step_s`` is the policy period (one step of the traces and of ``F<=k``);
    ``simulation_frequency`` (Hz) integrates the dynamics ``simulation_frequency x
    time_step_s`` times per step, a whole number.
    """

    domain: Literal["driving"] = "driving"
    name: str = "scenario"
    odd: str = "odd.yaml"
    seed: Seed = 0
    time_step_s: Positive = 1.0
    horizon_s: Positive = 40.0
    simulation_frequency: int = Field(default=5, ge=1, le=100)
    lanes: int = Field(default=3, ge=2, le=6)
    vehicles_count: int = Field(default=15, ge=1, le=100)
    vehicles_density: Annotated[float, AfterValidator(Limits(gt=0, le=10))] = 1.0
    traffic: TrafficSpec = TrafficSpec()
    thresholds: ThresholdSpec = ThresholdSpec()
    mitigation: MitigationSpec = MitigationSpec()
    perturbations: tuple[PerturbationSpec, ...] = ()
    properties: tuple[PropertyText, ...] = ()
    source: str = Field(default="<string>", exclude=True)

    @model_validator(mode="after")
    def _steps(self) -> DrivingScenario:
        frames = self.simulation_frequency * self.time_step_s
        if abs(frames - round(frames)) > 1e-9 or round(frames) < 1:
            raise ValueError(
                f"simulation_frequency x time_step_s must be a whole number >= 1, got "
                f"{self.simulation_frequency} x {self.time_step_s:g} = {frames:g}"
            )
        if self.horizon_s < self.time_step_s:
            raise ValueError("horizon_s must be at least one time step")
        if self.horizon_s / self.time_step_s > MAX_STEPS + 0.5:
            raise ValueError(f"horizon_s / time_step_s must be at most {MAX_STEPS:,} steps")
        for i, p in enumerate(self.perturbations):
            if p.at_s >= self.horizon_s:
                raise ValueError(
                    f"perturbations[{i}] ({p.name}) starts at {p.at_s:g} s, not before the "
                    f"horizon of {self.horizon_s:g} s: it would never act"
                )
        return self

    @property
    def steps(self) -> int:
        """Policy steps per episode (``horizon_s / time_step_s``, rounded)."""
        return max(1, round(self.horizon_s / self.time_step_s))

    @property
    def frames(self) -> int:
        """Simulation frames per policy step."""
        return round(self.simulation_frequency * self.time_step_s)

    def odd_path(self) -> Path:
        """The ODD file, relative to the scenario file's folder."""
        p = Path(self.odd)
        if p.is_absolute() or self.source.startswith("<"):
            return p
        return Path(self.source).parent / p

    def perturbation_list(self) -> list[Perturbation]:
        """The perturbations of the file, in its order."""
        return [p.to_perturbation() for p in self.perturbations]

    def without_perturbations(self, names: Collection[str] | None = None) -> Self:
        """A copy without the perturbations named (None: without any)."""
        kept = () if names is None else tuple(p for p in self.perturbations if p.name not in names)
        return self.model_copy(update={"perturbations": kept})


def _validate(located: LocatedYaml) -> DrivingScenario:
    if not isinstance(located.data, dict):
        raise ScenarioError(f"{located.source}: expected a mapping (a driving scenario)")
    try:
        return DrivingScenario.model_validate({**located.data, "source": located.source})
    except ValidationError as exc:
        raise ScenarioError(describe_validation_error(located, exc)) from None


def load_scenario_string(text: str, *, source: str = "<string>") -> DrivingScenario:
    r"""Parse a driving scenario from YAML text (errors name source, line and field).

    Raises:
        ScenarioError: The text is not YAML or not a valid scenario.

    Examples:
        >>> sc = load_scenario_string("name: x\nhorizon_s: 10\nsimulation_frequency: 5")
        >>> sc.steps, sc.frames
        (10, 5)
    """
    return _validate(load_located_yaml(text, source=source, error=ScenarioError))


def read_scenario(path: str | Path) -> DrivingScenario:
    """Read and validate a driving scenario YAML file.

    Raises:
        ScenarioError: The file cannot be read or is malformed (the message names file, line
            and field).
    """
    return _validate(read_located_yaml(path, what="scenario file", error=ScenarioError))
