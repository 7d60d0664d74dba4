"""The exceptions SAVE-ODD raises, as one small tree.

::

    SaveOddError
    ├── OddSpecError            an ODD specification is malformed
    ├── TraceError              a trace file has a bad row or column
    ├── ScgFormatError          an augmented SCG file cannot be read
    ├── NotStochasticError      a probability row is negative or does not sum to 1
    ├── UnknownStateError       a situation or failure name is not in the model
    ├── UnknownLabelError       a property names a label the model does not have
    ├── PropertyParseError      a PCTL property does not parse
    ├── ScenarioError           a maritime scenario or perturbation is malformed
    ├── AisError                AIS input cannot be read
    ├── ObservationError        a runtime observation is rejected
    ├── OptionError             an API option (engine, layout, aggregation, ...) is not allowed
    ├── LimitError              a bound or size exceeds a documented work or memory limit
    ├── ServiceError            the SAVE service refused a request or cannot be reached
    └── DependencyNotInstalled  an optional dependency (e.g. stormpy) is missing

The CLI turns any :class:`SaveOddError` into one line on stderr and exit code 2.
"""

from __future__ import annotations

__all__ = [
    "AisError",
    "DependencyNotInstalled",
    "LimitError",
    "NotStochasticError",
    "ObservationError",
    "OddSpecError",
    "OptionError",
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


class ScenarioError(SaveOddError):
    """A maritime scenario, controller or perturbation is malformed."""


class AisError(SaveOddError):
    """AIS input cannot be read."""


class ObservationError(SaveOddError):
    """A runtime observation is rejected (NaN, unknown value, time going backwards)."""


class OptionError(SaveOddError, ValueError):
    """An option of the API has a value it does not accept (the message names the option).

    For example an unknown engine, matrix layout or aggregation, or a confidence outside (0, 1).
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
