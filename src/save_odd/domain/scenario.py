"""The scenario file every domain extends: the fields, checks and readers all domains share.

A domain's scenario (:class:`~save_odd.maritime.scenario.Scenario`,
:class:`~save_odd.driving.scenario.DrivingScenario`, ...) subclasses :class:`ScenarioBase`
and adds only its own fields; it re-declares ``domain`` as its ``Literal`` name,
``perturbations`` with its own :class:`PerturbationSpecBase` subclass, and ``horizon_s``
where its default differs. Reading, the horizon check, ``steps``, ``odd_path`` and
``without_perturbations`` are written here once, so every domain's files give the same one-line
errors (file, line, field).
"""

from __future__ import annotations

from collections.abc import Collection
from pathlib import Path
from typing import Annotated, Any, ClassVar, Self

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, model_validator

from save_odd.domain.defaults import MAX_STEPS
from save_odd.domain.protocol import Perturbation
from save_odd.errors import ScenarioError
from save_odd.io.numbers import SEED, Limits
from save_odd.io.perturbation import PerturbationRecord, perturbation_problem
from save_odd.io.yaml_lines import (
    LocatedYaml,
    describe_validation_error,
    load_located_yaml,
    read_located_yaml,
)

__all__ = [
    "Fraction",
    "NonNegative",
    "PerturbationSpecBase",
    "Positive",
    "PropertyText",
    "ScenarioBase",
    "Seed",
    "SpecModel",
    "check_property",
]

Positive = Annotated[float, AfterValidator(Limits(gt=0))]
"""A finite number > 0 (the same check as the CLI's numeric options)."""
NonNegative = Annotated[float, AfterValidator(Limits(ge=0))]
"""A finite number >= 0."""
Fraction = Annotated[float, AfterValidator(Limits(gt=0, le=1))]
"""A finite number in (0, 1]."""
Seed = Annotated[int, AfterValidator(SEED)]
"""A whole number in [0, 2^63 - 1], as ``--seed``."""


def check_property(text: str) -> str:
    """``text`` if it parses as a PCTL property (a ``ValueError`` saying why otherwise)."""
    from save_odd.errors import PropertyParseError
    from save_odd.pctl.parser import parse_property

    try:
        parse_property(text)
    except PropertyParseError as exc:
        raise ValueError(f"not a PCTL property ({exc})") from None
    return text


PropertyText = Annotated[str, AfterValidator(check_property)]
"""A PCTL property, e.g. ``P<=0.2 [ F<=120 "f1" ]`` (checked when the scenario is read)."""


class SpecModel(BaseModel):
    """A part of a scenario file: frozen, and an unknown key is an error naming it."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class PerturbationSpecBase(SpecModel):
    """A perturbation as written in a scenario file (``name``, ``factor``, ``at_s``).

    A domain's subclass narrows ``name`` to its kinds and sets :attr:`runtime` to its
    runtime record, whose rule (the one ``--perturb`` uses too) checks the file's entry.
    """

    runtime: ClassVar[type[PerturbationRecord]] = PerturbationRecord
    """The domain's runtime perturbation (its ``FACTORS`` are the rule)."""

    name: str
    factor: float
    at_s: float = 0.0

    @model_validator(mode="after")
    def _rules(self) -> Self:
        rule = type(self).runtime.FACTORS
        problem = perturbation_problem(self.name, self.factor, self.at_s, rule)
        if problem is not None:
            raise ValueError(problem)
        return self

    def to_perturbation(self) -> Perturbation:
        """The domain's runtime perturbation."""
        return type(self).runtime(name=self.name, factor=self.factor, at_s=self.at_s)


class ScenarioBase(SpecModel):
    """What every scenario file has: name, ODD, seed, time step, horizon, perturbations, properties.

    ``properties`` are the case study's PCTL requirements (checked by ``save-odd design`` and
    monitored by ``save-odd deploy`` unless ``--property`` overrides them); each must parse.

    Attributes:
        max_steps: Most steps per episode (``horizon_s / time_step_s``); a domain may lower it.
        expected: What the error of a file that is not a mapping says it expected.
    """

    max_steps: ClassVar[int] = MAX_STEPS
    expected: ClassVar[str] = "a mapping (a scenario file)"

    domain: str
    name: str = "scenario"
    odd: str = "odd.yaml"
    seed: Seed = 0
    time_step_s: Positive = 1.0
    horizon_s: Positive = 600.0
    perturbations: tuple[PerturbationSpecBase, ...] = ()
    properties: tuple[PropertyText, ...] = ()
    source: str = Field(default="<string>", exclude=True)

    @model_validator(mode="after")
    def _horizon(self) -> Self:
        if self.horizon_s < self.time_step_s:
            raise ValueError("horizon_s must be at least one time step")
        steps = self.horizon_s / self.time_step_s
        if steps > self.max_steps + 0.5:
            raise ValueError(
                f"horizon_s / time_step_s must be at most {self.max_steps:,} steps, got "
                f"{self.horizon_s:g} / {self.time_step_s:g} = {steps:,.0f}"
            )
        for i, p in enumerate(self.perturbations):
            if p.at_s >= self.horizon_s:
                raise ValueError(
                    f"perturbations[{i}] ({p.name}) starts at {p.at_s:g} s, not before the "
                    f"horizon of {self.horizon_s:g} s: it would never act"
                )
        return self

    @property
    def steps(self) -> int:
        """Steps per episode (``horizon_s / time_step_s``, rounded)."""
        return max(1, round(self.horizon_s / self.time_step_s))

    def odd_path(self) -> Path:
        """The ODD file, relative to the scenario file's folder."""
        p = Path(self.odd)
        if p.is_absolute() or self.source.startswith("<"):
            return p
        return Path(self.source).parent / p

    def perturbation_list(self) -> list[Perturbation]:
        """The perturbations of the file, in its order, as runtime objects."""
        return [p.to_perturbation() for p in self.perturbations]

    def without_perturbations(self, names: Collection[str] | None = None) -> Self:
        """A copy without the perturbations named (None: without any)."""
        kept = () if names is None else tuple(p for p in self.perturbations if p.name not in names)
        return self.model_copy(update={"perturbations": kept})

    @classmethod
    def from_located(cls, located: LocatedYaml) -> Self:
        """The scenario of a parsed YAML document (one line naming file, line and field)."""
        if not isinstance(located.data, dict):
            raise ScenarioError(f"{located.source}: expected {cls.expected}")
        data: dict[str, Any] = {**located.data, "source": located.source}
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            raise ScenarioError(describe_validation_error(located, exc)) from None

    @classmethod
    def from_text(cls, text: str, *, source: str = "<string>") -> Self:
        """Parse a scenario from YAML text (errors name source, line and field).

        Raises:
            ScenarioError: The text is not valid YAML or not a valid scenario.
        """
        return cls.from_located(load_located_yaml(text, source=source, error=ScenarioError))

    @classmethod
    def read(cls, path: str | Path) -> Self:
        """Read and validate a scenario YAML file (``odd`` resolved from the file's folder).

        Raises:
            ScenarioError: The file cannot be read or is malformed (the message names file,
                line and field).
        """
        return cls.from_located(read_located_yaml(path, what="scenario file", error=ScenarioError))
