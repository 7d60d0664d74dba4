"""The driving scenario YAML: road, traffic, frequencies, thresholds, perturbations, properties."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, ClassVar, Literal

from pydantic import AfterValidator, Field, ValidationInfo, field_validator, model_validator

from save_odd.domain.defaults import MAX_STEPS
from save_odd.domain.scenario import NonNegative, PerturbationSpecBase, Positive, ScenarioBase
from save_odd.domain.scenario import SpecModel as _Model
from save_odd.driving.perturbations import (
    DrivingPerturbation,
    PerturbationKind,
)
from save_odd.io.numbers import Limits
from save_odd.io.perturbation import PerturbationRecord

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


class PerturbationSpec(PerturbationSpecBase):
    """A driving perturbation as written in the scenario file (``name``, ``factor``, ``at_s``)."""

    name: PerturbationKind

    runtime: ClassVar[type[PerturbationRecord]] = DrivingPerturbation


class DrivingScenario(ScenarioBase):
    """A driving scenario: highway-env's highway with an IDM/MOBIL ego among seeded traffic.

    ``time_step_s`` is the policy period (one step of the traces and of ``F<=k``);
    ``simulation_frequency`` (Hz) integrates the dynamics ``simulation_frequency x
    time_step_s`` times per step, a whole number. The fields every domain shares are
    :class:`~save_odd.domain.scenario.ScenarioBase`'s.
    """

    expected: ClassVar[str] = "a mapping (a driving scenario)"

    domain: Literal["driving"] = "driving"
    horizon_s: Positive = 40.0
    simulation_frequency: int = Field(default=5, ge=1, le=100)
    lanes: int = Field(default=3, ge=2, le=6)
    vehicles_count: int = Field(default=15, ge=1, le=100)
    vehicles_density: Annotated[float, AfterValidator(Limits(gt=0, le=10))] = 1.0
    traffic: TrafficSpec = TrafficSpec()
    thresholds: ThresholdSpec = ThresholdSpec()
    mitigation: MitigationSpec = MitigationSpec()
    perturbations: tuple[PerturbationSpec, ...] = ()

    @model_validator(mode="after")
    def _frames(self) -> DrivingScenario:
        frames = self.simulation_frequency * self.time_step_s
        if abs(frames - round(frames)) > 1e-9 or round(frames) < 1:
            raise ValueError(
                f"simulation_frequency x time_step_s must be a whole number >= 1, got "
                f"{self.simulation_frequency} x {self.time_step_s:g} = {frames:g}"
            )
        return self

    @property
    def frames(self) -> int:
        """Simulation frames per policy step."""
        return round(self.simulation_frequency * self.time_step_s)


def load_scenario_string(text: str, *, source: str = "<string>") -> DrivingScenario:
    r"""Parse a driving scenario from YAML text (errors name source, line and field).

    Raises:
        ScenarioError: The text is not YAML or not a valid scenario.

    Examples:
        >>> sc = load_scenario_string("name: x\nhorizon_s: 10\nsimulation_frequency: 5")
        >>> sc.steps, sc.frames
        (10, 5)
    """
    return DrivingScenario.from_text(text, source=source)


def read_scenario(path: str | Path) -> DrivingScenario:
    """Read and validate a driving scenario YAML file.

    Raises:
        ScenarioError: The file cannot be read or is malformed (the message names file, line
            and field).
    """
    return DrivingScenario.read(path)
