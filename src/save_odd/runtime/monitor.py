"""Monitor: validate an observation and turn it into timestamped situation/failure events."""

from __future__ import annotations

import math
from collections.abc import Sequence

from save_odd.errors import ObservationError, OddSpecError
from save_odd.odd import ODD
from save_odd.odd.situation import OutOfOdd
from save_odd.runtime.events import MonitorEvent, Observation

__all__ = ["Monitor"]


class Monitor:
    """Classifies observations; rejects bad ones with :class:`ObservationError`.

    Rejected: a NaN (time or any number), an attribute or quantity the ODD does not know, a
    value not among an attribute's values, an unknown situation or failure, time going
    backwards, a missing attribute. Accepted but outside the ODD (an ``out_of_odd`` event): a
    quantity outside the ODD's ``out_of_odd`` range, or a combination the ODD excludes.

    Args:
        situations: Situation ids, in model order.
        failures: Failure names.
        odd: The ODD, needed to classify raw ``values`` and to accept situation names.
    """

    def __init__(
        self, situations: Sequence[str], failures: Sequence[str], odd: ODD | None = None
    ) -> None:
        self.situations = tuple(situations)
        self.failures = tuple(failures)
        self.odd = odd
        self._ids = set(self.situations)
        self._numeric: set[str] = set()
        self._categorical: dict[str, tuple[str, ...]] = {}
        if odd is not None:
            if tuple(s.id for s in odd.situations) != self.situations:
                raise OddSpecError("the ODD's situations differ from the model's")
            self._numeric = set(odd.spec.out_of_odd)
            for a in odd.attributes:
                self._categorical[a.name] = tuple(a.values)
                if a.bins is not None:
                    self._numeric.add(a.bins.observe)

    def read(self, obs: Observation, last_t: float | None) -> list[MonitorEvent]:
        """The events of one observation (a situation or out-of-ODD event, then any failure).

        Args:
            obs: The observation.
            last_t: Timestamp of the stream's last accepted observation (None: none yet);
                time runs per stream, so streams with clocks apart are all accepted.

        Returns:
            One or two events.

        Raises:
            ObservationError: The observation is rejected; the message says why.
        """
        t = obs.t
        if not isinstance(t, int | float) or math.isnan(t) or math.isinf(t):
            raise ObservationError(f"seq {obs.seq}: timestamp {t!r} is not a finite number")
        if last_t is not None and t < last_t:
            raise ObservationError(
                f"seq {obs.seq}: time goes backwards on stream {obs.stream} ({t:g} < {last_t:g})"
            )
        if obs.failure is not None and obs.failure not in self.failures:
            raise ObservationError(
                f"seq {obs.seq}: unknown failure {obs.failure!r} (known: {list(self.failures)})"
            )
        first = self._situation_event(obs)
        events = [first]
        if obs.failure is not None:
            events.append(MonitorEvent(obs.seq, float(t), obs.stream, "failure", obs.failure))
        return events

    def _situation_event(self, obs: Observation) -> MonitorEvent:
        seq, t, stream = obs.seq, float(obs.t), obs.stream
        if (obs.situation is None) == (obs.values is None):
            raise ObservationError(f"seq {seq}: give exactly one of situation or values")
        if obs.situation is not None:
            key = obs.situation
            if key in self._ids:
                return MonitorEvent(seq, t, stream, "situation", key)
            if self.odd is not None:
                found = next((s for s in self.odd.situations if s.name == key), None)
                if found is not None:
                    return MonitorEvent(seq, t, stream, "situation", found.id)
            raise ObservationError(f"seq {seq}: unknown situation {key!r}")
        if self.odd is None:
            raise ObservationError(f"seq {seq}: raw values need an ODD to classify them")
        values = obs.values or {}
        for name, value in values.items():
            if name in self._numeric:
                if isinstance(value, bool) or not isinstance(value, int | float):
                    raise ObservationError(f"seq {seq}: {name} = {value!r} is not a number")
                if math.isnan(value):
                    raise ObservationError(f"seq {seq}: {name} is NaN")
            elif name in self._categorical:
                if str(value) not in self._categorical[name]:
                    raise ObservationError(
                        f"seq {seq}: unknown value {value!r} of attribute {name!r} "
                        f"(known: {list(self._categorical[name])})"
                    )
            else:
                known = sorted(self._numeric | set(self._categorical))
                raise ObservationError(f"seq {seq}: unknown attribute {name!r} (known: {known})")
        try:
            verdict = self.odd.classify(values)
        except OddSpecError as exc:
            raise ObservationError(f"seq {seq}: {exc}") from None
        if isinstance(verdict, OutOfOdd):
            return MonitorEvent(seq, t, stream, "out_of_odd", None, verdict.reason)
        return MonitorEvent(seq, t, stream, "situation", verdict.id)
