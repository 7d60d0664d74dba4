"""The exceptions SAVE-ODD raises, as one small tree.

::

    SaveOddError
    ├── OddSpecError            an ODD specification is malformed
    ├── TraceError              a trace file has a bad row or column
    ├── ScgFormatError          an augmented SCG file cannot be read
    ├── ModelError              an augmented SCG built through the API is inconsistent
    ├── NotStochasticError      a probability row is negative or does not sum to 1
    ├── UnknownStateError       a situation or failure name is not in the model
    ├── UnknownLabelError       a property names a label the model does not have
    ├── PropertyParseError      a PCTL property does not parse
    ├── FormulaError            a PCTL formula built through the API is malformed (a ValueError)
    ├── ScenarioError           a maritime scenario or perturbation is malformed
    ├── AisError                AIS input cannot be read
    ├── ObservationError        a runtime observation is rejected
    ├── KnowledgeError          a SQLite knowledge base cannot be used (damaged, other model)
    ├── ExperimentError         an experiment's inputs, the authors' artefacts or a run folder
    ├── OutputError             an output file or folder cannot be written
    ├── OptionError             an API option or argument is not allowed (a ValueError)
    ├── LimitError              a bound or size exceeds a documented work or memory limit
    ├── ServiceError            the SAVE service refused a request or cannot be reached
    └── DependencyNotInstalled  an optional dependency (e.g. stormpy) is missing

The CLI turns any :class:`SaveOddError` into one line on stderr and exit code 2.
"""

from __future__ import annotations

__all__ = [
    "AisError",
    "DependencyNotInstalled",
    "ExperimentError",
    "FormulaError",
    "KnowledgeError",
    "LimitError",
    "ModelError",
    "NotStochasticError",
    "ObservationError",
    "OddSpecError",
    "OptionError",
    "OutputError",
    "PropertyParseError",
    "SaveOddError",
    "ScenarioError",
    "ScgFormatError",
    "ServiceError",
    "TraceError",
    "UnknownLabelError",
    "UnknownStateError",
]


class SaveOddError(Exception):
    """Base class of every error SAVE-ODD raises on purpose."""


class OddSpecError(SaveOddError):
    """An ODD specification is malformed (the message names file, line and field)."""


class TraceError(SaveOddError):
    """A trace file has a bad row, column or value (the message names file and row)."""


class ScgFormatError(SaveOddError):
    """An augmented SCG file cannot be read (the message names the file and what is wrong)."""


class ModelError(SaveOddError):
    """An augmented SCG is inconsistent: shapes, names, labels or sinks that do not fit."""


class NotStochasticError(SaveOddError):
    """A probability row has a negative entry or does not sum to 1."""


class UnknownStateError(SaveOddError, KeyError):
    """A situation or failure name is not a state of the model."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class UnknownLabelError(SaveOddError):
    """A property names a label that the model does not define."""


class PropertyParseError(SaveOddError):
    """A PCTL property does not parse (the message shows where)."""


class FormulaError(SaveOddError, ValueError):
    """A PCTL formula built through the API is malformed (e.g. a bound outside [0, 1])."""


class ScenarioError(SaveOddError):
    """A maritime scenario, controller or perturbation is malformed."""


class AisError(SaveOddError):
    """AIS input cannot be read."""


class ObservationError(SaveOddError):
    """A runtime observation is rejected (NaN, unknown value, time going backwards)."""


class KnowledgeError(SaveOddError):
    """A SQLite knowledge base is damaged or was made for another model or configuration."""


class ExperimentError(SaveOddError):
    """An experiment's input, the authors' artefacts or a run folder cannot be used."""


class OutputError(SaveOddError):
    """An output file or folder cannot be written (the message names the path)."""


class OptionError(SaveOddError, ValueError):
    """An option or argument of the API has a value it does not accept (the message names it).

    For example an unknown engine, matrix layout or aggregation, a confidence outside (0, 1),
    a negative step bound, or a failure state where a situation is needed.
    """


class ServiceError(SaveOddError):
    """The SAVE service refused a request or cannot be reached (the message says which).

    Attributes:
        status: The HTTP status code (None when no answer came).
    """

    def __init__(self, message: str, status: int | None = None) -> None:
        super().__init__(message)
        self.status = status


class DependencyNotInstalled(SaveOddError, ImportError):
    """An optional dependency is needed for this feature but is not installed."""


class LimitError(SaveOddError):
    """A computation would exceed a documented work or memory limit (the message names both)."""
