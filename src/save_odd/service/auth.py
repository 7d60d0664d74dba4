"""Access to the service: the bearer token, where it comes from, and who may bind where."""

from __future__ import annotations

import hmac
import ipaddress
import os
from pathlib import Path

from save_odd.errors import ServiceError
from save_odd.io.text import read_text

__all__ = ["TOKEN_ENV", "authorised", "check_bind", "check_token", "is_loopback", "load_token"]

TOKEN_ENV = "SAVE_ODD_TOKEN"
"""Environment variable holding the bearer token."""


def check_token(token: str, where: str) -> str:
    """``token`` when an HTTP header can carry it: printable ASCII, no spaces.

    Raises:
        ServiceError: It holds anything else (a header is bytes; a non-ASCII token could never
            be sent, so nobody could authenticate).
    """
    bad = next((c for c in token if not ("!" <= c <= "~")), None)
    if bad is not None:
        raise ServiceError(f"{where}: the token holds {bad!a}; use printable ASCII without spaces")
    return token


def load_token(token_file: str | Path | None = None, *, env: str = TOKEN_ENV) -> str | None:
    """The token from ``token_file`` (first line), else the environment, else None.

    It is never taken from the command line, where other users of the machine see it.

    Raises:
        ServiceError: The file cannot be read, is not UTF-8, holds no token, or a token that
            is not printable ASCII.
    """
    if token_file is not None:
        path = Path(token_file)
        text = read_text(path, what="the token file", error=ServiceError, limit=4096)
        lines = text.strip().splitlines()
        token = lines[0].strip() if lines else ""
        if not token:
            raise ServiceError(f"{path}: the token file is empty")
        return check_token(token, str(path))
    token = os.environ.get(env, "").strip()
    return check_token(token, env) if token else None


def is_loopback(host: str) -> bool:
    """Whether ``host`` only listens on this machine (``localhost``, 127.0.0.0/8, ``::1``)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind(host: str, token: str | None) -> None:
    """Refuse to listen beyond loopback without a token.

    Raises:
        ServiceError: ``host`` is not a loopback address and there is no token.
    """
    if token is None and not is_loopback(host):
        raise ServiceError(
            f"--host {host}: binding beyond loopback needs a token "
            f"(set {TOKEN_ENV} or give --token-file)"
        )


def authorised(header: str | None, token: str | None) -> bool:
    """Whether an ``Authorization`` header carries the token (always, when there is none)."""
    if token is None:
        return True
    if header is None:
        return False
    scheme, _, given = header.partition(" ")
    if scheme.lower() != "bearer":
        return False
    return hmac.compare_digest(given.strip().encode(), token.encode())
