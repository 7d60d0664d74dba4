from __future__ import annotations

import asyncio

import pytest

from save_odd.service.limits import BodyLimit


async def echo(scope, receive, send):
    body = b""
    while True:
        message = await receive()
        body += message.get("body", b"")
        if not message.get("more_body"):
            break
    await send({"type": "http.response.start", "status": 200, "headers": []})
    await send({"type": "http.response.body", "body": body})


def call(chunks, headers=()):
    messages = [
        {"type": "http.request", "body": c, "more_body": i < len(chunks) - 1}
        for i, c in enumerate(chunks)
    ]
    sent = []

    async def receive():
        return messages.pop(0)

    async def send(message):
        sent.append(message)

    scope = {"type": "http", "headers": list(headers)}
    asyncio.run(BodyLimit(echo, 10)(scope, receive, send))
    return sent[0]["status"], sent[1]["body"]


@pytest.mark.parametrize(
    ("chunks", "headers", "status"),
    [
        ([b"12345"], [], 200),
        ([b"1234567890"], [], 200),
        ([b"12345", b"678901"], [], 413),  # streamed: counted as it comes
        ([b"1"], [(b"content-length", b"11")], 413),  # declared too large: not read
        ([b"1"], [(b"content-length", b"x")], 200),
    ],
)
def test_body_limit(chunks, headers, status):
    got, body = call(chunks, headers)
    assert got == status
    if status == 413:
        assert body == b'{"detail": "body: larger than 10 bytes"}'


def test_other_scopes_pass():
    seen = []

    async def app(scope, receive, send):
        seen.append(scope["type"])

    asyncio.run(BodyLimit(app, 10)({"type": "lifespan"}, None, None))
    assert seen == ["lifespan"]
