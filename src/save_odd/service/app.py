"""The FastAPI application: the MAPE-K loop's endpoints over HTTP and WebSocket."""

from __future__ import annotations

import asyncio
import json
import logging
import sqlite3
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import FastAPI, Query, Request, WebSocket, WebSocketDisconnect
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, TypeAdapter, ValidationError
from starlette.concurrency import run_in_threadpool
from starlette.requests import ClientDisconnect

from save_odd.runtime import Decision, Observation
from save_odd.service.auth import authorised
from save_odd.service.host import LoopHost, ServiceSetup
from save_odd.service.limits import (
    App,
    BodyLimit,
    JsonTooComplex,
    Limits,
    Receive,
    Scope,
    Send,
    bounded_json,
)
from save_odd.service.metrics import Metrics
from save_odd.service.schemas import (
    CriticalityOut,
    DecisionOut,
    ModelOut,
    ObservationIn,
    Problem,
    StateOut,
    decision_json,
)

__all__ = ["API_PREFIX", "Auth", "BadBody", "create_app", "one_line", "parse_observations"]

API_PREFIX = "/v1"
"""Path prefix of the versioned endpoints."""

_BATCH = TypeAdapter(list[ObservationIn])
log = logging.getLogger(__name__)
_OPEN = ("/healthz",)
_REFUSED: dict[int | str, dict[str, Any]] = {
    401: {"model": Problem, "description": "Missing or wrong token"}
}


class BadBody(ValueError):
    """A request body or message that is not observations (the message names the field)."""


def one_line(exc: ValidationError, prefix: str = "body") -> str:
    """The first validation error as ``field.path: what is wrong``."""
    first = exc.errors()[0]
    where = ".".join(str(x) for x in (prefix, *first["loc"]))
    return f"{where}: {first['msg']}"


def parse_observations(
    raw: bytes | str, max_batch: int, *, limits: Limits | None = None
) -> tuple[list[Observation], bool]:
    """Observations from a JSON object or array; also whether it was one object.

    The JSON is read within ``limits`` (depth, number length): a batch holding one
    observation that breaks them is refused whole, as any other bad body.

    Raises:
        BadBody: Not JSON, nested too deep, a number too long, not observations, or a batch
            longer than ``max_batch``.
    """
    try:
        data = bounded_json(raw, limits or Limits())
    except JsonTooComplex as exc:
        raise BadBody(f"body: {exc}") from None
    except ValueError as exc:
        raise BadBody(f"body: not JSON ({' '.join(str(exc).split())})") from None
    try:
        if isinstance(data, list):
            if len(data) > max_batch:
                raise BadBody(f"body: a batch of {len(data)} observations, at most {max_batch}")
            if not data:
                raise BadBody("body: an empty batch")
            return [o.to_observation() for o in _BATCH.validate_python(data)], False
        if not isinstance(data, dict):
            raise BadBody("body: expected an observation (object) or a batch (array)")
        return [ObservationIn.model_validate(data).to_observation()], True
    except ValidationError as exc:
        raise BadBody(one_line(exc)) from None


class Auth:
    """ASGI middleware: every path but ``/healthz`` needs the bearer token.

    Without it an HTTP request is answered 401 and a WebSocket handshake is refused (401).
    """

    def __init__(self, app: App, token: str | None) -> None:
        self.app = app
        self.token = token

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        """Check the ``Authorization`` header, then pass the request on."""
        if self.token is None or scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        if scope["path"] in _OPEN and scope["type"] == "http":
            await self.app(scope, receive, send)
            return
        header = None
        for name, value in scope.get("headers", ()):
            if name == b"authorization":
                header = value.decode("latin-1")
        if authorised(header, self.token):
            await self.app(scope, receive, send)
            return
        body = b'{"detail":"missing or wrong bearer token"}'
        headers = [
            (b"content-type", b"application/json"),
            (b"content-length", str(len(body)).encode()),
            (b"www-authenticate", b"Bearer"),
        ]
        if scope["type"] == "http":
            await send({"type": "http.response.start", "status": 401, "headers": headers})
            await send({"type": "http.response.body", "body": body})
            return
        await receive()  # websocket.connect
        if "websocket.http.response" in scope.get("extensions", {}):
            await send({"type": "websocket.http.response.start", "status": 401, "headers": headers})
            await send({"type": "websocket.http.response.body", "body": body})
        else:
            await send({"type": "websocket.close", "code": 1008})


def _observation_body(max_batch: int) -> dict[str, Any]:
    one = ObservationIn.model_json_schema()
    many = {"type": "array", "items": one, "minItems": 1, "maxItems": max_batch}
    return {
        "requestBody": {
            "required": True,
            "content": {"application/json": {"schema": {"oneOf": [one, many]}}},
        }
    }


