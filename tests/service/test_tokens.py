"""Tokens no HTTP header can carry are refused where they come in, in one line."""

from __future__ import annotations

import pytest

from save_odd.errors import ServiceError
from save_odd.runtime.client import AsyncSaveClient, SaveClient
from save_odd.service.auth import load_token


@pytest.mark.parametrize("token", ["sécret", "tok en", "tab\there", "🔑"])
def test_a_token_that_is_not_printable_ascii_is_refused_at_start(monkeypatch, tmp_path, token):
    monkeypatch.setenv("SAVE_ODD_TOKEN", token)
    with pytest.raises(ServiceError, match="SAVE_ODD_TOKEN: the token holds") as info:
        load_token()
    assert "\n" not in str(info.value)
    path = tmp_path / "token"
    path.write_text(token + "\n", encoding="utf-8")
    with pytest.raises(ServiceError, match=f"{path}: the token holds"):
        load_token(path)


def test_a_token_file_that_is_not_utf8_or_too_big_is_one_line(tmp_path):
    path = tmp_path / "token"
    path.write_bytes(b"\xff\xfe\x00abc")
    with pytest.raises(ServiceError, match="not UTF-8"):
        load_token(path)
    path.write_bytes(b"a" * 5000)
    with pytest.raises(ServiceError, match=r"more than the limit of 4\.0 KiB"):
        load_token(path)


def test_the_client_refuses_such_a_token_without_unicode_errors():
    with pytest.raises(ServiceError, match="printable ASCII"):
        SaveClient("http://127.0.0.1:9", token="sécret")
    with pytest.raises(ServiceError, match="printable ASCII"):
        AsyncSaveClient("http://127.0.0.1:9", token="sécret")
