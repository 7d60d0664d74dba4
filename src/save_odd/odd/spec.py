"""The ODD specification as validated pydantic models, and its YAML reader."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    StrictInt,
    ValidationError,
    field_validator,
    model_validator,
)

from save_odd.errors import OddSpecError
from save_odd.io.yaml_lines import (
    LocatedYaml,
    describe_validation_error,
    load_located_yaml,
    read_located_yaml,
)

__all__ = [
    "AttributeSpec",
    "BinsSpec",
    "OddSpec",
    "parse_odd_spec",
    "parse_odd_yaml",
    "read_odd_spec",
]

RESERVED_LABELS = frozenset({"true", "false", "out_of_odd", "sink", "failure", "situation"})


def _words(value: Any) -> Any:
    """A list's YAML numbers, nested lists' too, as the words they spell: value ``1`` is ``"1"``."""
    if isinstance(value, list | tuple):
        return tuple(_words(v) for v in value)
    return str(value) if isinstance(value, int | float) else value


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class BinsSpec(_Strict):
    """How a raw observation maps to an attribute's values: ``x < edges[0]`` is the first value."""

    observe: str = Field(min_length=1)
    edges: tuple[float, ...]

    @field_validator("edges")
    @classmethod
    def _increasing(cls, edges: tuple[float, ...]) -> tuple[float, ...]:
        if any(not math.isfinite(e) for e in edges):
            raise ValueError("edges must be finite numbers")
        if any(b <= a for a, b in itertools.pairwise(edges)):
            raise ValueError(f"edges must increase strictly, got {list(edges)}")
        return edges


class AttributeSpec(_Strict):
    """One ODD attribute: a name and its discrete values, optionally binned from an observation.

    ``ordered: true`` says the value changes at most to a neighbour in one step (``values`` in
    their order); ``transitions`` lists instead the value changes ``[from, to]`` possible in one
    step. Without either, any change is possible. Staying on the same value always is.
    """

    name: str = Field(min_length=1, pattern=r"^[A-Za-z_][A-Za-z0-9_\-]*$")
    values: tuple[str, ...] = Field(min_length=1)
    bins: BinsSpec | None = None
    ordered: StrictBool | None = None
    transitions: tuple[tuple[str, str], ...] | None = None

    @field_validator("values", "transitions", mode="before")
    @classmethod
    def _as_words(cls, value: Any) -> Any:
        return _words(value)

    @field_validator("ordered", mode="before")
    @classmethod
    def _boolean(cls, value: Any) -> Any:
        if value is not None and not isinstance(value, bool):
            raise ValueError(f"must be true or false, got {value!r}")
        return value

    @model_validator(mode="after")
    def _check(self) -> AttributeSpec:
        seen: set[str] = set()
        for v in self.values:
            if not v or any(c in v for c in ',="'):
                raise ValueError(f'value {v!r} must be non-empty and contain none of , = "')
            if v in seen:
                raise ValueError(f"value {v!r} is listed twice")
            seen.add(v)
        if self.bins is not None and len(self.bins.edges) != len(self.values) - 1:
            raise ValueError(
                f"bins.edges needs {len(self.values) - 1} edges for {len(self.values)} values, "
                f"got {len(self.bins.edges)}"
            )
        if self.transitions is not None:
            if self.ordered:
                raise ValueError("give either ordered or transitions, not both")
            pairs: set[tuple[str, str]] = set()
            for k, (a, b) in enumerate(self.transitions):
                for v in (a, b):
                    if v not in seen:
                        raise ValueError(
                            f"transitions[{k}]: {v!r} is not one of {list(self.values)}"
                        )
                if a == b:
                    raise ValueError(
                        f"transitions[{k}]: [{a}, {b}] is no change (staying is always possible)"
                    )
                if (a, b) in pairs:
                    raise ValueError(f"transitions[{k}]: [{a}, {b}] is listed twice")
                pairs.add((a, b))
        return self