def create_app(
    setup: ServiceSetup,
    *,
    token: str | None = None,
    limits: Limits | None = None,
) -> FastAPI:
    """The service around one loop.

    Args:
        setup: What to open (the knowledge base is opened, or resumed, at once).
        token: The bearer token every endpoint but ``/healthz`` requires (None: open, for
            loopback only; :func:`~save_odd.service.auth.check_bind`).
        limits: Body and batch size limits.

    Returns:
        The FastAPI application; ``app.state.host`` is the loop, ``app.state.metrics`` the
        counters. The knowledge base is closed when the application shuts down.
    """
    lim = limits or Limits()
    metrics = Metrics()
    host = LoopHost(setup, on_check=metrics.checked, limits=lim)

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        yield
        host.close()

    app = FastAPI(
        title="SAVE-ODD service",
        version="1",
        summary="The SAVE MAPE-K loop over HTTP: observations in, decisions out.",
        lifespan=lifespan,
    )
    app.state.host = host
    app.state.metrics = metrics
    app.state.limits = lim

    @app.exception_handler(RequestValidationError)
    async def invalid(_: Request, exc: RequestValidationError) -> JSONResponse:
        first = exc.errors()[0]
        where = ".".join(str(x) for x in first["loc"])
        return JSONResponse({"detail": f"{where}: {first['msg']}"}, status_code=422)

    store = _Store(host, metrics)
    _add_observations(app, store, lim)
    _add_reads(app, host, metrics)
    _add_stream(app, store, lim)
    app.add_middleware(BodyLimit, max_bytes=lim.max_body_bytes)
    app.add_middleware(Auth, token=token)
    return app


def _as_json(data: Any, status: int = 200) -> Response:
    """``data`` as a JSON response (NaN refused: the schemas have no such number)."""
    return Response(
        json.dumps(data, allow_nan=False), status_code=status, media_type="application/json"
    )


@dataclass(frozen=True)
class _Store:
    """Where the HTTP and WebSocket routes hand observations to the loop."""

    host: LoopHost
    metrics: Metrics

    async def decisions(self, obs: list[Observation]) -> tuple[list[Decision] | None, str, int]:
        """The decisions of ``obs``, or (None, one line, status) when they cannot be stored."""
        try:
            got = await run_in_threadpool(self.host.observe, obs)
        except (sqlite3.OperationalError, OSError) as exc:
            log.error("knowledge base: cannot store a request (%s)", exc)
            text = " ".join(str(exc).split())
            return None, f"knowledge base: cannot store ({text}); nothing of it was stored", 507
        self.metrics.observed(got, self.host.loop.state.last_seq)
        return got, "", 200


DECISIONS_OPERATION = "decisions"
"""The operation id of ``GET /v1/decisions`` (what the observations' links name)."""

_LINKS = {
    "DecisionsSince": {
        "operationId": DECISIONS_OPERATION,
        "parameters": {"since": "$response.body#/seq"},
        "description": "The stored decisions after the one just answered (a single observation)",
    },
    "StateAfter": {"operationId": "state", "description": "The loop's state after it"},
    "CriticalityAfter": {"operationId": "criticality", "description": "Criticality after it"},
}
"""OpenAPI links from an answered observation to the reads it affects (stateful clients and
schemathesis's state machine follow them)."""


def _add_observations(app: FastAPI, store: _Store, lim: Limits) -> None:
    """``POST /v1/observations``."""

    async def observations(request: Request) -> Response:
        """One observation (answered with its decision) or a batch (a list, in order).

        Sequence numbers are per stream; a resent one returns the stored decision
        (``replayed``), other content under it is a ``conflict`` and an old number never
        received is ``out_of_order`` (neither stored). A knowledge base that cannot store
        (a full disk) answers 507 and stores nothing of the request.
        """
        try:
            body = await request.body()
        except ClientDisconnect:
            return Response(status_code=400)  # nobody to answer
        try:
            obs, single = parse_observations(body, lim.max_batch, limits=lim)
        except BadBody as exc:
            return _as_json({"detail": str(exc)}, 422)
        decisions, why, status = await store.decisions(obs)
        if decisions is None:
            return _as_json({"detail": why}, status)
        out = [decision_json(d) for d in decisions]
        return _as_json(out[0] if single else out)

    app.add_api_route(
        f"{API_PREFIX}/observations",
        observations,
        methods=["POST"],
        tags=["loop"],
        response_model=DecisionOut | list[DecisionOut],
        openapi_extra=_observation_body(lim.max_batch),
        responses={
            **_REFUSED,
            200: {"description": "The decision, or the batch's in order", "links": _LINKS},
            413: {"model": Problem, "description": "Body too large"},
            422: {"model": Problem, "description": "Bad body (one line naming the field)"},
            507: {"model": Problem, "description": "The knowledge base cannot store"},
        },
    )


