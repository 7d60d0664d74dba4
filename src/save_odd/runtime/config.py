"""The runtime loop's configuration: estimator, forgetting, properties, sinks, cadence (frozen)."""

from __future__ import annotations

import json
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from save_odd.errors import KnowledgeError

__all__ = ["DEFAULT_PROPERTIES", "RuntimeConfig"]

DEFAULT_PROPERTIES: tuple[str, ...] = ('P<0.99 [ F<50 "f1" ]', 'P<0.95 [ F<50 "f2" ]')
"""The authors' safety properties of the maritime case study (overridable)."""


class RuntimeConfig(BaseModel):
    """How the MAPE-K loop learns, verifies and plans; stored with the knowledge base.

    Attributes:
        properties: PCTL properties every situation's model must satisfy.
        estimator: ``bayes`` (Dirichlet posterior mean) or ``mle``.
        alpha: Symmetric Dirichlet concentration of the ``bayes`` estimator.
        forgetting: Forgetting factor lambda in (0, 1]: a row's earlier counts are multiplied by
            lambda each time a transition out of it is observed (1 = never forget).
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
    estimator: Literal["mle", "bayes"] = "bayes"
    alpha: float = Field(default=0.1, ge=0.0)
    forgetting: float = Field(default=0.995, gt=0.0, le=1.0)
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
