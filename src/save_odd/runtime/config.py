"""The runtime loop's configuration: estimator, forgetting, properties, sinks, cadence (frozen)."""

from __future__ import annotations

import json
from typing import Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from save_odd.errors import KnowledgeError

__all__ = [
    "DEFAULT_HALF_LIFE_S",
    "DEFAULT_PROPERTIES",
    "MAX_TWIN_EPISODES",
    "PRECURSOR",
    "RuntimeConfig",
    "SelectionMethod",
    "SelectionRank",
]

SelectionMethod = Literal["point", "robust", "twin"]
"""How Plan judges the candidate controllers (see :class:`RuntimeConfig`)."""

SelectionRank = Literal["escape", "risk", "efficient"]
"""How Plan ranks the admissible candidates (see :class:`RuntimeConfig`)."""

MAX_TWIN_EPISODES = 10_000
"""The most episodes the twin may simulate per candidate and world."""
PRECURSOR = "precursor"
"""The label of near-miss situations: a property over it (``P<0.5 [ F<=20 "precursor" ]``)
is checked like any other, so the loop can adapt before the first failure."""

DEFAULT_HALF_LIFE_S: float | None = None
"""Default half-life of online evidence (None: forget per transition, ``forgetting``)."""

DEFAULT_PROPERTIES: tuple[str, ...] = ('P<0.99 [ F<50 "f1" ]', 'P<0.95 [ F<50 "f2" ]')
"""The authors' safety properties of the maritime case study (overridable)."""


