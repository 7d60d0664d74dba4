from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient
from starlette.testclient import WebSocketDenialResponse
from support import AUTH, TOKEN, toy_stream

from save_odd.errors import OptionError
from save_odd.runtime.client import decision_from_json, observation_json
from save_odd.service import Limits, create_app
from save_odd.service.app import BadBody, parse_observations

OBS = {"seq": 1, "t": 0.0, "values": {"d": "low", "ttc_s": 20.0}}


@pytest.fixture
def client(toy):
    with TestClient(create_app(toy, token=TOKEN), headers=AUTH) as c:
        yield c


def test_one_observation_gets_its_decision(client):
    r = client.post("/v1/observations", json=OBS)
    assert r.status_code == 200
    d = r.json()
    assert d["seq"] == 1 and d["kind"] in ("keep", "adapt", "unresolved", "recovered")
    assert d["situation"] is not None and d["replayed"] is False and d["latency_s"] > 0


def test_a_batch_is_answered_in_order_and_resent_seqs_replay(client, tmp_path):
    obs = [observation_json(o) for o in toy_stream(120)]
    first = client.post("/v1/observations", json=obs[:80]).json()
    assert [d["seq"] for d in first] == list(range(1, 81))
    again = client.post("/v1/observations", json=obs[70:120]).json()
    for d, old in zip(again[:10], first[70:80], strict=True):
        assert d["replayed"] is True
        if old["kind"] != "keep":
            assert decision_from_json(d) == decision_from_json(old)  # the stored decision
        else:
            assert d["kind"] == "replay"
    assert all(d["replayed"] is False for d in again[10:])
    state = client.get("/v1/state").json()
    assert state["last_seq"] == 120 and state["streams"] == {"0": 120, "1": 119}
    stored = client.get("/v1/decisions", params={"since": 0}).json()
    every = first + again[10:]
    assert [d["seq"] for d in stored] == [d["seq"] for d in every if d["kind"] != "keep"]
    later = client.get("/v1/decisions", params={"since": stored[0]["seq"]}).json()
    assert later == stored[1:]


def test_read_endpoints(client):
    client.post("/v1/observations", json=[observation_json(o) for o in toy_stream(100)])
    crit = client.get("/v1/criticality").json()
    assert len(crit["situations"]) == 4 and crit["last_seq"] == 100
    model = client.get("/v1/model").json()
    assert model["format"] == "save-odd/augmented-scg" and len(model["situations"]) == 4
    assert client.get("/healthz").json() == {"status": "ok"}
    assert "/v1/observations" in client.get("/openapi.json").json()["paths"]


def test_metrics_count_observations_decisions_and_checks(client):
    obs = [observation_json(o) for o in toy_stream(30)]
    client.post("/v1/observations", json=obs)
    client.post("/v1/observations", json=obs[0])  # a replay
    text = client.get("/metrics").text
    assert "save_odd_observations_total 31.0" in text
    kinds = {
        line.split('"')[1]: float(line.split()[-1])
        for line in text.splitlines()
        if line.startswith("save_odd_decisions_total{")
    }
    assert sum(kinds.values()) == 31 and kinds["replay"] >= 1
    assert "save_odd_loop_latency_seconds_count 30.0" in text
    assert "save_odd_model_check_seconds_count" in text
    assert "save_odd_last_seq 30.0" in text


@pytest.mark.parametrize(
    ("method", "path"),
    [
        ("GET", "/v1/state"),
        ("GET", "/v1/criticality"),
        ("GET", "/v1/decisions"),
        ("GET", "/v1/model"),
        ("GET", "/metrics"),
        ("GET", "/openapi.json"),
        ("POST", "/v1/observations"),
    ],
)
@pytest.mark.parametrize("header", [None, "Bearer wrong", f"Basic {TOKEN}", TOKEN])
def test_every_endpoint_but_healthz_needs_the_token(toy, method, path, header):
    with TestClient(create_app(toy, token=TOKEN)) as c:
        headers = {} if header is None else {"Authorization": header}
        r = c.request(method, path, headers=headers, json=OBS)
        assert r.status_code == 401
        assert r.headers["www-authenticate"] == "Bearer"
        assert c.get("/healthz").status_code == 200
        assert c.get("/v1/state", headers=AUTH).json()["last_seq"] == 0  # nothing was stored


