from __future__ import annotations

import asyncio
import sys
from pathlib import Path

import httpx
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "service"))

from support import TOKEN, live, toy_setup, toy_stream

from save_odd.errors import ServiceError
from save_odd.runtime import Observation
from save_odd.runtime.client import (
    AsyncSaveClient,
    SaveClient,
    decision_from_json,
    observation_json,
)
from save_odd.service import LoopHost, create_app


@pytest.fixture
def url(tmp_path):
    with live(create_app(toy_setup(tmp_path / "k.sqlite"), token=TOKEN)) as u:
        yield u


def in_process(tmp_path, observations):
    host = LoopHost(toy_setup(tmp_path / "ref.sqlite"))
    try:
        return host.observe(observations)
    finally:
        host.close()


def test_sync_client_round_trip(url, tmp_path):
    obs = toy_stream(150)
    expected = in_process(tmp_path, obs)
    with SaveClient(url, token=TOKEN, timeout=5) as client:
        assert client.healthy()
        got = client.observe(obs[0]) + client.observe(obs[1:100])
        got += [d for o in obs[100:] for d in client.observe(o)]
        assert got == expected
        assert client.observe([]) == []
        again = client.observe(obs[5])
        assert again[0].replayed
        state = client.state()
        assert state["last_seq"] == 150 and state["controller"] == expected[-1].controller
        stored = client.decisions()
        assert [d.seq for d in stored] == [d.seq for d in expected if d.kind != "keep"]
        assert client.decisions(since=stored[-1].seq) == []
        assert len(client.criticality()["situations"]) == 4
        assert client.model()["sinks"] == list(expected[-1].blocked)


def test_async_client_round_trip(url, tmp_path):
    obs = toy_stream(80)
    expected = in_process(tmp_path, obs)

    async def run():
        async with AsyncSaveClient(url, token=TOKEN, timeout=5) as client:
            assert await client.healthy()
            got = await client.observe(obs[:40])
            for o in obs[40:]:
                got += await client.observe(o)
            assert await client.observe([]) == []
            state = await client.state()
            stored = await client.decisions()
            crit = await client.criticality()
            model = await client.model()
            return got, state, stored, crit, model

    got, state, stored, crit, model = asyncio.run(run())
    assert got == expected
    assert state["last_seq"] == 80
    assert [d.seq for d in stored] == [d.seq for d in expected if d.kind != "keep"]
    assert crit["last_seq"] == 80 and model["situations"] == ["s1", "s2", "s3", "s4"]


@pytest.mark.parametrize(("token", "status"), [(None, 401), ("wrong", 401)])
def test_refusals_are_one_line_service_errors(url, token, status):
    with SaveClient(url, token=token) as client:
        with pytest.raises(ServiceError) as exc:
            client.state()
        assert exc.value.status == status
        assert str(exc.value) == "GET /v1/state: 401 missing or wrong bearer token"
        assert client.healthy()  # /healthz needs no token


def test_a_bad_observation_is_a_422_naming_the_field(url):
    with SaveClient(url, token=TOKEN) as client:
        with pytest.raises(ServiceError, match=r"^POST /v1/observations: 422 body.seq: ") as exc:
            client.observe(Observation(seq=0, t=0.0, situation="s1"))
        assert exc.value.status == 422


def test_unreachable_service():
    def refuse(request: httpx.Request) -> httpx.Response:
        raise httpx.ConnectError("refused", request=request)

    with SaveClient("http://127.0.0.1:9", transport=httpx.MockTransport(refuse)) as client:
        with pytest.raises(ServiceError, match="cannot reach the service") as exc:
            client.state()
        assert exc.value.status is None
        assert client.healthy() is False

    async def run():
        transport = httpx.MockTransport(refuse)
        async with AsyncSaveClient("http://127.0.0.1:9", transport=transport) as client:
            with pytest.raises(ServiceError, match="cannot reach the service"):
                await client.state()
            return await client.healthy()

    assert asyncio.run(run()) is False


def test_an_answer_that_is_not_json():
    transport = httpx.MockTransport(lambda r: httpx.Response(200, text="<html>"))
    with (
        SaveClient("http://x", transport=transport) as client,
        pytest.raises(ServiceError, match="answered no JSON"),
    ):
        client.state()
    transport = httpx.MockTransport(lambda r: httpx.Response(502, text="Bad gateway\nproxy"))
    with (
        SaveClient("http://x", transport=transport) as client,
        pytest.raises(ServiceError, match=r"^GET /v1/state: 502 Bad gateway proxy$"),
    ):
        client.state()


def test_observation_json_makes_numpy_plain():
    obs = Observation(
        seq=np.int64(3),
        t=np.float32(1.5),
        stream=np.int32(2),
        values={"a": np.int64(2), "b": np.float64(0.5), "c": np.bool_(True), "d": "x"},
        failure="f1",
    )
    data = observation_json(obs)
    assert data == {
        "seq": 3,
        "t": 1.5,
        "stream": 2,
        "values": {"a": 2, "b": 0.5, "c": True, "d": "x"},
        "failure": "f1",
    }
    assert [type(v) for v in data["values"].values()] == [int, float, bool, str]


def test_decision_from_json_defaults():
    d = decision_from_json({"seq": 1, "t": 0.0, "stream": 0, "kind": "keep"})
    assert d.latency_s == 0.0 and d.replayed is False and d.blocked == ()
