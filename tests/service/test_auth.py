from __future__ import annotations

import pytest

from save_odd.errors import ServiceError
from save_odd.service.auth import TOKEN_ENV, authorised, check_bind, is_loopback, load_token


def test_token_comes_from_the_file_first_then_the_environment(tmp_path, monkeypatch):
    monkeypatch.setenv(TOKEN_ENV, " from-env \n")
    assert load_token() == "from-env"
    f = tmp_path / "token"
    f.write_text("\n from-file \nsecond line\n")
    assert load_token(f) == "from-file"
    monkeypatch.delenv(TOKEN_ENV)
    assert load_token() is None
    monkeypatch.setenv(TOKEN_ENV, "   ")
    assert load_token() is None


@pytest.mark.parametrize(
    ("content", "message"), [(None, "cannot read the token file"), ("  \n", "token file is empty")]
)
def test_a_bad_token_file_is_one_line(tmp_path, content, message):
    f = tmp_path / "token"
    if content is not None:
        f.write_text(content)
    with pytest.raises(ServiceError, match=message) as exc:
        load_token(f)
    assert str(exc.value).startswith(str(f)) and "\n" not in str(exc.value)


@pytest.mark.parametrize(
    ("host", "loopback"),
    [
        ("127.0.0.1", True),
        ("127.8.0.1", True),
        ("::1", True),
        ("localhost", True),
        ("0.0.0.0", False),
        ("::", False),
        ("192.168.1.4", False),
        ("example.org", False),
    ],
)
def test_loopback(host, loopback):
    assert is_loopback(host) is loopback
    if loopback:
        check_bind(host, None)
    else:
        with pytest.raises(ServiceError, match="beyond loopback needs a token"):
            check_bind(host, None)
    check_bind(host, "t")


@pytest.mark.parametrize(
    ("header", "ok"),
    [
        ("Bearer tok", True),
        ("bearer tok", True),
        ("Bearer  tok ", True),
        ("Bearer tok2", False),
        ("Bearer", False),
        ("Basic tok", False),
        ("tok", False),
        (None, False),
    ],
)
def test_authorised(header, ok):
    assert authorised(header, "tok") is ok
    assert authorised(header, None) is True
