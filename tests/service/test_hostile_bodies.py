"""Hostile bodies and sequence numbers: each is a status or one line, never a 500 or a loss."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient
from support import AUTH, TOKEN

from save_odd.service import create_app

OK = {"seq": 1, "t": 0.0, "values": {"d": "low", "ttc_s": 20.0}}
DEEP = "[" * 1000 + "]" * 1000
HUGE = "9" * 401


@pytest.fixture
def client(toy):
    with TestClient(create_app(toy, token=TOKEN), headers=AUTH) as c:
        yield c


def post(client, text):
    return client.post(
        "/v1/observations", content=text, headers={"content-type": "application/json"}
    )


@pytest.mark.parametrize(
    ("text", "found"),
    [
        (DEEP, "nested deeper than 16 levels"),
        ('{"seq": 1, "t": 0, "values": {"a": ' + "[" * 900 + "]" * 900 + "}}", "nested deeper"),
        ('{"seq": ' + HUGE + ', "t": 0.0, "situation": "s1"}', "a number of 401 characters"),
        ('{"seq": 1, "t": ' + HUGE + ', "situation": "s1"}', "a number of 401 characters"),
        ('{"seq": 1, "t": 1' + "0" * 400 + '.5, "situation": "s1"}', "a number of 403 characters"),
        ('{"seq": 1, "t": 0.0, "values": {"ttc_s": ' + HUGE + "}}", "a number of 401"),
        ('{"seq": 1, "t": 0.0, "stream": false, "situation": "s1"}', "body.stream: Input should"),
        ('{"seq": true, "t": 0.0, "situation": "s1"}', "body.seq: Input should be a valid int"),
        ('{"seq": 1, "t": "0", "situation": "s1"}', "body.t: Input should be a valid number"),
        (b"\xff\xfe{}", "body: not JSON"),
    ],
)
def test_a_hostile_body_is_422_in_one_line(client, text, found):
    r = post(client, text)
    assert r.status_code == 422, r.text
    detail = r.json()["detail"]
    assert found in detail and "\n" not in detail and "Traceback" not in detail


def test_a_batch_with_one_hostile_observation_is_refused_whole(client):
    batch = "[" + json.dumps(OK) + ', {"seq": 2, "t": ' + HUGE + ', "situation": "s1"}]'
    r = post(client, batch)
    assert r.status_code == 422 and "401 characters" in r.json()["detail"]
    assert client.get("/v1/state").json()["last_seq"] == 0  # nothing of it stored
    assert post(client, json.dumps([OK])).status_code == 200  # the good part alone is taken


def test_the_websocket_answers_hostile_messages_and_stays_open(client):
    with client.websocket_connect("/v1/stream") as ws:
        ws.send_bytes(b"\x00\x01binary")
        assert "binary frame" in ws.receive_json()["detail"]
        ws.send_text(DEEP)
        assert "nested deeper" in ws.receive_json()["detail"]
        ws.send_text('{"seq": ' + HUGE + ', "t": 0}')
        assert "401 characters" in ws.receive_json()["detail"]
        ws.send_text(json.dumps(OK))  # still open, still working
        assert ws.receive_json()["seq"] == 1


def obs(seq, stream=0, failure=None, t=0.0, d="low"):
    out = {"seq": seq, "t": t, "stream": stream, "values": {"d": d, "ttc_s": 20.0}}
    if failure:
        out["failure"] = failure
    return out


def test_sequence_numbers_are_per_stream(client):
    a = post(client, json.dumps([obs(1, 0), obs(2, 0)])).json()
    b = post(client, json.dumps([obs(1, 1), obs(2, 1)])).json()  # the same numbers elsewhere
    assert [d["kind"] for d in a + b if d["kind"] in ("replay", "out_of_order")] == []
    state = client.get("/v1/state").json()
    assert state["streams"] == {"0": 2, "1": 2} and state["transitions"] == 2


def test_a_reused_seq_with_other_content_is_a_conflict_and_not_dropped_silently(client):
    assert post(client, json.dumps(obs(7))).json()["kind"] != "replay"
    same = post(client, json.dumps(obs(7))).json()
    assert same["replayed"] is True  # a true duplicate
    other = post(client, json.dumps(obs(7, failure="f1"))).json()
    assert other["kind"] == "conflict" and other["replayed"] is False
    assert "already received with other content" in other["reason"]
    older = post(client, json.dumps(obs(5, failure="f1"))).json()
    assert older["kind"] == "out_of_order" and "last seq 7" in older["reason"]
    assert client.get("/v1/state").json()["transitions"] == 0  # neither was counted
    later = post(client, json.dumps(obs(8, failure="f1"))).json()  # resent under a new number
    assert later["kind"] not in ("conflict", "out_of_order", "replay", "reject")
    assert client.get("/v1/state").json()["transitions"] == 2  # s -> s and s -> f1 counted


def test_a_seq_or_t_far_ahead_does_not_lock_the_stream(client):
    assert post(client, json.dumps(obs(1))).status_code == 200
    jump = post(client, json.dumps(obs(9007199254740992))).json()
    assert jump["kind"] == "reject" and "more than 1000000 past" in jump["reason"]
    late = post(client, json.dumps(obs(2, t=9007199254740992.0))).json()
    assert late["kind"] == "reject" and "s past" in late["reason"]
    fine = post(client, json.dumps(obs(2, t=1.0))).json()  # neither moved anything
    assert fine["kind"] not in ("reject", "out_of_order", "conflict")
    assert client.get("/v1/state").json()["streams"] == {"0": 2}


def test_a_full_disk_answers_507_in_one_line_and_stores_nothing(client):
    host = client.app.state.host
    conn = host.loop.knowledge._conn
    assert post(client, json.dumps(obs(1))).status_code == 200
    (pages,) = conn.execute("PRAGMA page_count").fetchone()
    conn.execute(f"PRAGMA max_page_count = {pages}")
    big = [obs(i, t=float(i), d="low" if i % 2 else "none") for i in range(2, 400)]
    r = post(client, json.dumps(big))
    assert r.status_code == 507, r.text
    detail = r.json()["detail"]
    assert "knowledge base: cannot store" in detail and "\n" not in detail
    conn.execute("PRAGMA max_page_count = 1073741823")
    assert client.get("/v1/state").json()["streams"] == {"0": 1}
    again = post(client, json.dumps(big))  # nothing was lost or half stored: all fresh
    assert again.status_code == 200 and not any(d["replayed"] for d in again.json())


def test_422_bodies_match_the_advertised_schema(client):
    spec = client.get("/openapi.json").json()
    post_422 = spec["paths"]["/v1/observations"]["post"]["responses"]["422"]
    ref = post_422["content"]["application/json"]["schema"]["$ref"]
    assert ref.endswith("/Problem")
    get_422 = spec["paths"]["/v1/decisions"]["get"]["responses"]["422"]
    assert get_422["content"]["application/json"]["schema"]["$ref"].endswith("/Problem")
    r = client.get("/v1/decisions", params={"since": -1})
    assert r.status_code == 422 and isinstance(r.json()["detail"], str)
