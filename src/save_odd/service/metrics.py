"""Prometheus metrics of the service: observations, decisions by kind, latency, check time."""

from __future__ import annotations

from collections.abc import Iterable

from save_odd.runtime import Decision

__all__ = ["LATENCY_BUCKETS", "Metrics"]

LATENCY_BUCKETS: tuple[float, ...] = (
    0.0005,
    0.001,
    0.002,
    0.005,
    0.01,
    0.02,
    0.05,
    0.1,
    0.2,
    0.5,
    1.0,
    2.0,
    5.0,
)
"""Histogram buckets (seconds) of the loop latency and the model-check time."""


class Metrics:
    """The service's counters in a registry of its own (several apps in one process are fine).

    Attributes:
        registry: The ``prometheus_client`` registry.
    """

    def __init__(self) -> None:
        from prometheus_client import CollectorRegistry, Counter, Gauge, Histogram

        self.registry = CollectorRegistry()
        self._observations = Counter(
            "save_odd_observations",
            "Observations received (replays included).",
            registry=self.registry,
        )
        self._decisions = Counter(
            "save_odd_decisions",
            "Decisions answered, by kind.",
            ["kind"],
            registry=self.registry,
        )
        self._latency = Histogram(
            "save_odd_loop_latency_seconds",
            "Wall time of one MAPE-K iteration.",
            buckets=LATENCY_BUCKETS,
            registry=self.registry,
        )
        self._check = Histogram(
            "save_odd_model_check_seconds",
            "Wall time of one check of every situation against every property.",
            buckets=LATENCY_BUCKETS,
            registry=self.registry,
        )
        self._last_seq = Gauge(
            "save_odd_last_seq", "Last sequence number processed.", registry=self.registry
        )

    def observed(self, decisions: Iterable[Decision], last_seq: int) -> None:
        """Count a request's decisions; ``last_seq`` is the loop's after them."""
        for d in decisions:
            self._observations.inc()
            self._decisions.labels(kind=d.kind).inc()
            if not d.replayed:
                self._latency.observe(d.latency_s)
        self._last_seq.set(last_seq)

    def checked(self, seconds: float) -> None:
        """Record one model check's wall time."""
        self._check.observe(seconds)

    def text(self) -> bytes:
        """The Prometheus text exposition."""
        from prometheus_client import generate_latest

        return bytes(generate_latest(self.registry))
