"""Controller designs of the MASS: potential-field weights plus an optional crash stop."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from save_odd.errors import ScenarioError

__all__ = ["SEAMAN_DEFAULTS", "ControllerDesign", "parse_controller", "sample_designs"]


SEAMAN_DEFAULTS: dict[str, float] = {
    "speed": 1.0,
    "look": 0.0,
    "cpa": 0.0,
    "early": 300.0,
    "bold": 30.0,
}
"""The seaman's parameters of a design and their defaults (a label leaves out the defaults):
``speed`` cruise-speed factor, ``look`` potential-field look-ahead in seconds (0: the
scenario's ``lookahead_s``), ``cpa`` passing distance of the COLREGs evasion in metres beyond
the hulls (0: no evasion, the paper's controller), ``early`` how far ahead (TCPA, s) a closing
vessel counts as a threat, ``bold`` the smallest alteration to starboard (degrees)."""

_FIELDS: dict[str, str] = {
    "speed": "speed_factor",
    "look": "lookahead_s",
    "cpa": "cpa_margin_m",
    "early": "early_s",
    "bold": "bold_deg",
}
"""Each seaman's parameter's key (in labels) -> the design's field that holds it."""

_LIMITS: dict[str, tuple[float, float]] = {
    "speed": (0.1, 1.2),
    "look": (0.0, 1800.0),
    "cpa": (0.0, 3000.0),
    "early": (10.0, 1800.0),
    "bold": (10.0, 90.0),
}


@dataclass(frozen=True)
class ControllerDesign:
    """A potential-field controller of the MASS, with what a seaman would vary besides.

    Attributes:
        w_a: Weight of the repulsion from type A (large) vessels.
        w_b: Weight of the repulsion from type B (small) vessels.
        w_goal: Weight of the attraction to the current goal.
        crash_stop: Whether the MASS goes full astern to a stop when a vessel's time to
            collision falls below the scenario's crash-stop threshold.
        speed_factor: Its cruise speed as a fraction of the scenario's (1: as the paper).
        lookahead_s: How far ahead the field repels from the others (0: the scenario's).
        cpa_margin_m: Passing distance its COLREGs evasion keeps (:mod:`~save_odd.maritime.evasion`;
            0: no evasion, the paper's controller).
        early_s: How far ahead (TCPA) the evasion treats a closing vessel as a threat.
        bold_deg: The evasion's smallest alteration to starboard.
    """

    w_a: float
    w_b: float
    w_goal: float
    crash_stop: bool = False
    speed_factor: float = 1.0
    lookahead_s: float = 0.0
    cpa_margin_m: float = 0.0
    early_s: float = 300.0
    bold_deg: float = 30.0

    def __post_init__(self) -> None:
        for name in ("w_a", "w_b", "w_goal"):
            w = getattr(self, name)
            if not (isinstance(w, int | float) and math.isfinite(w) and w >= 0):
                raise ScenarioError(f"controller {name} must be a finite number >= 0, got {w!r}")
        for key, value in self._seaman().items():
            lo, hi = _LIMITS[key]
            if not (isinstance(value, int | float) and math.isfinite(value) and lo <= value <= hi):
                raise ScenarioError(
                    f"controller {key} must be a number {lo:g} to {hi:g}, got {value!r}"
                )

    def _seaman(self) -> dict[str, float]:
        """The seaman's parameters by their label keys (:data:`SEAMAN_DEFAULTS`' order)."""
        return {key: getattr(self, name) for key, name in _FIELDS.items()}

    @property
    def label(self) -> str:
        """``WA,WB,WG[,crash][,KEY=VALUE...]``, as :func:`parse_controller` reads.

        ``,crash`` with crash stop, then one ``,KEY=VALUE`` per seaman's parameter off its
        default (so the paper's designs keep their labels).
        """
        text = f"{self.w_a:.4g},{self.w_b:.4g},{self.w_goal:.4g}"
        text += ",crash" if self.crash_stop else ""
        for key, value in self._seaman().items():
            if value != SEAMAN_DEFAULTS[key]:
                text += f",{key}={value:.4g}"
        return text

    @property
    def evasive(self) -> bool:
        """Whether the design carries out its own COLREGs evasion."""
        return self.cpa_margin_m > 0

    def params(self) -> dict[str, float | bool]:
        """The named parameters (``report.json`` keys).

        The weights and ``crash_stop``, and the seaman's parameters off their defaults.
        """
        out: dict[str, float | bool] = {
            "w_a": self.w_a,
            "w_b": self.w_b,
            "w_goal": self.w_goal,
            "crash_stop": self.crash_stop,
        }
        for key, value in self._seaman().items():
            if value != SEAMAN_DEFAULTS[key]:
                out[_FIELDS[key]] = value
        return out

    def weights(self) -> tuple[float, float, float]:
        """``(w_a, w_b, w_goal)``."""
        return (float(self.w_a), float(self.w_b), float(self.w_goal))


def parse_controller(text: str) -> ControllerDesign:
    """Parse ``WA,WB,WG[,crash][,KEY=VALUE...]`` (keys of :data:`SEAMAN_DEFAULTS`).

    Args:
        text: Three non-negative weights separated by commas, optionally followed by ``crash``
            and by seaman's parameters such as ``speed=0.8`` or ``cpa=500``.

    Returns:
        The design.

    Raises:
        ScenarioError: The text is not of that form.

    Examples:
        >>> d = parse_controller("1,0.5,2")
        >>> d.weights(), d.crash_stop, d.evasive
        ((1.0, 0.5, 2.0), False, False)
        >>> parse_controller("1,0.5,2,crash").label
        '1,0.5,2,crash'
        >>> parse_controller("1,1,1,speed=0.8,cpa=500").label
        '1,1,1,speed=0.8,cpa=500'
    """
    parts = [p.strip() for p in text.split(",")]
    if len(parts) < 3:
        raise ScenarioError(f"controller {text!r}: expected WA,WB,WG (optionally ,crash)")
    rest = parts[3:]
    crash = bool(rest) and rest[0].lower() in ("crash", "crash-stop", "crash_stop")
    if crash:
        rest = rest[1:]
    extra: dict[str, float] = {}
    for item in rest:
        key, eq, value = item.partition("=")
        key = key.strip().lower()
        if not eq or key not in SEAMAN_DEFAULTS or key in extra:
            raise ScenarioError(
                f"controller {text!r}: expected WA,WB,WG (optionally ,crash), then KEY=VALUE "
                f"with KEY one of {', '.join(SEAMAN_DEFAULTS)}"
            )
        try:
            extra[key] = float(value)
        except ValueError:
            raise ScenarioError(f"controller {text!r}: {key} must be a number") from None
    try:
        wa, wb, wg = (float(p) for p in parts[:3])
    except ValueError:
        raise ScenarioError(f"controller {text!r}: weights must be numbers") from None
    seaman = {name: extra.get(key, SEAMAN_DEFAULTS[key]) for key, name in _FIELDS.items()}
    return ControllerDesign(w_a=wa, w_b=wb, w_goal=wg, crash_stop=crash, **seaman)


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
