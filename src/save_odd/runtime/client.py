"""A client of the SAVE service (``save-odd serve``): httpx, synchronous and asynchronous.

Both clients speak the runtime's own types: :class:`Observation` in, :class:`Decision` out.

Example:
    >>> from save_odd.runtime.client import observation_json
    >>> observation_json(Observation(seq=1, t=0.0, values={"ttc_s": 80.0}))
    {'seq': 1, 't': 0.0, 'stream': 0, 'values': {'ttc_s': 80.0}}
"""

from __future__ import annotations

import json
import numbers
import socket
from collections.abc import Mapping, Sequence
from types import TracebackType
from typing import TYPE_CHECKING, Any, Generic, TypeVar

from save_odd.errors import ServiceError
from save_odd.io.closing import Closing
from save_odd.runtime.decision import Decision
from save_odd.runtime.events import Observation

if TYPE_CHECKING:
    import httpx

__all__ = [
    "NODELAY",
    "AsyncSaveClient",
    "SaveClient",
    "decision_from_json",
    "observation_json",
]


def _scalar(value: object) -> bool | int | float | str:
    item = getattr(value, "item", None)
    if callable(item) and not isinstance(value, bool | str):  # a numpy scalar
        value = item()
    if isinstance(value, bool | str):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    return str(value)


def observation_json(obs: Observation) -> dict[str, Any]:
    """An observation as the service reads it (numpy scalars become plain numbers)."""
    out: dict[str, Any] = {"seq": int(obs.seq), "t": float(obs.t), "stream": int(obs.stream)}
    if obs.situation is not None:
        out["situation"] = obs.situation
    if obs.values is not None:
        out["values"] = {str(k): _scalar(v) for k, v in obs.values.items()}
    if obs.failure is not None:
        out["failure"] = obs.failure
    return out


def decision_from_json(data: Mapping[str, Any]) -> Decision:
    """A decision as the service answers it (with its latency and replay flag)."""
    return Decision.from_dict(
        data,
        latency_s=float(data.get("latency_s", 0.0)),
        replayed=bool(data.get("replayed", False)),
    )


def _payload(obs: Observation | Sequence[Observation]) -> dict[str, Any]:
    """Request arguments: the JSON body, non-finite raw values as ``Infinity`` / ``NaN``.

    A reading such as ``ttc_s = inf`` (nothing in sight) has no standard JSON form; the
    service reads the tokens that Python's ``json`` writes for it.
    """
    data: Any = (
        observation_json(obs)
        if isinstance(obs, Observation)
        else [observation_json(o) for o in obs]
    )
    return {
        "content": json.dumps(data, allow_nan=True).encode(),
        "headers": {"content-type": "application/json"},
    }


def _decisions(data: Any) -> list[Decision]:
    if isinstance(data, dict):
        return [decision_from_json(data)]
    return [decision_from_json(d) for d in data]


def _checked(response: httpx.Response) -> Any:
    if response.status_code >= 400:
        try:
            detail = response.json().get("detail", response.text)
        except ValueError:
            detail = response.text
        raise ServiceError(
            f"{response.request.method} {response.request.url.path}: "
            f"{response.status_code} {' '.join(str(detail).split())}",
            status=response.status_code,
        )
    try:
        return response.json()
    except ValueError:
        raise ServiceError(
            f"{response.request.url.path}: the service answered no JSON", response.status_code
        ) from None


NODELAY = [(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)]
"""Socket options of the clients' connections: a small request leaves at once (no Nagle
delay waiting on the server's delayed ACK, ~40 ms a request on Linux)."""


def _headers(token: str | None) -> dict[str, str]:
    """The ``Authorization`` header; a token no header can carry is one line, not a crash."""
    if not token:
        return {}
    bad = next((c for c in token if not ("!" <= c <= "~")), None)
    if bad is not None:
        raise ServiceError(f"token: holds {bad!a}; a bearer token is printable ASCII")
    return {"Authorization": f"Bearer {token}"}


_TransportT = TypeVar("_TransportT")
_HttpT = TypeVar("_HttpT")


class _ServiceClient(Generic[_TransportT, _HttpT]):
    """What both clients hold: the service's root URL and one httpx connection pool to it.

    The arguments are :class:`SaveClient`'s; ``transport`` is of the client's kind,
    synchronous or async.
    """

    def __init__(
        self,
        base_url: str,
        *,
        token: str | None = None,
        timeout: float = 10.0,
        transport: _TransportT | None = None,
    ) -> None:
        self.base_url = base_url.rstrip("/")
        settings = {"base_url": self.base_url, "headers": _headers(token), "timeout": timeout}
        self._http: _HttpT = self._pool(settings, transport)

    def _pool(self, settings: dict[str, Any], transport: _TransportT | None) -> _HttpT:
        """The httpx client of this kind with ``settings`` (no ``transport``: TCP_NODELAY)."""
        raise NotImplementedError


