"""Every limit and timeout of the service: sizes, JSON shape, connections, time to send.

One place decides them (:class:`Limits`); the ASGI middleware :class:`BodyLimit` enforces the
body size and the time a body may take, :func:`bounded_json` the shape of a JSON document, and
:mod:`save_odd.service.guard` the connections themselves (count, idle, header and body time).
"""

from __future__ import annotations

import json
from collections.abc import Awaitable, Callable, MutableMapping
from dataclasses import dataclass
from typing import Any

from save_odd.errors import OptionError

__all__ = ["BodyLimit", "JsonTooComplex", "Limits", "bounded_json"]

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
App = Callable[[Scope, Receive, Send], Awaitable[None]]


@dataclass(frozen=True)
class Limits:
    """How much one request may carry, and how long a peer may take to send it.

    Attributes:
        max_body_bytes: Largest request body (HTTP) or message (WebSocket), in bytes.
        max_batch: Most observations in one request or message.
        max_depth: Deepest nesting of a JSON document (an observation batch needs 3).
        max_number_chars: Longest number literal in a JSON document, in characters.
        max_connections: Most open connections; one more is closed as soon as it is accepted.
        header_timeout_s: Seconds a new connection may take to send its request headers.
        body_timeout_s: Seconds a request may take to send its whole body (authenticated or
            not); past it the connection is closed.
        idle_timeout_s: Seconds a kept-alive connection may wait for its next request.
        shutdown_timeout_s: Seconds SIGTERM waits for requests in progress before closing.
        send_timeout_s: Seconds a WebSocket send may wait on a peer that does not read.
        max_seq_step: Most a stream's sequence number may move past its last one.
        max_t_step_s: Most seconds an observation's ``t`` may move past the last one.
    """

    max_body_bytes: int = 1_048_576
    max_batch: int = 1000
    max_depth: int = 16
    max_number_chars: int = 40
    max_connections: int = 256
    header_timeout_s: float = 10.0
    body_timeout_s: float = 30.0
    idle_timeout_s: float = 5.0
    shutdown_timeout_s: float = 5.0
    send_timeout_s: float = 10.0
    max_seq_step: int = 1_000_000
    max_t_step_s: float = 31_536_000.0

    def __post_init__(self) -> None:
        if self.max_body_bytes < 1024:
            raise OptionError(f"max_body_bytes must be >= 1024, got {self.max_body_bytes}")
        for name in ("max_batch", "max_connections", "max_seq_step"):
            if getattr(self, name) < 1:
                raise OptionError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.max_depth < 3:
            raise OptionError(f"max_depth must be >= 3, got {self.max_depth}")
        if self.max_number_chars < 20:
            raise OptionError(f"max_number_chars must be >= 20, got {self.max_number_chars}")
        for name in (
            "header_timeout_s",
            "body_timeout_s",
            "idle_timeout_s",
            "shutdown_timeout_s",
            "send_timeout_s",
            "max_t_step_s",
        ):
            value = getattr(self, name)
            if not value > 0 or value == float("inf"):
                raise OptionError(f"{name} must be a positive number of seconds, got {value}")


class JsonTooComplex(ValueError):
    """A JSON document nested too deep or holding a number too long (the message says which)."""


def bounded_json(raw: bytes | str, limits: Limits) -> Any:
    """Parse ``raw`` as JSON within ``limits``: bounded depth and number length.

    Python's parser would recurse until it fails on deep nesting and build integers of any
    length; both are refused here with one line, before any value reaches a model.

    Raises:
        JsonTooComplex: Nested deeper than ``max_depth``, or a number literal longer than
            ``max_number_chars``.
        ValueError: Not JSON (or not UTF-8).
    """
    cap = limits.max_number_chars

    def number(text: str) -> str:
        if len(text) > cap:
            raise JsonTooComplex(f"a number of {len(text)} characters (at most {cap})")
        return text

    def whole(text: str) -> int:
        return int(number(text))

    def real(text: str) -> float:
        return float(number(text))

    try:
        data = json.loads(raw, parse_int=whole, parse_float=real)
    except RecursionError:
        raise JsonTooComplex(f"nested deeper than {limits.max_depth} levels") from None
    _check_depth(data, limits.max_depth)
    return data


def _check_depth(data: Any, max_depth: int) -> None:
    """Raise :class:`JsonTooComplex` when ``data`` nests containers deeper than ``max_depth``."""
    level: list[Any] = [data]
    depth = 0
    while level:
        nested = [x for x in level if isinstance(x, list | dict)]
        if not nested:
            return
        depth += 1
        if depth > max_depth:
            raise JsonTooComplex(f"nested deeper than {max_depth} levels")
        level = [v for x in nested for v in (x.values() if isinstance(x, dict) else x)]


class _TooLarge(Exception):
    pass


class BodyLimit:
    """ASGI middleware: a request body over ``max_bytes`` is answered 413, unread beyond it."""

    def __init__(self, app: App, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Pass the request on, counting its body."""
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = 0
                if declared > self.max_bytes:
                    await self._refuse(send)
                    return
        seen = 0
        started = False

        async def counted() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    raise _TooLarge
            return message

        async def watched(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counted, watched)
        except _TooLarge:
            if not started:
                await self._refuse(send)

    async def _refuse(self, send: Send) -> None:
        body = json.dumps({"detail": f"body: larger than {self.max_bytes} bytes"}).encode()
        await send(
            {
                "type": "http.response.start",
                "status": 413,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})
