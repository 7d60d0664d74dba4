"""SAVE as a network service: the MAPE-K loop behind FastAPI (``save-odd serve``).

It needs the ``service`` extra (FastAPI, uvicorn, prometheus-client); ``import save_odd`` and
``save-odd --help`` do not load it.
"""

from __future__ import annotations

try:
    import fastapi as _fastapi  # noqa: F401
    import prometheus_client as _prometheus  # noqa: F401
except ImportError as _exc:  # pragma: no cover - the extra is part of the test environment
    from save_odd.errors import DependencyNotInstalled

    raise DependencyNotInstalled(
        f"the SAVE service needs the 'service' extra ({_exc.name} is missing): "
        "pip install 'save-odd[service]'"
    ) from None

from save_odd.service.app import API_PREFIX, create_app
from save_odd.service.auth import TOKEN_ENV, check_bind, is_loopback, load_token
from save_odd.service.host import LatestSystem, LoopHost, ServiceSetup
from save_odd.service.limits import Limits

__all__ = [
    "API_PREFIX",
    "TOKEN_ENV",
    "LatestSystem",
    "Limits",
    "LoopHost",
    "ServiceSetup",
    "check_bind",
    "create_app",
    "is_loopback",
    "load_token",
]
