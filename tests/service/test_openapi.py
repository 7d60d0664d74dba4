"""The served OpenAPI schema, tested by schemathesis against a running `save-odd serve`."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from support import AUTH, start_server

OPERATIONS = [
    "POST /v1/observations",
    "GET /v1/state",
    "GET /v1/criticality",
    "GET /v1/decisions",
    "GET /v1/model",
    "GET /healthz",
    "GET /metrics",
]


@pytest.fixture(scope="module")
def api_schema(designs, tmp_path_factory) -> Iterator[schemathesis.BaseSchema]:
    tmp = tmp_path_factory.mktemp("openapi")
    server = start_server(tmp / "k.sqlite", designs, tmp / "serve.log")
    try:
        yield schemathesis.openapi.from_url(f"{server.url}/openapi.json", headers=AUTH)
    finally:
        server.kill()


def test_the_schema_lists_every_endpoint(api_schema):
    found = {
        f"{op.method.upper()} {op.path}" for op in (r.ok() for r in api_schema.get_all_operations())
    }
    assert found == set(OPERATIONS)


@pytest.mark.parametrize("operation", OPERATIONS)
def test_api_conforms_to_its_schema(api_schema, operation):
    method, path = operation.split()
    op = api_schema[path][method]

    @given(case=op.as_strategy())
    @settings(
        max_examples=25, deadline=None, suppress_health_check=list(HealthCheck), database=None
    )
    def call(case: schemathesis.Case) -> None:
        case.call_and_validate(headers=AUTH, timeout=10)

    call()


def test_the_observations_link_to_the_reads_they_affect(api_schema):
    raw = api_schema.raw_schema["paths"]["/v1/observations"]["post"]["responses"]["200"]
    assert set(raw["links"]) == {"DecisionsSince", "StateAfter", "CriticalityAfter"}
    ids = {
        op["operationId"]
        for path in api_schema.raw_schema["paths"].values()
        for op in path.values()
        if "operationId" in op
    }
    assert {link["operationId"] for link in raw["links"].values()} <= ids


def test_api_conforms_statefully(api_schema):
    # Sequences of calls along the schema's links (observation -> decisions since it, state,
    # criticality), each response validated against the schema; bounded in count and time.
    machine = api_schema.as_state_machine()
    calls: list[tuple[str, int]] = []

    class Authenticated(machine):  # type: ignore[misc, valid-type]
        def get_call_kwargs(self, case: schemathesis.Case) -> dict[str, object]:
            return {"headers": AUTH, "timeout": 10}

        def after_call(self, response: Any, case: schemathesis.Case) -> None:
            calls.append((f"{case.method.upper()} {case.path}", response.status_code))

    Authenticated.run(
        settings=settings(
            max_examples=15,
            stateful_step_count=6,
            deadline=None,
            suppress_health_check=list(HealthCheck),
            database=None,
        )
    )
    called = {op for op, _ in calls}
    assert "POST /v1/observations" in called and len(called) >= 3, sorted(called)
    assert all(status < 500 for _, status in calls)
