"""Controller designs of the MASS: potential-field weights plus an optional crash stop."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from save_odd.errors import ScenarioError

__all__ = ["ControllerDesign", "parse_controller", "sample_designs"]


@dataclass(frozen=True)
class ControllerDesign:
    """A potential-field controller of the MASS.

    Attributes:
        w_a: Weight of the repulsion from type A (large) vessels.
        w_b: Weight of the repulsion from type B (small) vessels.
        w_goal: Weight of the attraction to the current goal.
        crash_stop: Whether the MASS goes full astern to a stop when a vessel's time to
            collision falls below the scenario's crash-stop threshold.
    """

    w_a: float
    w_b: float
    w_goal: float
    crash_stop: bool = False

    def __post_init__(self) -> None:
        for name in ("w_a", "w_b", "w_goal"):
            w = getattr(self, name)
            if not (isinstance(w, int | float) and math.isfinite(w) and w >= 0):
                raise ScenarioError(f"controller {name} must be a finite number >= 0, got {w!r}")

    @property
    def label(self) -> str:
        """``WA,WB,WG`` (``,crash`` appended with crash stop), as :func:`parse_controller` reads."""
        text = f"{self.w_a:.4g},{self.w_b:.4g},{self.w_goal:.4g}"
        return text + (",crash" if self.crash_stop else "")

    def params(self) -> dict[str, float | bool]:
        """The named parameters (``report.json`` keys): the weights and ``crash_stop``."""
        return {
            "w_a": self.w_a,
            "w_b": self.w_b,
            "w_goal": self.w_goal,
            "crash_stop": self.crash_stop,
        }

    def weights(self) -> tuple[float, float, float]:
        """``(w_a, w_b, w_goal)``."""
        return (float(self.w_a), float(self.w_b), float(self.w_goal))


def parse_controller(text: str) -> ControllerDesign:
    """Parse ``WA,WB,WG`` or ``WA,WB,WG,crash``.

    Args:
        text: Three non-negative weights separated by commas, optionally followed by ``crash``.

    Returns:
        The design.

    Raises:
        ScenarioError: The text is not of that form.

    Examples:
        >>> parse_controller("1,0.5,2")
        ControllerDesign(w_a=1.0, w_b=0.5, w_goal=2.0, crash_stop=False)
        >>> parse_controller("1,0.5,2,crash").label
        '1,0.5,2,crash'
    """
    parts = [p.strip() for p in text.split(",")]
    crash = len(parts) == 4 and parts[3].lower() in ("crash", "crash-stop", "crash_stop")
    if len(parts) != 3 and not crash:
        raise ScenarioError(f"controller {text!r}: expected WA,WB,WG (optionally ,crash)")
    try:
        wa, wb, wg = (float(p) for p in parts[:3])
    except ValueError:
        raise ScenarioError(f"controller {text!r}: weights must be numbers") from None
    return ControllerDesign(w_a=wa, w_b=wb, w_goal=wg, crash_stop=crash)


def sample_designs(
    n: int,
    *,
    rng: np.random.Generator,
    low: float = 0.0,
    high: float = 3.0,
    crash_stop: bool | None = None,
) -> list[ControllerDesign]:
    """Sample designs with weights uniform in ``[low, high]``, as the paper's authors did.

    Args:
        n: How many designs.
        rng: The random generator (all randomness comes from it).
        low: Lower bound of every weight.
        high: Upper bound of every weight.
        crash_stop: Crash stop on or off for all designs; None draws it for each at random.

    Returns:
        ``n`` designs.

    Examples:
        >>> ds = sample_designs(2, rng=np.random.default_rng(0), crash_stop=False)
        >>> len(ds), all(0 <= w <= 3 for d in ds for w in d.weights())
        (2, True)
    """
    w = rng.uniform(low, high, size=(n, 3))
    crash = rng.random(n) < 0.5 if crash_stop is None else np.full(n, crash_stop)
    return [
        ControllerDesign(
            w_a=float(w[i, 0]), w_b=float(w[i, 1]), w_goal=float(w[i, 2]), crash_stop=bool(crash[i])
        )
        for i in range(n)
    ]