class RuntimeConfig(BaseModel):
    """How the MAPE-K loop learns, verifies and plans; stored with the knowledge base.

    Attributes:
        properties: PCTL properties every situation's model must satisfy.
        estimator: ``bayes`` (Dirichlet posterior mean) or ``mle``; None (the default): the
            design-time model's own estimator, so the loop starts from the certified model.
        alpha: Symmetric Dirichlet concentration of the ``bayes`` estimator; None (the
            default): the design-time model's (both None or both given).
        forgetting: Forgetting factor lambda in (0, 1]: a row's earlier counts are multiplied by
            lambda each time a transition out of it is observed (1 = never forget). Used only
            when ``half_life_s`` is None.
        half_life_s: Forgetting per unit of observation time: when a transition out of a row
            is counted at ``t``, the row's earlier counts are multiplied by
            ``0.5 ** ((t - t_row) / half_life_s)``, ``t_row`` the time the row was last
            counted; evidence halves every ``half_life_s`` seconds however many transitions
            per second the fleet reports. None: per transition (``forgetting``).
        selection: How Plan judges the candidate controllers, each on its own evidence:
            ``point`` (the point estimate of each one's counts), ``robust`` (the worst case
            over each one's data intervals, a row with no data counting as possibly anything,
            :func:`~save_odd.analysis.select_robust`), or ``twin`` (each candidate's SCG
            re-estimated in a simulator set to the world the Monitor saw, handed to Plan by
            the domain's twin; without one, ``robust``).
        rank: How the admissible candidates are ranked: ``escape`` (the paper's rule: least
            probability of leaving the ODD) or ``risk`` (least
            :func:`~save_odd.analysis.risk` first, on the models without sinks, then the
            paper's rule; when none is admissible the least risky one is still chosen) or
            ``efficient`` (as ``risk``, but a controller that must change goes to the most
            efficient candidate within :data:`~save_odd.analysis.EFFICIENCY_MARGIN` of the
            least risk; efficiency is each design's progress per hour in its design study).
        precursor: Near-miss situations, as situation ids or labels of the model (e.g.
            ``ttc=short``): the online model labels them ``precursor`` (:data:`PRECURSOR`), so
            a property such as ``P<0.5 [ F<=20 "precursor" ]`` lets the loop adapt on
            near-miss evidence before the first failure. Empty: no such label.
        dwell_s: Hysteresis of the controller switch: after a switch, Plan keeps the new
            controller for at least this many seconds of observation time (it may still block
            situations); 0: a switch may follow a switch at once.
        twin_episodes: Episodes the twin simulates per candidate and world (the simulators
            step episodes together, so more and shorter episodes cost less time for the
            same evidence; 128 x 150 steps tell the designs' failure rates apart where 32 did
            not, at about twice the time: docs/campaigns.md, "Protocol P2").
        twin_steps: Steps of each twin episode, at most the scenario's horizon (None: the
            horizon; a road scenario of 40 steps simulates 40).
        world_shift: With the twin, the world watch: when any quantity of the world the
            Monitor saw has moved by this fraction from the world the controller in force was
            last judged in, the loop judges it again on the twin's SCG of that world, and a
            violation there plans as one in the online model does; so a drift the Monitor
            sees (faster, denser traffic) is acted on before its failures show in the counts.
            None: only the online evidence triggers Plan.
        reselect_shift: With the twin, re-selection on a changed world: when the world the
            Monitor saw has moved by this fraction since it was last read and the twin would
            set its simulator otherwise than for the world the controller in force was chosen
            in (at first the world read after ``world_half_life_s`` seconds, taken as the one
            the design-time controller was chosen for), every candidate is judged on the twin
            in the world now and the least risky admissible one is switched to
            (:class:`~save_odd.runtime.watch.WorldChange`), before any violation. None: off.
        world_half_life_s: Half-life of the twin's world means, seconds of observation time
            (None: ``half_life_s``). The world's quantities come from every vessel at every
            step, so a short one follows a drift within seconds.
        max_sinks: Most situations that synthesis may block (sinks in the model).
        seed: Seed of the (only) random choice: ties in controller selection.
        engine: Model checker, ``native`` or ``storm``.
        aggregation: How violation degrees become a criticality: ``max``, ``sum``, ``normalised``.
        snapshot_every: Counts snapshot every this many observed transitions (restart speed).
        synchronous: SQLite ``synchronous`` in WAL mode: ``NORMAL`` survives a killed process,
            ``FULL`` also a power cut (slower).
        check_every: Observation-time seconds between two checks of the model (0: after every
            observation that changed it). Between checks the Analyse stage judges the current
            situation on the last check; a counted failure or an adaptation forces the next
            check (:class:`~save_odd.runtime.analyse.Cadence`). A fleet whose ships all report
            at each time step is served by one check per step with the step here.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    properties: tuple[str, ...] = DEFAULT_PROPERTIES
    estimator: Literal["mle", "bayes"] | None = None
    alpha: float | None = Field(default=None, ge=0.0)
    forgetting: float = Field(default=0.995, gt=0.0, le=1.0)
    half_life_s: float | None = Field(default=DEFAULT_HALF_LIFE_S, gt=0.0, allow_inf_nan=False)
    selection: SelectionMethod = "point"
    rank: SelectionRank = "escape"
    precursor: tuple[str, ...] = ()
    dwell_s: float = Field(default=0.0, ge=0.0, allow_inf_nan=False)
    twin_episodes: int = Field(default=128, ge=1, le=MAX_TWIN_EPISODES)
    twin_steps: int | None = Field(default=150, ge=1, le=1_000_000)
    world_shift: float | None = Field(default=None, gt=0.0, allow_inf_nan=False)
    reselect_shift: float | None = Field(default=None, gt=0.0, allow_inf_nan=False)
    world_half_life_s: float | None = Field(default=None, gt=0.0, allow_inf_nan=False)
    max_sinks: int = Field(default=4, ge=0)
    seed: int = 0
    engine: Literal["native", "storm"] = "native"
    aggregation: Literal["max", "sum", "normalised"] = "max"
    snapshot_every: int = Field(default=1000, ge=1)
    synchronous: Literal["NORMAL", "FULL"] = "NORMAL"
    check_every: float = Field(default=0.0, ge=0.0, allow_inf_nan=False)

    @field_validator("properties")
    @classmethod
    def _parse(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        from save_odd.pctl.parser import parse_property

        if not value:
            raise ValueError("at least one property is needed")
        for text in value:
            parse_property(text)  # PropertyParseError names the position
        return value

    @model_validator(mode="after")
    def _estimator_pair(self) -> RuntimeConfig:
        if (self.estimator is None) != (self.alpha is None):
            raise ValueError("give both estimator and alpha, or neither (the design-time model's)")
        return self

    @property
    def twin_half_life_s(self) -> float | None:
        """Half-life of the twin's world means: ``world_half_life_s``, else ``half_life_s``."""
        return self.world_half_life_s if self.world_half_life_s is not None else self.half_life_s

    def to_json(self) -> str:
        """Canonical JSON (sorted keys), as stored in the knowledge base."""
        return json.dumps(self.model_dump(mode="json"), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> RuntimeConfig:
        """Read back :meth:`to_json`.

        Raises:
            SaveOddError: The text is not a valid configuration.
        """
        try:
            return cls.model_validate(json.loads(text))
        except ValidationError as exc:
            first = exc.errors()[0]
            field = ".".join(str(x) for x in first["loc"]) or "the configuration"
            raise KnowledgeError(
                f"stored runtime configuration is invalid: {field}: {first['msg']}"
            ) from None
        except (ValueError, TypeError) as exc:
            raise KnowledgeError(f"stored runtime configuration is invalid: {exc}") from None