class SaveClient(_ServiceClient["httpx.BaseTransport", "httpx.Client"], Closing):
    """Talk to a SAVE service: send observations, read decisions, state and model.

    Args:
        base_url: The service, e.g. ``http://127.0.0.1:8700``.
        token: The bearer token (None: an open loopback service).
        timeout: Seconds to wait for each answer.
        transport: An httpx transport (tests: ``httpx.ASGITransport`` or a mock).

    Raises:
        ServiceError: From every call, when the service cannot be reached or refuses.
    """

    def _pool(
        self, settings: dict[str, Any], transport: httpx.BaseTransport | None
    ) -> httpx.Client:
        import httpx

        return httpx.Client(
            **settings, transport=transport or httpx.HTTPTransport(socket_options=NODELAY)
        )

    def _call(self, method: str, path: str, **kwargs: Any) -> Any:
        import httpx

        try:
            response = self._http.request(method, path, **kwargs)
        except httpx.TransportError as exc:
            raise ServiceError(f"{self.base_url}{path}: cannot reach the service ({exc})") from None
        return _checked(response)

    def observe(self, obs: Observation | Sequence[Observation]) -> list[Decision]:
        """Send one observation or a batch; the decisions, in order."""
        if not isinstance(obs, Observation) and not obs:
            return []
        return _decisions(self._call("POST", "/v1/observations", **_payload(obs)))

    def state(self) -> dict[str, Any]:
        """Controller, blocked situations, violated properties, last seq of each stream."""
        return dict(self._call("GET", "/v1/state"))

    def criticality(self) -> dict[str, Any]:
        """Every situation's values and criticality on the current model."""
        return dict(self._call("GET", "/v1/criticality"))

    def decisions(self, since: int = 0) -> list[Decision]:
        """Stored decisions (every kind but ``keep``) after sequence number ``since``."""
        return _decisions(self._call("GET", "/v1/decisions", params={"since": since}))

    def model(self) -> dict[str, Any]:
        """The current augmented SCG in the project's JSON format."""
        return dict(self._call("GET", "/v1/model"))

    def healthy(self) -> bool:
        """Whether the service answers ``/healthz``."""
        try:
            return bool(self._call("GET", "/healthz").get("status") == "ok")
        except ServiceError:
            return False

    def close(self) -> None:
        """Close the connection pool."""
        self._http.close()


class AsyncSaveClient(_ServiceClient["httpx.AsyncBaseTransport", "httpx.AsyncClient"]):
    """:class:`SaveClient` for asyncio: the same calls, awaited.

    Args:
        base_url: The service, e.g. ``http://127.0.0.1:8700``.
        token: The bearer token (None: an open loopback service).
        timeout: Seconds to wait for each answer.
        transport: An httpx async transport (tests: ``httpx.ASGITransport``).
    """

    def _pool(
        self, settings: dict[str, Any], transport: httpx.AsyncBaseTransport | None
    ) -> httpx.AsyncClient:
        import httpx

        return httpx.AsyncClient(
            **settings, transport=transport or httpx.AsyncHTTPTransport(socket_options=NODELAY)
        )

    async def _call(self, method: str, path: str, **kwargs: Any) -> Any:
        import httpx

        try:
            response = await self._http.request(method, path, **kwargs)
        except httpx.TransportError as exc:
            raise ServiceError(f"{self.base_url}{path}: cannot reach the service ({exc})") from None
        return _checked(response)

    async def observe(self, obs: Observation | Sequence[Observation]) -> list[Decision]:
        """Send one observation or a batch; the decisions, in order."""
        if not isinstance(obs, Observation) and not obs:
            return []
        return _decisions(await self._call("POST", "/v1/observations", **_payload(obs)))

    async def state(self) -> dict[str, Any]:
        """Controller, blocked situations, violated properties, last seq of each stream."""
        return dict(await self._call("GET", "/v1/state"))

    async def criticality(self) -> dict[str, Any]:
        """Every situation's values and criticality on the current model."""
        return dict(await self._call("GET", "/v1/criticality"))

    async def decisions(self, since: int = 0) -> list[Decision]:
        """Stored decisions (every kind but ``keep``) after sequence number ``since``."""
        return _decisions(await self._call("GET", "/v1/decisions", params={"since": since}))

    async def model(self) -> dict[str, Any]:
        """The current augmented SCG in the project's JSON format."""
        return dict(await self._call("GET", "/v1/model"))

    async def healthy(self) -> bool:
        """Whether the service answers ``/healthz``."""
        try:
            return bool((await self._call("GET", "/healthz")).get("status") == "ok")
        except ServiceError:
            return False

    async def close(self) -> None:
        """Close the connection pool."""
        await self._http.aclose()

    async def __aenter__(self) -> AsyncSaveClient:
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        await self.close()
