"""``CheckMethod``: how to check, as one value (point or robust, which engine, which confidence)."""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, Literal, TypeAlias, get_args

from save_odd.errors import OptionError

__all__ = ["DEFAULT_CONFIDENCE", "DEFAULT_METHOD", "CheckMethod", "EngineName"]

EngineName: TypeAlias = Literal["native", "storm"]
"""The point-check engines: ``native`` (numpy/scipy) and ``storm`` (stormpy, in memory)."""

DEFAULT_CONFIDENCE = 0.95
"""1 - delta of the data's intervals when a robust check names none."""


@dataclass(frozen=True, repr=False)
class CheckMethod:
    """How every check of an analysis is done: point or robust, by which engine, how confident.

    A point check takes the model's own (estimated) matrix; a robust check takes the worst case
    over every matrix inside the data's intervals at ``confidence``
    (:func:`save_odd.engine.robust.robust_check`). Synthesis, selection and criticality take one
    ``method=`` and check every model the same way.

    Attributes:
        engine: ``native`` or ``storm`` (the robust check runs on ``native`` only).
        robust: Check the worst case over the data's intervals instead of the point estimate.
        confidence: 1 - delta of the intervals, in (0, 1); used by robust checks only.

    Raises:
        OptionError: An unknown engine, a non-bool ``robust``, a confidence outside (0, 1), or
            a robust check asked of the ``storm`` engine.

    Example:
        >>> CheckMethod()
        CheckMethod(engine='native')
        >>> CheckMethod(robust=True)
        CheckMethod(engine='native', robust=True, confidence=0.95)
        >>> CheckMethod(engine="prism")
        Traceback (most recent call last):
        ...
        save_odd.errors.OptionError: unknown engine 'prism'; use native or storm
    """

    engine: EngineName = "native"
    robust: bool = False
    confidence: float = DEFAULT_CONFIDENCE

    def __post_init__(self) -> None:
        engines = get_args(EngineName)
        if not isinstance(self.engine, str) or self.engine not in engines:
            raise OptionError(f"unknown engine {self.engine!r}; use {' or '.join(engines)}")
        if not isinstance(self.robust, bool):
            raise OptionError(f"robust must be True or False, got {self.robust!r}")
        confidence = self.confidence
        if (
            isinstance(confidence, bool)
            or not isinstance(confidence, numbers.Real)
            or not math.isfinite(float(confidence))
            or not 0.0 < float(confidence) < 1.0
        ):
            raise OptionError(f"confidence must be in (0, 1), got {confidence!r}")
        object.__setattr__(self, "confidence", float(confidence))
        if self.robust and self.engine != "native":
            raise OptionError(
                f"the robust check runs on the native engine only, not {self.engine!r}"
            )

    def __repr__(self) -> str:
        parts = [f"engine={self.engine!r}"]
        if self.robust or self.confidence != DEFAULT_CONFIDENCE:
            parts += [f"robust={self.robust!r}", f"confidence={self.confidence!r}"]
        return f"CheckMethod({', '.join(parts)})"

    def to_dict(self) -> dict[str, Any]:
        """The JSON form ``{"engine", "robust", "confidence"}``."""
        return {"engine": self.engine, "robust": self.robust, "confidence": self.confidence}


DEFAULT_METHOD = CheckMethod()
"""The point check on the native engine: what every analysis does unless told otherwise."""