def _add_reads(app: FastAPI, host: LoopHost, metrics: Metrics) -> None:
    """The read-only routes: health, state, criticality, decisions, model, metrics."""

    @app.get("/healthz", tags=["service"])
    def healthz() -> dict[str, str]:
        """Liveness (no token needed)."""
        return {"status": "ok"}

    snapshots: tuple[tuple[str, type[BaseModel], Callable[[], Any], str], ...] = (
        (
            "state",
            StateOut,
            host.state,
            "Controller, blocked situations, violated properties, last seq of each stream.",
        ),
        (
            "criticality",
            CriticalityOut,
            host.criticality,
            "Every situation's values and criticality on the current model.",
        ),
    )
    for name, schema, read, about in snapshots:
        _add_snapshot(app, name, schema, read, about)

    @app.get(
        f"{API_PREFIX}/decisions",
        operation_id=DECISIONS_OPERATION,
        tags=["loop"],
        response_model=list[DecisionOut],
        responses={**_REFUSED, 422: {"model": Problem, "description": "Bad query (one line)"}},
    )
    def decisions(
        since: Annotated[int, Query(ge=0, description="Only decisions after this seq.")] = 0,
        limit: Annotated[int, Query(ge=1, le=100_000)] = 10_000,
    ) -> Response:
        """Stored decisions (every kind but ``keep``) after ``since``, in sequence order."""
        rows = host.decisions(since, limit)
        return _as_json([{**d, "latency_s": 0.0, "replayed": True} for d in rows])

    @app.get(f"{API_PREFIX}/model", tags=["loop"], response_model=ModelOut, responses=_REFUSED)
    def model() -> Response:
        """The current augmented SCG (blocked situations as sinks), in the project format."""
        return _as_json(host.model())

    @app.get("/metrics", tags=["service"], response_class=Response, responses=_REFUSED)
    def prometheus() -> Response:
        """Prometheus text: observations, decisions by kind, latency and check-time histograms."""
        return Response(metrics.text(), media_type="text/plain; version=0.0.4; charset=utf-8")


def _add_snapshot(
    app: FastAPI, name: str, model: type[BaseModel], read: Callable[[], Any], about: str
) -> None:
    """``GET /v1/NAME``: the loop's ``read()`` now, as ``model`` says, described by ``about``.

    The endpoint is named ``name`` (its operation id, and its summary title-cased) as a
    function ``def name()`` with the docstring ``about`` would be.
    """

    def endpoint() -> Response:
        return _as_json(read())

    endpoint.__name__ = endpoint.__qualname__ = name
    endpoint.__doc__ = about
    app.get(
        f"{API_PREFIX}/{name}",
        operation_id=name,
        tags=["loop"],
        response_model=model,
        responses=_REFUSED,
    )(endpoint)


def _add_stream(app: FastAPI, store: _Store, lim: Limits) -> None:
    """``/v1/stream``, the WebSocket."""

    async def reply(text: str | None) -> list[Any]:
        """The answers to one message's text (None: a binary frame)."""
        if text is None:
            return [{"detail": "message: a binary frame (send JSON text)"}]
        if len(text.encode()) > lim.max_body_bytes:
            return [{"detail": f"message: larger than {lim.max_body_bytes} bytes"}]
        try:
            obs, _ = parse_observations(text, lim.max_batch, limits=lim)
        except BadBody as exc:
            return [{"detail": str(exc)}]
        got, why, _ = await store.decisions(obs)
        if got is None:
            return [{"detail": why}]
        return [decision_json(d) for d in got]

    @app.websocket(f"{API_PREFIX}/stream")
    async def stream(ws: WebSocket) -> None:
        """Observations in, decisions out: one JSON object per message.

        A bad message (not JSON, too deep, a binary frame, not observations) is answered
        ``{"detail": ...}`` and the socket stays open; a peer that does not read its answers
        within ``send_timeout_s`` is closed (1008), so it holds no other client up.
        """
        await ws.accept()

        async def say(data: Any) -> bool:
            try:
                await asyncio.wait_for(
                    ws.send_text(json.dumps(data, allow_nan=False)), lim.send_timeout_s
                )
            except TimeoutError:
                await ws.close(code=1008, reason="answers not read in time")
                return False
            return True

        try:
            while True:
                message = await ws.receive()
                if message["type"] == "websocket.disconnect":
                    return
                for data in await reply(message.get("text")):
                    if not await say(data):
                        return
        except WebSocketDisconnect:
            return
