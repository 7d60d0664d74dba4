"""The ego's design-time controllers: IDM (longitudinal) and MOBIL (lane change) parameters."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from save_odd.errors import ScenarioError

__all__ = ["DESIGN_RANGES", "PARAMETERS", "DrivingDesign", "parse_design", "sample_designs"]

_RANGES: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {
    # parameter: (its design range, the range it must lie in to be driven at all)
    "time_gap_s": ((0.3, 2.0), (0.1, 10.0)),
    "decel_ms2": ((2.0, 6.0), (0.5, 10.0)),
    "accel_ms2": ((1.0, 2.0), (0.1, 6.0)),
    "speed_ms": ((22.0, 30.0), (1.0, 60.0)),
    "politeness": ((0.0, 1.0), (0.0, 1.0)),
    "lane_change_gain_ms2": ((0.05, 0.6), (0.0, 5.0)),
}
"""Every design parameter, in the order its label writes them, with its two ranges."""

PARAMETERS: tuple[str, ...] = tuple(_RANGES)
"""The design's parameters, in the order its label writes them."""

DESIGN_RANGES: dict[str, tuple[float, float]] = {name: r[0] for name, r in _RANGES.items()}
"""What :func:`sample_designs` draws each parameter from, uniformly (the design space): IDM's
desired time gap around highway-env's 1.5 s, a deceleration limit around its 5 m/s² (from a
comfort-first controller to hard braking; at most the acceleration's range), a maximum
acceleration, a desired speed up to the road's 30 m/s limit, and MOBIL's politeness
and lane-change threshold around its 0 and 0.2 m/s²."""

_VALID: dict[str, tuple[float, float]] = {name: r[1] for name, r in _RANGES.items()}
"""The ranges a design parameter must lie in to be driven at all."""


@dataclass(frozen=True)
class DrivingDesign:
    """An IDM/MOBIL controller of the ego vehicle.

    Attributes:
        time_gap_s: IDM's desired time gap to the leader, seconds.
        decel_ms2: The most the controller brakes, m/s² (positive): IDM's comfortable
            deceleration and the ego's acceleration limit (highway-env's ``ACC_MAX``, which
            caps braking and acceleration alike, so ``accel_ms2`` must not exceed it).
        accel_ms2: IDM's maximum acceleration, m/s².
        speed_ms: IDM's desired speed, m/s (the lane's speed limit caps it).
        politeness: MOBIL's politeness factor, in [0, 1].
        lane_change_gain_ms2: MOBIL's lane-change threshold: the acceleration a lane change
            must gain, m/s².
    """

    time_gap_s: float = 1.5
    decel_ms2: float = 5.0
    accel_ms2: float = 2.0
    speed_ms: float = 28.0
    politeness: float = 0.0
    lane_change_gain_ms2: float = 0.2

    def __post_init__(self) -> None:
        for name in PARAMETERS:
            v = getattr(self, name)
            lo, hi = _VALID[name]
            if not (isinstance(v, int | float) and math.isfinite(v) and lo <= v <= hi):
                raise ScenarioError(
                    f"controller {name} must be a number in [{lo:g}, {hi:g}], got {v!r}"
                )
        if self.accel_ms2 > self.decel_ms2:
            raise ScenarioError(
                f"controller accel_ms2 ({self.accel_ms2:g}) must not exceed decel_ms2 "
                f"({self.decel_ms2:g}), the ego's acceleration limit"
            )

    @property
    def label(self) -> str:
        """``GAP,DECEL,ACCEL,SPEED,POLITENESS,GAIN``, as :func:`parse_design` reads it."""
        return ",".join(f"{getattr(self, name):.4g}" for name in PARAMETERS)

    def params(self) -> dict[str, float | bool]:
        """The named parameters (report keys)."""
        return {name: float(getattr(self, name)) for name in PARAMETERS}


def parse_design(text: str) -> DrivingDesign:
    """Parse ``GAP,DECEL,ACCEL,SPEED,POLITENESS,GAIN`` (a :attr:`DrivingDesign.label`).

    Args:
        text: Six numbers separated by commas.

    Returns:
        The design.

    Raises:
        ScenarioError: The text is not of that form or a number is out of its range.

    Examples:
        >>> parse_design("1.2,4,2,28,0.5,0.2").time_gap_s
        1.2
        >>> parse_design(DrivingDesign().label) == DrivingDesign()
        True
    """
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != len(PARAMETERS):
        raise ScenarioError(
            f"controller {text!r}: expected {len(PARAMETERS)} numbers "
            f"{','.join(p.upper() for p in PARAMETERS)}"
        )
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise ScenarioError(f"controller {text!r}: parameters must be numbers") from None
    return DrivingDesign(**dict(zip(PARAMETERS, values, strict=True)))


def sample_designs(n: int, rng: np.random.Generator) -> list[DrivingDesign]:
    """``n`` designs drawn uniformly from :data:`DESIGN_RANGES` (to 0.01: labels round-trip).

    Args:
        n: How many designs (>= 0).
        rng: The random generator (all randomness comes from it).

    Returns:
        The designs.

    Examples:
        >>> ds = sample_designs(3, np.random.default_rng(0))
        >>> len(ds), all(0.6 <= d.time_gap_s <= 2.0 for d in ds)
        (3, True)
    """
    if n < 0:
        raise ScenarioError(f"design count must be >= 0, got {n}")
    lo = np.array([DESIGN_RANGES[p][0] for p in PARAMETERS])
    hi = np.array([DESIGN_RANGES[p][1] for p in PARAMETERS])
    u = rng.uniform(lo, hi, size=(n, len(PARAMETERS)))
    return [
        DrivingDesign(**{p: float(round(u[i, k], 2)) for k, p in enumerate(PARAMETERS)})
        for i in range(n)
    ]
