"""A bridge stopped by SIGTERM flushes everything; the next one restores the drones from Redis."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import redis

from fleet.bridge import keys
from fleet.client import FleetClient
from fleet.domain.settings import FleetSettings
from fleet.tests import messages
from fleet.tests.conftest import BRIDGE_ENV
from fleet.tests.support import BridgeProcess, DroneNode, db_rows, record, wait_for, wait_record
from tests.support.present import present


def test_a_restarted_bridge_keeps_missions_and_flushes_its_batches_on_sigterm(
    bridge_redis_url: str, bridge_db: Path, topics: dict[str, str], rdb: redis.Redis
) -> None:
    # Timeouts longer than a restart on a loaded machine: this test is about what survives it.
    env = {
        **BRIDGE_ENV,
        "FLEETDECK_DRONE_TIMEOUT_MS": "30000",
        "FLEETDECK_SENSOR_TIMEOUT_TEMPERATURE_MS": "60000",
        "FLEETDECK_BRIDGE_DB_FLUSH_MS": "5000",
    }
    database_url = f"sqlite:///{bridge_db}"
    client = FleetClient(bridge_redis_url, settings=FleetSettings())
    first = BridgeProcess(bridge_redis_url, database_url, topics, **env)
    node = DroneNode(topics)
    try:
        node.wait_matched()
        node.publish("telem", messages.telemetry("keep01"))
        wait_record(rdb, "keep01", lambda r: r["state"] == "ready", "ready")
        client.assign_mission("keep01", "m-7")
        node.publish("sensors", messages.sensor("keep01", "temperature", 30.0))
        wait_record(rdb, "keep01", lambda r: r["sensors"], "the sensor")
        for i in range(20):
            node.publish("telem", messages.telemetry("keep01", heading=float(i)))
        wait_for(lambda: json_heading(rdb) == 19.0, 10, "the last telemetry in Redis")
        # The history is flushed every 5 s here: SIGTERM must write what is still batched.
        assert first.stop(signal.SIGTERM) == 0
        assert "Bridge stopped" in first.log_path.read_text()
        assert not rdb.exists(keys.ALIVE), "a clean stop clears the alive key"
        rows = db_rows(bridge_db, "SELECT COUNT(*) FROM fleet_telemetrysample WHERE drone_id = 'keep01'")
        assert rows[0][0] == 21
        registered = "SELECT COUNT(*) FROM fleet_eventlog WHERE drone_id = 'keep01' AND text = 'Registered'"
        assert db_rows(bridge_db, registered)[0][0] == 1

        second = BridgeProcess(bridge_redis_url, database_url, topics, **env)
        try:
            assert "1 drone(s) restored" in second.output()
            node.wait_matched()
            node.publish("telem", messages.telemetry("keep01", heading=99.0))
            wait_for(lambda: json_heading(rdb) == 99.0, 10, "telemetry through the new bridge")
            rec = present(record(rdb, "keep01"))
            assert rec["mission"] == "m-7"
            assert [s["type"] for s in rec["sensors"]] == ["temperature"]
            assert rec["state"] == "ready"
            time.sleep(0.5)
        finally:
            second.stop()
        assert db_rows(bridge_db, registered)[0][0] == 1, "a restored drone is not registered again"
    finally:
        node.close()
        first.stop()


def json_heading(rdb: redis.Redis) -> float | None:
    import json

    raw = rdb.get(keys.telem("keep01"))
    return None if raw is None else json.loads(raw)["heading"]
