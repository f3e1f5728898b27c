"""The OpenAPI schema (drf-spectacular) is valid, lists every endpoint with the codes it really
answers, and the bodies the API really sends validate against it."""

from __future__ import annotations

from typing import Any

import pytest
from drf_spectacular.generators import SchemaGenerator
from drf_spectacular.validation import validate_schema
from jsonschema import Draft202012Validator
from rest_framework.test import APIClient

from agent.protocol.schemas import COMMAND_MODES
from fleet.api.urls import router
from fleet.bridge import keys
from fleet.tests.api_support import FakeBridgeEnd, FleetSeed

pytest_plugins = ["fleet.tests.api_fixtures"]

EXPECTED = {
    ("/api/drones", "get"): {"200", "400", "401", "403", "503"},
    ("/api/drones/{id}", "get"): {"200", "400", "401", "403", "404", "503"},
    ("/api/drones/{id}", "delete"): {"204", "401", "403", "404", "409", "503"},
    ("/api/drones/{id}/cmd", "post"): {"200", "400", "401", "403", "404", "409", "415", "429", "503"},
    ("/api/drones/logs", "get"): {"200", "400", "401", "403"},
}


@pytest.fixture(scope="module")
def schema() -> dict[str, Any]:
    return SchemaGenerator().get_schema(request=None, public=True)


def _validator(schema: dict[str, Any], ref: dict[str, Any]) -> Draft202012Validator:
    # "#/components/..." refs resolve against the root: carry the components along.
    return Draft202012Validator({**ref, "components": schema["components"]})


def _body_schema(schema: dict[str, Any], path: str, method: str, code: int) -> dict[str, Any]:
    content = schema["paths"][path][method]["responses"][str(code)]["content"]
    return next(iter(content.values()))["schema"]


def test_the_schema_is_valid_openapi(schema: dict[str, Any]) -> None:
    assert schema["openapi"].startswith("3.1")
    validate_schema(schema)


def test_it_lists_every_endpoint_with_its_response_codes(schema: dict[str, Any]) -> None:
    operations = {
        (path, method): set(op["responses"])
        for path, item in schema["paths"].items()
        if path.startswith("/api/drones")
        for method, op in item.items()
    }
    assert operations == EXPECTED


def test_every_route_of_the_api_is_in_the_schema(schema: dict[str, Any]) -> None:
    routes = {"/api/" + str(url.pattern).strip("^$").replace("(?P<id>[A-Za-z0-9_.-]{1,64})", "{id}")
              for url in router.urls}  # fmt: skip
    assert routes == {path for path, _ in EXPECTED}


def test_the_command_body_is_every_command_of_the_protocol(schema: dict[str, Any]) -> None:
    request = schema["paths"]["/api/drones/{id}/cmd"]["post"]["requestBody"]
    assert request["required"] is True
    variants = schema["components"]["schemas"]["Command"]["oneOf"]
    assert sorted(v["title"] for v in variants) == sorted(COMMAND_MODES)
    command = _validator(schema, {"$ref": "#/components/schemas/Command"})
    assert command.is_valid({"mode": "action", "cmd": "takeoff", "alt": 5.0})
    assert not command.is_valid({"mode": "action", "cmd": "takeoff", "altitude": 5.0})


def test_the_log_is_documented_as_plain_text(schema: dict[str, Any]) -> None:
    responses = schema["paths"]["/api/drones/logs"]["get"]["responses"]
    assert set(responses["200"]["content"]) == {"text/plain"}
    assert set(responses["400"]["content"]) == {"text/plain"}


@pytest.mark.django_db
def test_real_responses_validate_against_the_schema(
    schema: dict[str, Any], seed: FleetSeed, bridge_running: Any, operator: APIClient
) -> None:
    seed.telemetry("drone01", flying=True)
    seed.sensor("drone01", "temperature", 30.5)
    seed.telemetry("drone02", battery=0.03)
    seed.sensor("drone09")  # no telemetry: state unknown, telem null

    def check(response: Any, path: str, method: str) -> None:
        body_schema = _body_schema(schema, path, method, response.status_code)
        errors = list(_validator(schema, body_schema).iter_errors(response.json()))
        assert not errors, (path, response.status_code, [e.message for e in errors])

    def command(drone: str, cmd: str, query: str = "", client: APIClient = operator) -> Any:
        response = client.post(
            f"/api/drones/{drone}/cmd{query}", {"mode": "action", "cmd": cmd}, format="json"
        )
        check(response, "/api/drones/{id}/cmd", "post")
        return response

    check(operator.get("/api/drones"), "/api/drones", "get")
    check(operator.get("/api/drones?data=info"), "/api/drones", "get")
    check(operator.get("/api/drones?state=bogus"), "/api/drones", "get")
    check(operator.get("/api/drones/drone09"), "/api/drones/{id}", "get")
    check(operator.get("/api/drones/nope"), "/api/drones/{id}", "get")
    assert command("drone01", "land").status_code == 200
    assert command("drone01", "x").status_code == 400
    assert command("drone02", "arm").status_code == 409
    assert command("nope", "arm").status_code == 404
    assert command("drone01", "arm", client=APIClient()).status_code == 401
    seed.redis.delete(keys.COMMANDS)  # the fake bridge answers the next command queued
    bridge = FakeBridgeEnd(seed.redis)
    bridge.answer([("start", False)])
    waited = command("drone01", "land", "?wait=start&timeout=5")
    bridge.join()
    assert waited.json()["status"] is not None
    seed.redis.delete(keys.ALIVE)
    assert command("drone01", "land").status_code == 503
