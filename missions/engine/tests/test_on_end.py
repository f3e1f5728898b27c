"""on_end without a bridge: nothing is queued to fly later."""

from __future__ import annotations

import time

from fleet.bridge import keys
from fleet.client import FleetClient
from fleet.domain.drone import Drone, DroneState
from fleet.tests.support import store_drone
from missions.engine.on_end import apply_on_end
from tests.ros_probe import fake_telemetry


def test_no_action_is_queued_while_the_bridge_is_down(bare_fleet: FleetClient) -> None:
    client = bare_fleet.redis
    telemetry = fake_telemetry("stranded01", 40.0, -8.0)  # armed, in the air
    now = int(time.time() * 1000)
    drone = Drone("stranded01", now, now, telemetry, DroneState.HOLD, mission_id="m-gone")
    store_drone(client, drone, received_ms=now)
    client.delete(keys.ALIVE, keys.COMMANDS)
    notes: list[str] = []
    try:
        apply_on_end("return", ["stranded01"], bare_fleet, "m-gone", notes.append)
    finally:
        client.delete(keys.record("stranded01"), keys.telem("stranded01"))
        client.srem(keys.DRONES, "stranded01")
    assert notes == ["on_end: could not send return to stranded01: no heartbeat of the fleet bridge in Redis"]
    assert client.llen(keys.COMMANDS) == 0
