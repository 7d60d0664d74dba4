"""The served OpenAPI schema, tested by schemathesis against a running `save-odd serve`."""

from __future__ import annotations

from collections.abc import Iterator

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
