"""The maritime scenario YAML: vessels per type, ranges, perception, thresholds, time step."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, ClassVar, Literal

from pydantic import AfterValidator, Field, ValidationInfo, field_validator, model_validator

from save_odd.domain.defaults import MAX_STEPS
from save_odd.domain.scenario import (
    Fraction,
    NonNegative,
    PerturbationSpecBase,
    Positive,
    ScenarioBase,
)
from save_odd.domain.scenario import SpecModel as _Model
from save_odd.io.numbers import Limits
from save_odd.io.perturbation import PerturbationRecord
from save_odd.maritime.perturbations import (
    Perturbation,
    PerturbationKind,
)

__all__ = [
    "MAX_STEPS",
    "MassSpec",
    "PerturbationSpec",
    "RegimeSpec",
    "Scenario",
    "ThresholdSpec",
    "VesselTypeSpec",
    "load_scenario_string",
    "read_scenario",
]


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


class RegimeSpec(_Model):
    """One traffic regime: the share of episodes in it and how many vessels of each type sail.

    Real traffic is overdispersed (an empty sea most of the time, a crowded harbour now and
    then); a sea with one fixed count per type cannot be both. Each episode draws a regime by
    ``share``; a type's active vessels are its ``counts`` entry (at most the type's ``count``,
    which sets the slots; a type not named sails its ``count``), a fractional part being one
    more vessel with that probability, so a regime's mean is what the file says.
    """

    share: Fraction
    counts: dict[Literal["A", "B"], Annotated[float, AfterValidator(Limits(ge=0, le=64))]] = Field(
        default_factory=dict
    )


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


class PerturbationSpec(PerturbationSpecBase):
    """A maritime perturbation as written in the scenario file (``name``, ``factor``, ``at_s``)."""

    name: PerturbationKind

    runtime: ClassVar[type[PerturbationRecord]] = Perturbation


class Scenario(ScenarioBase):
    """A whole scenario: world, MASS, vessel types, thresholds, time step, horizon, requirements.

    ``domain`` is always ``maritime`` (:mod:`save_odd.domain.registry` reads it; a file
    without it is maritime); the fields every domain shares are :class:`ScenarioBase`'s.
    """

    expected: ClassVar[str] = "a mapping with vessels, mass, thresholds"

    domain: Literal["maritime"] = "maritime"
    horizon_s: Positive = 600.0
    world_m: Annotated[float, AfterValidator(Limits(gt=0, le=1e6))] = 6000.0
    """Side of the square sea area: at most 1,000 km (beyond, positions lose their metres)."""
    spawn_clearance_m: NonNegative = 600.0
    mass: MassSpec = MassSpec()
    vessels: dict[Literal["A", "B"], VesselTypeSpec]
    thresholds: ThresholdSpec = ThresholdSpec()
    perturbations: tuple[PerturbationSpec, ...] = ()
    regimes: tuple[RegimeSpec, ...] = ()
    """Traffic regimes episodes are drawn from (none: every episode sails each type's count)."""

    @model_validator(mode="after")
    def _types(self) -> Scenario:
        if set(self.vessels) != {"A", "B"}:
            raise ValueError("vessels must define both types A and B")
        return self

    @model_validator(mode="after")
    def _regimes(self) -> Scenario:
        if not self.regimes:
            return self
        total = sum(r.share for r in self.regimes)
        if abs(total - 1.0) > 1e-6:
            raise ValueError(f"regimes: the shares must sum to 1, got {total:.6g}")
        for k, regime in enumerate(self.regimes):
            for name, n in regime.counts.items():
                if n > self.vessels[name].count:
                    raise ValueError(
                        f"regimes[{k}].counts.{name}: {n:g} vessels, more than vessels.{name}"
                        f".count ({self.vessels[name].count}), which sets the slots"
                    )
        return self

    def regime_counts(self) -> tuple[tuple[float, ...], tuple[tuple[float, float], ...]]:
        """``(shares, (count A, count B) per regime)``; one regime of the counts when none."""
        own = (float(self.vessels["A"].count), float(self.vessels["B"].count))
        if not self.regimes:
            return (1.0,), (own,)
        return (
            tuple(float(r.share) for r in self.regimes),
            tuple(
                (float(r.counts.get("A", own[0])), float(r.counts.get("B", own[1])))
                for r in self.regimes
            ),
        )

    def perturbation_list(self) -> list[Perturbation]:  # type: ignore[override]
        """The perturbations of the file, as runtime objects."""
        return [Perturbation(p.name, p.factor, p.at_s) for p in self.perturbations]


def load_scenario_string(text: str, *, source: str = "<string>") -> Scenario:
    """Parse a scenario from YAML text (errors name source, line and field).

    Raises:
        ScenarioError: The text is not valid YAML or not a valid scenario.
    """
    return Scenario.from_text(text, source=source)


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
    return Scenario.read(path)
