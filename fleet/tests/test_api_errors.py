"""Every error under ``/api/`` is JSON ``{code, detail}``, also those Django answers itself (no
route, a body too large, a refused Host, an unexpected exception), with ``DEBUG`` on (a laptop) and
off; paths outside the API keep Django's HTML pages."""

from __future__ import annotations

from typing import Any

import pytest
from django.http import HttpRequest, HttpResponse
from django.test import Client
from django.urls import path
from rest_framework.decorators import api_view, permission_classes
from rest_framework.permissions import AllowAny
from rest_framework.request import Request
from rest_framework.test import APIClient

from fleet.tests.api_support import FleetSeed
from webapp.urls import urlpatterns as project_urlpatterns

pytest_plugins = ["fleet.tests.api_fixtures"]
pytestmark = [pytest.mark.django_db, pytest.mark.urls(__name__)]


def _broken_page(request: HttpRequest) -> HttpResponse:
    raise RuntimeError("a bug in a page")


@api_view(["GET"])
@permission_classes([AllowAny])
def _broken_endpoint(request: Request) -> HttpResponse:
    raise RuntimeError("a bug in an endpoint")


# The project's routes, plus two that fail as a bug would, one inside the API and one outside.
urlpatterns = [
    *project_urlpatterns,
    path("api/broken", _broken_endpoint),
    path("api/broken-page", _broken_page),
    path("broken-page", _broken_page),
]


@pytest.fixture(params=[False, True], ids=["debug-off", "debug-on"])
def debug(request: pytest.FixtureRequest, settings: Any) -> bool:
    settings.DEBUG = request.param
    return request.param


@pytest.fixture
def anyone() -> Client:
    return Client(raise_request_exception=False)


def _json_error(response: Any, status: int, code: str) -> dict[str, Any]:
    assert response.status_code == status, response.content[:300]
    assert response["Content-Type"] == "application/json", response.content[:300]
    body = response.json()
    assert body["code"] == code and isinstance(body["detail"], str) and body["detail"], body
    return body


def test_a_body_of_10_megabytes_is_413_in_json(debug: bool, client_as: Any, bridge_running: Any) -> None:
    operator = client_as("operator", auth="token")
    body = b'{"mode": "action", "cmd": "land", "pad": "' + b"x" * 10_000_000 + b'"}'
    response = operator.post("/api/drones/drone01/cmd", body, content_type="application/json")
    detail = _json_error(response, 413, "request_too_large")["detail"]
    assert "2621440-byte limit" in detail


@pytest.mark.parametrize(
    "drone_path",
    [
        "a" * 65,
        "drone%0001",
        "drone%0A01",
        "drone%C2%8401",
        "drone%FF01",
        "drone%2F01",
    ],
    ids=["65 characters", "%00", "%0A", "%C2%84", "%FF", "%2F"],
)
@pytest.mark.parametrize("method", ["get", "post", "delete"])
def test_a_drone_id_the_routes_refuse_is_404_in_json(
    debug: bool, viewer: APIClient, fleet_redis: Any, drone_path: str, method: str
) -> None:
    suffix = "/cmd" if method == "post" else ""
    response = getattr(viewer, method)(f"/api/drones/{drone_path}{suffix}")
    detail = _json_error(response, 404, "not_found")["detail"]
    assert "no API endpoint matches" in detail and "[A-Za-z0-9_.-]{1,64}" in detail


def test_a_path_no_api_route_knows_is_404_in_json(debug: bool, anyone: Client) -> None:
    for unknown in ("/api/nothing", "/api/", "/api", "/api/drones/drone01/cmd/extra"):
        _json_error(anyone.get(unknown), 404, "not_found")


@pytest.mark.parametrize("page", ["/api/docs", "/api/schema"])
def test_the_docs_and_schema_with_a_bad_token_are_401_in_json(debug: bool, anyone: Client, page: str) -> None:
    response = anyone.get(page, HTTP_AUTHORIZATION="Token 0123456789abcdef0123456789abcdef01234567")
    _json_error(response, 401, "authentication_failed")
    assert response["WWW-Authenticate"] == "Token"


def test_the_docs_and_schema_still_serve_html_and_yaml(anyone: Client) -> None:
    assert anyone.get("/api/docs")["Content-Type"].startswith("text/html")
    assert anyone.get("/api/schema")["Content-Type"].startswith("application/vnd.oai.openapi")


def test_a_host_that_is_not_allowed_is_400_in_json(debug: bool, anyone: Client) -> None:
    response = anyone.get("/api/drones", HTTP_HOST="evil.example")
    _json_error(response, 400, "bad_request")


def test_an_unexpected_exception_is_500_in_json_without_its_text(debug: bool, anyone: Client) -> None:
    for broken in ("/api/broken", "/api/broken-page"):
        body = _json_error(anyone.get(broken), 500, "server_error")
        assert "a bug in" not in body["detail"] and "Traceback" not in body["detail"]


def test_pages_outside_the_api_keep_djangos_html(debug: bool, anyone: Client) -> None:
    for url, status in (("/nothing", 404), ("/broken-page", 500)):
        response = anyone.get(url)
        assert response.status_code == status
        assert response["Content-Type"].startswith("text/html")
    refused = anyone.get("/healthz", HTTP_HOST="evil.example")
    assert refused.status_code == 400 and refused["Content-Type"].startswith("text/html")


def test_the_event_log_keeps_its_text_errors_and_a_browser_the_browsable_api(
    viewer: APIClient, seed: FleetSeed
) -> None:
    text = viewer.get("/api/drones/logs?limit=0")
    assert text.status_code == 400 and text["Content-Type"].startswith("text/plain")
    assert text.content.decode().startswith("invalid: ")
    page = viewer.get("/api/drones/unknown01", HTTP_ACCEPT="text/html")
    assert page.status_code == 404 and page["Content-Type"].startswith("text/html")
    assert b"drone_not_found" in page.content
