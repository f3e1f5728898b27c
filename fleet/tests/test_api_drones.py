"""``GET /api/drones`` and ``GET /api/drones/{id}``: filters, sections, every field."""

from __future__ import annotations

from typing import Any

import pytest
from rest_framework.test import APIClient

from fleet.domain.events import CommandSource, SourceKind
from fleet.tests.api_support import FleetSeed

pytest_plugins = ["fleet.tests.api_fixtures"]
pytestmark = pytest.mark.django_db


def _ids(response: Any) -> list[str]:
    assert response.status_code == 200, response.content
    return [d["info"]["droneId"] for d in response.json()]


@pytest.fixture
def fleet(seed: FleetSeed) -> FleetSeed:
    """drone01 flying a takeoff with a temperature sensor; drone02 landed and ready; drone03 in
    manual mode with a camera and a temperature sensor."""
    seed.telemetry("drone01", flying=True, flight_mode="takeoff", landed_state="taking_off")
    seed.command("drone01", "takeoff", CommandSource(SourceKind.USER, "alice"), alt=3.0)
    seed.status("drone01", "takeoff", "start", altitude=3.0)
    seed.sensor("drone01", "temperature", 51.985058)
    seed.telemetry("drone02")
    seed.telemetry("drone03")
    seed.system("drone03", "start_manual")
    seed.sensor("drone03", "temperature", 20.0)
    seed.sensor("drone03", "camera", "ok")
    return seed


def test_it_returns_every_drone_as_seed_example_23(viewer: APIClient, fleet: FleetSeed) -> None:
    response = viewer.get("/api/drones")
    assert _ids(response) == ["drone01", "drone02", "drone03"]
    drone = response.json()[0]
    assert set(drone) == {"info", "telem", "sensors"}
    info = drone["info"]
    assert info["state"] == "active"
    assert info["currentCommand"]["description"] == "Takeoff with altitude 3.0m"
    assert info["currentCommand"]["cmd"] == "takeoff"
    assert info["sensors"] == ["temperature"]
    assert info["assignableToMission"] is True
    assert info["mission"] is None
    assert info["errors"] == [] and info["warns"] == []
    assert drone["telem"]["droneId"] == "drone01"
    assert drone["telem"]["landed_state"] == "taking_off"
    assert isinstance(info["lastMessage"], int)
    assert drone["sensors"] == [
        {"type": "temperature", "timestamp": drone["sensors"][0]["timestamp"], "value": 51.985058}
    ]


def test_it_filters_by_state(viewer: APIClient, fleet: FleetSeed) -> None:
    assert _ids(viewer.get("/api/drones?state=ready")) == ["drone02"]
    assert _ids(viewer.get("/api/drones?state=ready&state=manual")) == ["drone02", "drone03"]
    assert _ids(viewer.get("/api/drones?state=error")) == []


def test_it_filters_by_sensors_requiring_all_of_them(viewer: APIClient, fleet: FleetSeed) -> None:
    assert _ids(viewer.get("/api/drones?sensors=temperature")) == ["drone01", "drone03"]
    assert _ids(viewer.get("/api/drones?sensors=temperature&sensors=camera")) == ["drone03"]


def test_the_data_filter_returns_only_the_sections_asked_for(viewer: APIClient, fleet: FleetSeed) -> None:
    response = viewer.get("/api/drones?data=telem")
    assert [set(d) for d in response.json()] == [{"telem"}] * 3
    response = viewer.get("/api/drones/drone01?data=info&data=sensors")
    assert set(response.json()) == {"info", "sensors"}


def test_it_returns_one_drone(viewer: APIClient, fleet: FleetSeed) -> None:
    response = viewer.get("/api/drones/drone03")
    assert response.status_code == 200
    body = response.json()
    assert body["info"]["state"] == "manual"
    assert body["info"]["sensors"] == ["camera", "temperature"]
    assert [s["type"] for s in body["sensors"]] == ["camera", "temperature"]


def test_an_unknown_drone_is_404_naming_it(viewer: APIClient, fleet: FleetSeed) -> None:
    response = viewer.get("/api/drones/drone99")
    assert response.status_code == 404
    assert response.json()["code"] == "drone_not_found"
    assert response.json()["droneId"] == "drone99"
    assert "drone99" in response.json()["detail"]


def test_an_empty_fleet_is_an_empty_list(viewer: APIClient, seed: FleetSeed) -> None:
    response = viewer.get("/api/drones")
    assert response.status_code == 200
    assert response.json() == []


def test_a_drone_known_only_by_its_sensor_has_no_telemetry(viewer: APIClient, seed: FleetSeed) -> None:
    seed.sensor("drone07", "temperature", 18.0)
    body = viewer.get("/api/drones/drone07").json()
    assert body["info"]["state"] == "unknown"
    assert body["telem"] is None


@pytest.mark.parametrize(
    ("query", "field"),
    [
        ("state=flying", "state.0"),
        ("data=everything", "data.0"),
        ("sensors=Temp%20Sensor", "sensors.0"),
        ("stat=ready", "stat"),
    ],
)
def test_a_bad_filter_is_400_naming_the_parameter(
    viewer: APIClient, fleet: FleetSeed, query: str, field: str
) -> None:
    response = viewer.get(f"/api/drones?{query}")
    assert response.status_code == 400
    body = response.json()
    assert body["code"] == "invalid"
    assert field in body["errors"], body


def test_a_bad_data_parameter_on_one_drone_is_400(viewer: APIClient, fleet: FleetSeed) -> None:
    response = viewer.get("/api/drones/drone01?data=all")
    assert response.status_code == 400
    assert "data.0" in response.json()["errors"]


def test_an_unreachable_redis_is_503(viewer: APIClient, settings: Any, free_port: Any) -> None:
    settings.REDIS_URL = f"redis://127.0.0.1:{free_port('tcp')}/0"
    response = viewer.get("/api/drones")
    assert response.status_code == 503
    assert response.json()["code"] == "live_state_unavailable"
