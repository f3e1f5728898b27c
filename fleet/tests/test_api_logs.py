"""``GET /api/drones/logs``: the event log as plain text."""

from __future__ import annotations

import re
from datetime import UTC, datetime
from typing import Any

import pytest
from rest_framework.test import APIClient

from fleet.domain.events import CommandSource, SourceKind
from fleet.models import EventLog
from fleet.tests.api_support import FleetSeed

pytest_plugins = ["fleet.tests.api_fixtures"]
pytestmark = pytest.mark.django_db

LINE = re.compile(r"^\d{4}-\d{2}-\d{2} \d{2}:\d{2}:\d{2},\d{3} (INFO|WARN|ERROR) [A-Za-z0-9_.-]+ - .+$")


@pytest.fixture
def logged(seed: FleetSeed) -> FleetSeed:
    """drone01 registers, a user sends it a takeoff that starts; drone02 registers with a failed
    health check."""
    seed.telemetry("drone01")
    seed.command("drone01", "takeoff", CommandSource(SourceKind.USER, "alice"), alt=10.0)
    seed.status("drone01", "takeoff", "start", altitude=10.0)
    seed.telemetry("drone02", healthFail=["globalPos"])
    assert seed.save_log() >= 4
    return seed


def _lines(response: Any) -> list[str]:
    assert response.status_code == 200, response.content
    assert response["Content-Type"] == "text/plain; charset=utf-8"
    return b"".join(response.streaming_content).decode().splitlines()


def test_every_line_has_the_seed_format(viewer: APIClient, logged: FleetSeed) -> None:
    lines = _lines(viewer.get("/api/drones/logs"))
    assert len(lines) == EventLog.objects.count()
    assert all(LINE.match(line) for line in lines), lines
    assert any(line.endswith("INFO drone01 - Registered") for line in lines)
    assert any(line.endswith("INFO drone01 - Start takeoff with altitude 10.0m") for line in lines)
    assert any("ERROR drone02 - Failed health check" in line for line in lines)


def test_lines_are_oldest_first_with_milliseconds(viewer: APIClient, db: None) -> None:
    at = datetime(2021, 1, 24, 17, 4, 15, 369_000, tzinfo=UTC)
    EventLog.objects.create(timestamp=at.replace(second=30), drone_id="drone02", level="INFO", text="Later",
                            source_kind="drone", source_name="drone02")  # fmt: skip
    EventLog.objects.create(timestamp=at, drone_id="drone01", level="INFO", text="Registered",
                            source_kind="drone", source_name="drone01")  # fmt: skip
    assert _lines(viewer.get("/api/drones/logs")) == [
        "2021-01-24 17:04:15,369 INFO drone01 - Registered",
        "2021-01-24 17:04:30,369 INFO drone02 - Later",
    ]


def test_the_command_line_names_who_sent_it(viewer: APIClient, logged: FleetSeed) -> None:
    sent = EventLog.objects.get(source_kind="user")
    assert sent.source_name == "alice"
    assert sent.drone_id == "drone01"
    assert any("alice" in line for line in _lines(viewer.get("/api/drones/logs")))


def test_it_filters_by_drone(viewer: APIClient, logged: FleetSeed) -> None:
    lines = _lines(viewer.get("/api/drones/logs?droneId=drone02"))
    assert lines and all(" drone02 - " in line for line in lines)
    both = _lines(viewer.get("/api/drones/logs?droneId=drone01&droneId=drone02"))
    assert len(both) == EventLog.objects.count()


def test_it_filters_by_level(viewer: APIClient, logged: FleetSeed) -> None:
    errors = _lines(viewer.get("/api/drones/logs?loglevel=error"))
    assert errors and all(" ERROR " in line for line in errors)
    info_or_error = _lines(viewer.get("/api/drones/logs?loglevel=info&loglevel=error"))
    assert {line.split()[2] for line in info_or_error} == {"INFO", "ERROR"}


def test_limit_keeps_the_last_lines(viewer: APIClient, logged: FleetSeed) -> None:
    every = _lines(viewer.get("/api/drones/logs"))
    assert _lines(viewer.get("/api/drones/logs?limit=2")) == every[-2:]


def test_ground_events_without_a_drone_are_shown_as_ground(viewer: APIClient, db: None) -> None:
    EventLog.objects.create(timestamp=datetime.now(UTC), drone_id="", level="WARN", text="Bridge restarted",
                            source_kind="ground", source_name="bridge")  # fmt: skip
    [line] = _lines(viewer.get("/api/drones/logs"))
    assert line.endswith("WARN ground - Bridge restarted")


def test_debug_rows_are_not_served(viewer: APIClient, db: None) -> None:
    EventLog.objects.create(timestamp=datetime.now(UTC), drone_id="drone01", level="DEBUG", text="noise",
                            source_kind="drone", source_name="drone01")  # fmt: skip
    assert _lines(viewer.get("/api/drones/logs")) == []


def test_the_route_is_not_taken_for_a_drone_id(viewer: APIClient, logged: FleetSeed) -> None:
    response = viewer.get("/api/drones/logs")
    assert response.status_code == 200
    assert response["Content-Type"].startswith("text/plain")


@pytest.mark.parametrize(
    ("query", "field"),
    [
        ("loglevel=debug", "loglevel.0"),
        ("droneId=bad%20id", "droneId.0"),
        ("limit=0", "limit"),
        ("level=info", "level"),
    ],
)
def test_a_bad_filter_is_400_in_text(viewer: APIClient, db: None, query: str, field: str) -> None:
    response = viewer.get(f"/api/drones/logs?{query}")
    assert response.status_code == 400
    assert response["Content-Type"].startswith("text/plain")
    assert response.content.decode().startswith("invalid: ")
    assert field in response.content.decode()
