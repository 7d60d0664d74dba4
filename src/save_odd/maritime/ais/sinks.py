"""Where the live monitor's observations go: a MAPE-K loop in process or a running service."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from save_odd.errors import AisError, DependencyNotInstalled, ServiceError
from save_odd.io.text import read_text
from save_odd.maritime.ais.live import StepRow
from save_odd.odd import ODD
from save_odd.runtime import Decision, MapeLoop, Observation, RecordingSystem, RuntimeConfig
from save_odd.scg import AugmentedSCG

__all__ = [
    "DecisionSink",
    "LoopSink",
    "ServiceSink",
    "empty_model",
    "observation_of",
    "read_token",
]

ROWS_PER_STEP = 16
"""Sequence numbers are ``k * ROWS_PER_STEP + i`` (row ``i`` of step ``k``): the same data give
the same numbers, so feeding a recording again into the same knowledge base replays it."""


@runtime_checkable
class DecisionSink(Protocol):
    """Takes observations, returns the loop's decision on each (in order)."""

    def observe(self, observations: list[Observation]) -> list[Decision]:
        """Process the observations of one step."""
        ...


def observation_of(row: StepRow, index: int = 0) -> Observation:
    """The loop's observation of one classified step (raw values: the loop classifies them).

    The stream is the row's episode, so transitions are counted within an episode as
    ``save-odd learn`` counts them in the offline traces.
    """
    return Observation(
        seq=row.k * ROWS_PER_STEP + min(index, ROWS_PER_STEP - 1),
        t=row.t,
        stream=row.episode,
        values=dict(row.values),
        failure=row.failure,
    )


def empty_model(odd: ODD) -> AugmentedSCG:
    """An SCG over the ODD's situations and failures with no transition counted yet."""
    n = len(odd.situations) + len(odd.failures)
    return AugmentedSCG.from_counts(
        np.zeros((n, n)),
        situations=[s.id for s in odd.situations],
        failures=odd.failures,
        names=[s.name for s in odd.situations],
        odd=odd,
    )


class LoopSink:
    """A MAPE-K loop in this process (:meth:`MapeLoop.open` on a knowledge base).

    The loop starts from ``model`` (a design-time SCG, e.g. ``save-odd learn`` on the traces of
    ``save-odd ais``) or, without one, from an SCG with no counts that it learns from the
    stream alone. The managed system only records what it is told (the monitor watches; it
    steers nothing).

    Args:
        knowledge: The SQLite knowledge base (resumed when it exists).
        odd: The ODD.
        model: Design-time SCG (None: :func:`empty_model`).
        properties: PCTL properties (None: the runtime defaults).
    """

    def __init__(
        self,
        knowledge: str | Path,
        odd: ODD,
        *,
        model: AugmentedSCG | None = None,
        properties: Sequence[str] | None = None,
    ) -> None:
        scg = model if model is not None else empty_model(odd)
        if scg.states != tuple(s.id for s in odd.situations) + tuple(odd.failures):
            raise AisError(
                f"the SCG has states {list(scg.states)[:4]}..., not the ODD's situations and "
                "failures"
            )
        cfg = RuntimeConfig(properties=tuple(properties)) if properties else RuntimeConfig()
        self.system = RecordingSystem()
        self.loop = MapeLoop.open(knowledge, model=scg, managed=self.system, config=cfg, odd=odd)

    def observe(self, observations: list[Observation]) -> list[Decision]:
        """Step the loop through the observations."""
        return [self.loop.step(o) for o in observations]

    def close(self) -> None:
        """Close the knowledge base."""
        self.loop.close()


class ServiceSink:
    """A running SAVE service, through its client (``save_odd.runtime.client.SaveClient``).

    Args:
        url: The service's base URL.
        token: The bearer token (from ``SAVE_ODD_TOKEN`` or a token file, never the command
            line).
        timeout: Seconds per request.
    """

    def __init__(self, url: str, *, token: str | None = None, timeout: float = 10.0) -> None:
        try:
            from save_odd.runtime.client import SaveClient  # type: ignore[import-not-found,unused-ignore]
        except ImportError as exc:
            raise DependencyNotInstalled(
                f"--serve needs the service client (save_odd.runtime.client): {exc}"
            ) from None
        self.client: Any = SaveClient(url, token=token, timeout=timeout)

    def observe(self, observations: list[Observation]) -> list[Decision]:
        """Send the observations; the service's decisions come back."""
        return list(self.client.observe(observations))

    def close(self) -> None:
        """Close the client if it can be closed."""
        close = getattr(self.client, "close", None)
        if callable(close):
            close()


def read_token(env: dict[str, str] | None, token_file: Path | None) -> str | None:
    """The service token: a token file's first line, else ``SAVE_ODD_TOKEN``, else none.

    Raises:
        SaveOddError: The token file cannot be read or is empty.
    """
    if token_file is not None:
        text = read_text(token_file, what="the token file", error=ServiceError).strip()
        if not text:
            raise ServiceError(f"{token_file}: the token file is empty")
        return text.splitlines()[0].strip()
    value = (env or {}).get("SAVE_ODD_TOKEN", "").strip()
    return value or None
