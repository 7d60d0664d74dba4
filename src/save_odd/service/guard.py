"""Connections a peer may hold: uvicorn's h11 protocol with a cap, header and body deadlines.

uvicorn bounds how long a kept-alive connection may idle between requests, but not how long a
new connection may stay silent, take to send its headers, or trickle its body, and it accepts
connections until the process runs out of descriptors. :func:`guarded_protocol` makes the
protocol class that closes a connection past :attr:`Limits.max_connections` as soon as it is
accepted, and any request whose headers (``header_timeout_s``) or body (``body_timeout_s``)
are not in on time, whether it carries a token or not; at shutdown, a request whose body is
still arriving is closed at once (nothing of it was processed, so nothing is lost).
:func:`server_config` is the one place the service's uvicorn settings are decided.
"""

from __future__ import annotations

import asyncio
import logging
import resource
from typing import TYPE_CHECKING, Any

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

from save_odd.errors import ServiceError
from save_odd.service.limits import Limits

if TYPE_CHECKING:
    import uvicorn

__all__ = ["DESCRIPTORS_SPARE", "check_descriptors", "guarded_protocol", "server_config"]

DESCRIPTORS_SPARE = 64
"""Descriptors kept free beside the connections (the knowledge base, logs, the listener)."""

log = logging.getLogger(__name__)


def guarded_protocol(limits: Limits) -> type[H11Protocol]:
    """Uvicorn's h11 protocol bounded by ``limits`` (a class, as ``uvicorn.Config(http=...)``)."""

    class GuardedH11(H11Protocol):
        """One connection: closed when over the cap, or when a request is late."""

        _timer: asyncio.TimerHandle | None = None
        _timing: str = ""

        def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
            super().connection_made(transport)
            if len(self.connections) > limits.max_connections:
                self.connections.discard(self)
                self.transport.abort()
                return
            self._arm("headers", limits.header_timeout_s)

        def connection_lost(self, exc: Exception | None) -> None:
            self._disarm()
            super().connection_lost(exc)

        def data_received(self, data: bytes) -> None:
            super().data_received(data)
            state = self.conn.their_state
            if state is h11.IDLE:
                if self._timing == "":  # a new request begins on a kept-alive connection
                    self._arm("headers", limits.header_timeout_s)
            else:
                self._follow()

        def on_response_complete(self) -> None:
            super().on_response_complete()
            if self.conn.their_state is h11.IDLE:
                self._disarm()  # uvicorn's keep-alive timeout watches the silence
            else:
                self._follow()

        def shutdown(self) -> None:
            if self.conn.their_state is h11.SEND_BODY:
                self.transport.close()  # half-sent: not processed, nothing to wait for
                return
            super().shutdown()

        def _follow(self) -> None:
            """Arm the body deadline while a body arrives; none while the application works."""
            if self.transport.is_closing():
                return
            if self.conn.their_state is h11.SEND_BODY:
                if self._timing != "body":
                    self._arm("body", limits.body_timeout_s)
            else:
                self._disarm()

        def _arm(self, what: str, seconds: float) -> None:
            self._disarm()
            self._timing = what
            self._timer = self.loop.call_later(seconds, self._late)

        def _disarm(self) -> None:
            if self._timer is not None:
                self._timer.cancel()
            self._timer, self._timing = None, ""

        def _late(self) -> None:
            what, self._timer = self._timing, None
            if not self.transport.is_closing():
                log.info("closing a connection whose %s were not sent in time", what)
                self.transport.close()

    return GuardedH11


def check_descriptors(limits: Limits) -> None:
    """Make room for ``max_connections`` descriptors, or refuse before listening.

    Raises the soft limit on open files towards the hard one when it is too low; a hard
    limit below what the cap needs is refused in one line (a server that runs out of
    descriptors fails every accept and logs each failure).

    Raises:
        ServiceError: The process may not open enough descriptors for the cap.
    """
    need = limits.max_connections + DESCRIPTORS_SPARE
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft != resource.RLIM_INFINITY and soft < need:
        if hard != resource.RLIM_INFINITY and hard < need:
            raise ServiceError(
                f"--max-connections {limits.max_connections}: needs {need} open files, "
                f"the limit is {hard} (ulimit -n)"
            )
        resource.setrlimit(resource.RLIMIT_NOFILE, (need, hard))


def server_config(application: Any, limits: Limits) -> uvicorn.Config:
    """The uvicorn settings of ``save-odd serve``: the guarded protocol and every timeout."""
    import uvicorn

    return uvicorn.Config(
        application,
        http=guarded_protocol(limits),
        log_level="warning",
        access_log=False,
        lifespan="on",
        limit_concurrency=limits.max_connections,
        timeout_keep_alive=max(1, round(limits.idle_timeout_s)),
        timeout_graceful_shutdown=max(1, round(limits.shutdown_timeout_s)),
        h11_max_incomplete_event_size=64 * 1024,
        ws_max_size=limits.max_body_bytes,
        ws_ping_interval=20.0,
        ws_ping_timeout=limits.send_timeout_s,
    )
