"""Who may call what, for every endpoint (netbox-style: one table, every persona).

Anonymous clients get 401 (with ``WWW-Authenticate: Token``), logged-in users without the role 403,
viewers read, operators and admins also command; by session and by token alike.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pytest
from rest_framework.test import APIClient

from fleet.tests.api_support import PERSONAS, FleetSeed

pytest_plugins = ["fleet.tests.api_fixtures"]


@dataclass(frozen=True)
class Endpoint:
    method: str
    url: str
    allowed: frozenset[str]
    body: dict[str, Any] | None = None

    def call(self, client: APIClient) -> Any:
        if self.method == "post":
            return client.post(self.url, self.body, format="json")
        return client.get(self.url)


READERS = frozenset({"viewer", "operator", "admin"})
COMMANDERS = frozenset({"operator", "admin"})
ENDPOINTS = {
    "list": Endpoint("get", "/api/drones", READERS),
    "retrieve": Endpoint("get", "/api/drones/drone01", READERS),
    "logs": Endpoint("get", "/api/drones/logs", READERS),
    "cmd": Endpoint("post", "/api/drones/drone01/cmd", COMMANDERS, {"mode": "action", "cmd": "arm"}),
}


@pytest.fixture
def ready(seed: FleetSeed, bridge_running: Any) -> FleetSeed:
    seed.telemetry("drone01")
    return seed


def _expected(endpoint: Endpoint, persona: str) -> int:
    if persona == "anonymous":
        return 401
    return 200 if persona in endpoint.allowed else 403


#: Every persona by session and by token; an anonymous client has no token.
CALLERS = [(p, a) for p in PERSONAS for a in ("session", "token") if not (p == "anonymous" and a == "token")]


@pytest.mark.django_db
@pytest.mark.parametrize(("persona", "auth"), CALLERS)
@pytest.mark.parametrize("name", sorted(ENDPOINTS))
def test_each_persona_gets_the_status_its_role_allows(
    name: str,
    persona: str,
    auth: str,
    client_as: Callable[..., APIClient],
    ready: FleetSeed,
) -> None:
    endpoint = ENDPOINTS[name]
    response = endpoint.call(client_as(persona, auth))
    assert response.status_code == _expected(endpoint, persona), response.content
    if response.status_code == 401:
        assert response["WWW-Authenticate"] == "Token"
    if response.status_code == 403:
        assert b"role" in response.content  # names what is missing (JSON, or text for the log)


@pytest.mark.django_db
def test_a_wrong_token_is_refused_with_401(fleet_redis: Any) -> None:
    client = APIClient()
    client.credentials(HTTP_AUTHORIZATION="Token 0123456789abcdef0123456789abcdef01234567")
    response = client.get("/api/drones")
    assert response.status_code == 401
    assert response.json()["code"] == "authentication_failed"


@pytest.mark.django_db
def test_an_inactive_operator_cannot_command(make_user: Callable[..., Any], seed: FleetSeed) -> None:
    from accounts.roles import Role

    user = make_user("gone", Role.OPERATOR)
    user.is_active = False
    user.save()
    client = APIClient()
    client.force_authenticate(user)
    response = client.post("/api/drones/drone01/cmd", {"mode": "action", "cmd": "arm"}, format="json")
    assert response.status_code == 403


@pytest.mark.django_db
def test_a_session_command_without_csrf_token_is_refused(
    make_user: Callable[..., Any], seed: FleetSeed, bridge_running: Any
) -> None:
    from accounts.roles import Role

    seed.telemetry("drone01")
    client = APIClient(enforce_csrf_checks=True)
    client.force_login(make_user("csrf-operator", Role.OPERATOR))
    response = client.post("/api/drones/drone01/cmd", {"mode": "action", "cmd": "arm"}, format="json")
    assert response.status_code == 403
    assert "CSRF" in response.json()["detail"]


@pytest.mark.django_db
def test_the_schema_and_docs_are_public(client: Any) -> None:
    assert client.get("/api/schema").status_code == 200
    assert client.get("/api/docs").status_code == 200


def _token_client(user: Any) -> APIClient:
    from accounts.tokens import issue_token

    client = APIClient()
    client.credentials(HTTP_AUTHORIZATION=f"Token {issue_token(user)}")
    return client


@pytest.mark.django_db
def test_an_inactive_users_token_is_refused_with_401(make_user: Callable[..., Any], fleet_redis: Any) -> None:
    from accounts.roles import Role

    user = make_user("gone-token", Role.OPERATOR)
    user.is_active = False
    user.save()
    response = _token_client(user).get("/api/drones")
    assert response.status_code == 401
    assert "inactive" in response.json()["detail"]


@pytest.mark.django_db
def test_a_token_user_in_several_role_groups_has_the_highest(
    make_user: Callable[..., Any], ready: FleetSeed
) -> None:
    from django.contrib.auth.models import Group

    from accounts.roles import Role

    user = make_user("viewer-and-operator", Role.VIEWER)
    user.groups.add(Group.objects.get(name=Role.OPERATOR.value))
    response = _token_client(user).post("/api/drones/drone01/cmd", ENDPOINTS["cmd"].body, format="json")
    assert response.status_code == 200, response.content
