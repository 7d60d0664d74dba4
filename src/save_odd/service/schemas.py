"""The service's wire format: observations in, decisions and state out (pydantic models)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, StringConstraints
from pydantic_core import PydanticCustomError

from save_odd.runtime import Decision, Observation

__all__ = [
    "MAX_SEQ",
    "MAX_VALUES",
    "CriticalityOut",
    "DecisionOut",
    "ModelOut",
    "ObservationIn",
    "Problem",
    "SituationOut",
    "StateOut",
    "decision_json",
]

MAX_SEQ = 2**53
"""Largest sequence number, stream and timestamp magnitude accepted: integers that every JSON
reader (JavaScript's included) holds exactly."""
MAX_VALUES = 64
"""Most raw values one observation may carry."""


def _json_number(kind: str) -> BeforeValidator:
    """Refuse what JSON Schema does not call a number (``true``, ``"5"``) before coercion."""
    what = "integer" if kind == "int" else "number"

    def check(value: Any) -> Any:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise PydanticCustomError(f"{kind}_type", f"Input should be a valid {what}")
        return value

    return BeforeValidator(check)


_INT, _FLOAT = _json_number("int"), _json_number("float")
Name = Annotated[str, StringConstraints(min_length=1, max_length=200)]
Scalar = bool | int | float | str


class ObservationIn(BaseModel):
    """One reading of the managed system (:class:`~save_odd.runtime.Observation` on the wire).

    Give ``situation`` (the system classifies itself) or ``values`` (classified by the ODD);
    an observation with neither, both, or values the ODD does not know is answered with a
    ``reject`` decision (it is well formed, only wrong).
    """

    model_config = ConfigDict(extra="forbid")

    seq: Annotated[int, _INT] = Field(
        ge=1, le=MAX_SEQ, description="Sequence number, increasing in its stream."
    )
    t: Annotated[float, _FLOAT] = Field(
        ge=-MAX_SEQ, le=MAX_SEQ, allow_inf_nan=False, description="Seconds."
    )
    stream: Annotated[int, _INT] = Field(
        default=0, ge=0, le=MAX_SEQ, description="Episode or vessel."
    )
    situation: Name | None = Field(default=None, description="Situation id or name.")
    values: dict[Annotated[str, StringConstraints(max_length=200)], Scalar] | None = Field(
        default=None, max_length=MAX_VALUES, description="Raw attribute observations."
    )
    failure: Name | None = Field(default=None, description="Failure that ended the episode.")

    def to_observation(self) -> Observation:
        """The runtime's :class:`Observation`."""
        return Observation(
            seq=self.seq,
            t=self.t,
            stream=self.stream,
            situation=self.situation,
            values=None if self.values is None else dict(self.values),
            failure=self.failure,
        )


class DecisionOut(BaseModel):
    """The loop's verdict on one observation (:class:`~save_odd.runtime.Decision`)."""

    seq: int
    t: float
    stream: int
    kind: Literal[
        "keep", "adapt", "unresolved", "recovered", "reject", "replay", "conflict", "out_of_order"
    ]
    situation: str | None
    controller: str | None
    blocked: list[str]
    violated: list[str]
    held_again: list[str]
    values: dict[str, float]
    synthesis: dict[str, Any] | None
    selection: dict[str, Any] | None
    reason: str | None
    latency_s: float = Field(description="Wall time of the loop iteration (0 on a replay).")
    replayed: bool = Field(description="Read back from the knowledge base (a resent seq).")
    loop_seq: int | None = Field(
        default=None, description="The loop's own sequence number (stored decisions only)."
    )


class Problem(BaseModel):
    """Why a request was refused: one line naming the field or the limit."""

    detail: str


class StateOut(BaseModel):
    """The committed state of the loop."""

    controller: str | None
    blocked: list[str]
    violated: list[str]
    last_seq: int
    last_t: float | None
    transitions: int
    streams: dict[str, int] = Field(description="Last sequence number of each stream.")


class SituationOut(BaseModel):
    """One situation's verified values on the current model."""

    id: str
    name: str
    values: dict[str, float]
    violated: list[str]
    criticality: float
    blocked: bool


class CriticalityOut(BaseModel):
    """Every situation against every property on the model the loop last checked."""

    last_seq: int
    checked_seq: int | None
    checked_t: float | None
    properties: list[str]
    aggregation: str
    seconds: float
    situations: list[SituationOut]


class ModelOut(BaseModel):
    """The current augmented SCG in the project's JSON format (``save-odd/augmented-scg``)."""

    model_config = ConfigDict(extra="allow")

    format: str
    situations: list[str]
    failures: list[str]


def decision_json(decision: Decision) -> dict[str, Any]:
    """A decision as the service answers it: the stored form plus latency and replay flag."""
    return {
        **decision.to_dict(),
        "latency_s": decision.latency_s,
        "replayed": decision.replayed,
    }