def test_without_a_token_the_service_is_open(toy):
    with TestClient(create_app(toy)) as c:
        assert c.get("/v1/state").status_code == 200


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"t": 0.0}, "body.seq: Field required"),
        ({"seq": 0, "t": 0.0}, "body.seq: Input should be greater than or equal to 1"),
        ({"seq": "x", "t": 0.0}, "body.seq: Input should be a valid integer"),
        ({"seq": 1, "t": 0.0, "stream": -1}, "body.stream: Input should be greater than"),
        ({"seq": 1, "t": 0.0, "bogus": 1}, "body.bogus: Extra inputs are not permitted"),
        ({"seq": 1, "t": 0.0, "values": {"d": [1]}}, "body.values.d."),
        ({"seq": 1, "t": 0.0, "situation": ""}, "body.situation: String should have at least"),
        ([OBS, {"seq": 2}], "body.1.t: Field required"),
        ([], "body: an empty batch"),
        ("x", "body: expected an observation"),
    ],
)
def test_a_bad_body_gets_422_with_one_line_naming_the_field(client, body, field):
    r = client.post("/v1/observations", json=body)
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert isinstance(detail, str) and "\n" not in detail
    assert detail.startswith(field), detail


def test_non_finite_time_and_non_json_are_422(client):
    r = client.post(
        "/v1/observations", content=b'{"seq": 1, "t": NaN}', headers={"content-type": "x"}
    )
    assert r.status_code == 422 and r.json()["detail"].startswith("body.t: ")
    r = client.post("/v1/observations", content=b"{not json")
    assert r.status_code == 422 and r.json()["detail"].startswith("body: not JSON")
    r = client.get("/v1/decisions", params={"since": -1})
    assert r.status_code == 422
    assert r.json()["detail"] == "query.since: Input should be greater than or equal to 0"


def test_bodies_and_batches_have_limits(toy):
    limits = Limits(max_body_bytes=4096, max_batch=5)
    with TestClient(create_app(toy, token=TOKEN, limits=limits), headers=AUTH) as c:
        obs = [observation_json(o) for o in toy_stream(6)]
        r = c.post("/v1/observations", json=obs)
        assert r.status_code == 422
        assert r.json()["detail"] == "body: a batch of 6 observations, at most 5"
        r = c.post("/v1/observations", content=b"[" + b" " * 5000 + b"]")
        assert r.status_code == 413
        assert r.json()["detail"] == "body: larger than 4096 bytes"
        chunked = c.post("/v1/observations", content=iter([b"[", b" " * 3000, b" " * 3000, b"]"]))
        assert chunked.status_code == 413  # no length declared: counted as it comes
        assert c.get("/v1/state").json()["last_seq"] == 0
        assert len(c.post("/v1/observations", json=obs[:5]).json()) == 5


@pytest.mark.parametrize(("body", "batch"), [(1023, 1), (4096, 0)])
def test_limits_are_checked(body, batch):
    with pytest.raises(OptionError, match="must be >="):
        Limits(max_body_bytes=body, max_batch=batch)


def test_parse_observations_reads_one_or_many():
    one, single = parse_observations(json.dumps(OBS), 10)
    assert single and one[0].seq == 1 and one[0].values == {"d": "low", "ttc_s": 20.0}
    many, single = parse_observations(json.dumps([OBS, {**OBS, "seq": 2}]), 10)
    assert not single and [o.seq for o in many] == [1, 2]
    with pytest.raises(BadBody, match="at most 1"):
        parse_observations(json.dumps([OBS, OBS]), 1)


def test_websocket_stream_answers_one_decision_per_message(client):
    obs = [observation_json(o) for o in toy_stream(12)]
    with client.websocket_connect("/v1/stream") as ws:
        ws.send_text(json.dumps(obs[0]))
        assert ws.receive_json()["seq"] == 1
        ws.send_text(json.dumps(obs[1:4]))  # a batch: one message per decision
        assert [ws.receive_json()["seq"] for _ in range(3)] == [2, 3, 4]
        ws.send_text('{"seq": 0}')
        assert ws.receive_json()["detail"].startswith("body.seq: ")
        ws.send_text(json.dumps(obs[0]))
        assert ws.receive_json()["replayed"] is True
    assert client.get("/v1/state").json()["last_seq"] == 4


def test_websocket_refuses_a_missing_token(toy):
    with TestClient(create_app(toy, token=TOKEN)) as c:
        for headers in ({}, {"Authorization": "Bearer wrong"}):
            with (
                pytest.raises(WebSocketDenialResponse) as exc,
                c.websocket_connect("/v1/stream", headers=headers),
            ):
                pass  # pragma: no cover - the handshake is refused
            assert exc.value.status_code == 401
        with c.websocket_connect("/v1/stream", headers=AUTH) as ws:
            ws.send_text(json.dumps(OBS))
            assert ws.receive_json()["seq"] == 1
