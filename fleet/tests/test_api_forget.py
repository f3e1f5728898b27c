"""``DELETE /api/drones/{id}``: an admin forgets a drone, through the real bridge."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
import redis
from rest_framework.test import APIClient

from fleet.tests import messages
from fleet.tests.support import BridgeProcess, DroneNode, wait_record

pytest_plugins = ["fleet.tests.api_fixtures"]
pytestmark = pytest.mark.django_db


@pytest.fixture
def api_on_bridge(bridge_redis_url: str, bridge: BridgeProcess, settings: Any) -> None:
    settings.REDIS_URL = bridge_redis_url  # the API reads what this module's bridge writes


def _silent_drone(drone_node: DroneNode, rdb: redis.Redis, drone_id: str) -> None:
    drone_node.publish("telem", messages.telemetry(drone_id))
    wait_record(rdb, drone_id, lambda r: r["timedOut"], "timed out", 10)


def test_an_admin_forgets_a_timed_out_drone(
    client_as: Callable[..., APIClient], api_on_bridge: None, drone_node: DroneNode, rdb: redis.Redis
) -> None:
    admin = client_as("admin", "token")
    drone_node.publish("telem", messages.telemetry("api-gone01"))
    wait_record(rdb, "api-gone01", lambda r: r["state"] == "ready", "ready")
    still_sending = admin.delete("/api/drones/api-gone01")
    assert still_sending.status_code == 409
    assert still_sending.json()["code"] == "drone_not_forgettable"
    assert "still sending" in still_sending.json()["detail"]
    wait_record(rdb, "api-gone01", lambda r: r["timedOut"], "timed out", 10)
    response = admin.delete("/api/drones/api-gone01")
    assert response.status_code == 204, response.content
    assert admin.get("/api/drones/api-gone01").status_code == 404
    assert "api-gone01" not in {d["droneId"] for d in admin.get("/api/drones").json()}
    assert admin.delete("/api/drones/api-gone01").status_code == 404


@pytest.mark.parametrize("case", [("operator", 403), ("viewer", 403), ("anonymous", 401)], ids=str)
def test_only_admins_may_forget_a_drone(
    client_as: Callable[..., APIClient],
    api_on_bridge: None,
    drone_node: DroneNode,
    rdb: redis.Redis,
    case: tuple[str, int],
) -> None:
    persona, code = case
    _silent_drone(drone_node, rdb, f"api-kept-{persona}")
    assert client_as(persona).delete(f"/api/drones/api-kept-{persona}").status_code == code
    assert client_as("admin").get(f"/api/drones/api-kept-{persona}").status_code == 200


def test_a_drone_on_a_mission_is_not_forgotten(
    client_as: Callable[..., APIClient], api_on_bridge: None, drone_node: DroneNode, rdb: redis.Redis
) -> None:
    from fleet.api.deps import get_fleet_client

    drone_node.publish("telem", messages.telemetry("api-mission01"))
    wait_record(rdb, "api-mission01", lambda r: r["state"] == "ready", "ready")
    get_fleet_client().assign_mission("api-mission01", "m-9")
    wait_record(rdb, "api-mission01", lambda r: r["timedOut"], "timed out", 10)
    response = client_as("admin").delete("/api/drones/api-mission01")
    assert response.status_code == 409
    assert response.json()["missionId"] == "m-9"


def test_forgetting_without_a_bridge_is_503(client_as: Callable[..., APIClient], fleet_redis: Any) -> None:
    response = client_as("admin").delete("/api/drones/drone01")
    assert response.status_code == 503
    assert response.json()["code"] == "bridge_not_running"