class OddSpec(_Strict):
    """A whole ODD: attributes, excluded partial assignments, failures and observation ranges.

    ``max_changes: k`` says at most ``k`` attributes change value in one step.
    """

    name: str = Field(min_length=1)
    attributes: tuple[AttributeSpec, ...] = Field(min_length=1)
    exclude: tuple[dict[str, str], ...] = ()
    failures: dict[str, str] = Field(default_factory=dict)
    out_of_odd: dict[str, tuple[float, float]] = Field(default_factory=dict)
    max_changes: StrictInt | None = Field(default=None, ge=1)

    @field_validator("max_changes", mode="before")
    @classmethod
    def _whole_number(cls, value: Any) -> Any:
        if value is not None and (isinstance(value, bool) or not isinstance(value, int)):
            raise ValueError(f"must be a whole number of attributes, got {value!r}")
        return value

    @field_validator("exclude", mode="before")
    @classmethod
    def _exclude_words(cls, value: Any) -> Any:
        if isinstance(value, list | tuple):
            return tuple(
                {str(k): str(v) for k, v in e.items()} if isinstance(e, dict) else e for e in value
            )
        return value

    @field_validator("failures", mode="before")
    @classmethod
    def _failures_list(cls, value: Any) -> Any:
        if isinstance(value, list | tuple):  # a bare list of names is accepted too
            return {str(v): "" for v in value}
        if isinstance(value, dict):
            return {str(k): "" if v is None else str(v) for k, v in value.items()}
        return value

    @field_validator("out_of_odd")
    @classmethod
    def _ranges(cls, value: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        for key, (lo, hi) in value.items():
            if not lo <= hi:
                raise ValueError(f"range for {key!r} must have low <= high, got [{lo}, {hi}]")
        return value

    @model_validator(mode="after")
    def _cross_check(self) -> OddSpec:
        by_name: dict[str, AttributeSpec] = {}
        for a in self.attributes:
            if a.name in by_name:
                raise ValueError(f"attribute {a.name!r} is declared twice")
            by_name[a.name] = a
        for a in self.attributes:
            if a.bins is not None and a.bins.observe in by_name:
                # classify reads a column named like an attribute as that attribute's values,
                # so the observed numbers would never be binned: every row out of the ODD
                raise ValueError(
                    f"attribute {a.name!r}: bins observe {a.bins.observe!r}, the name of an "
                    "attribute; a column of that name is read as the attribute's values, so "
                    "name the observed quantity differently (e.g. "
                    f"{a.bins.observe + '_value'!r})"
                )
        if self.max_changes is not None and self.max_changes > len(self.attributes):
            raise ValueError(
                f"max_changes {self.max_changes} is more than the {len(self.attributes)} attributes"
            )
        for i, entry in enumerate(self.exclude):
            if not entry:
                raise ValueError(f"exclude[{i}] is empty (it would exclude every situation)")
            for attr, val in entry.items():
                if attr not in by_name:
                    raise ValueError(
                        f"exclude[{i}] names unknown attribute {attr!r}; known: {sorted(by_name)}"
                    )
                if val not in by_name[attr].values:
                    raise ValueError(
                        f"exclude[{i}].{attr} = {val!r} is not one of {list(by_name[attr].values)}"
                    )
        for f in self.failures:
            if f in by_name or f in RESERVED_LABELS or _looks_like_situation_id(f):
                raise ValueError(f"failure name {f!r} clashes with an attribute, label or id")
            if any(c in f for c in ',="') or not f.strip():
                raise ValueError(
                    f'failure name {f!r} must be non-empty and contain none of , = " '
                    "(attribute labels and situation names use them)"
                )
        return self


def _looks_like_situation_id(name: str) -> bool:
    return len(name) > 1 and name[0] == "s" and name[1:].isdigit()


def parse_odd_spec(located: LocatedYaml) -> OddSpec:
    """Validate a located YAML document as an ODD, naming file, line and field on error."""
    if not isinstance(located.data, dict):
        raise OddSpecError(f"{located.source}: expected a mapping with name and attributes")
    try:
        return OddSpec.model_validate(located.data)
    except ValidationError as exc:
        raise OddSpecError(describe_validation_error(located, exc)) from None


def parse_odd_yaml(text: str, *, source: str = "<string>") -> OddSpec:
    """Parse and validate ODD YAML text (every error one line naming source, line and field)."""
    return parse_odd_spec(load_located_yaml(text, source=source, error=OddSpecError))


def read_odd_spec(path: str | Path) -> OddSpec:
    """Read and validate an ODD YAML file (UTF-8, or UTF-16/32 with a byte-order mark)."""
    return parse_odd_spec(read_located_yaml(path, what="ODD file", error=OddSpecError))
