"""A flood of drone ids the ground has never seen (a hostile or broken publisher) stops at
``FLEETDECK_MAX_DRONES``: the rest is dropped, counted and logged, and the known drones carry on."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import redis

from fleet.bridge import keys
from fleet.redis_values import text
from fleet.tests import messages
from fleet.tests.conftest import BRIDGE_ENV
from fleet.tests.support import BridgeProcess, DroneNode, record, wait_for, wait_record

MAX_DRONES = 3


@pytest.fixture(scope="module")
def bridge(bridge_redis_url: str, bridge_db: Path, topics: dict[str, str]) -> Iterator[BridgeProcess]:
    proc = BridgeProcess(
        bridge_redis_url, f"sqlite:///{bridge_db}", topics, **BRIDGE_ENV, FLEETDECK_MAX_DRONES=str(MAX_DRONES)
    )
    yield proc
    proc.stop()


def test_new_drones_beyond_the_limit_are_dropped_and_counted(
    drone_node: DroneNode, rdb: redis.Redis, bridge: BridgeProcess
) -> None:
    known = [f"known{i}" for i in range(MAX_DRONES)]
    for drone_id in known:
        drone_node.publish("telem", messages.telemetry(drone_id))
        wait_record(rdb, drone_id, lambda r: r["state"] == "ready", "registered")
    flood = [f"flood{i:03d}" for i in range(50)]
    for drone_id in flood:
        drone_node.publish("telem", messages.telemetry(drone_id))
    drone_node.publish("sensors", messages.sensor("flood999", "temperature", 20.0))
    drone_node.publish("telem", messages.telemetry(known[0], heading=42.0))

    def counted() -> dict[str, str] | None:
        counters = {text(k): text(v) for k, v in rdb.hgetall(keys.COUNTERS).items()}
        telemetry = int(counters.get("dropped.telemetry.fleet_full", 0))
        return counters if telemetry == len(flood) and "dropped.sensor.fleet_full" in counters else None

    counters = wait_for(counted, 10, "every message of a new drone beyond the limit counted")
    assert counters["dropped.sensor.fleet_full"] == "1"
    assert rdb.smembers(keys.DRONES) == set(known)
    assert all(record(rdb, drone_id) is None for drone_id in flood)
    latest = wait_for(
        lambda: (t := rdb.get(keys.telem(known[0]))) and '"heading": 42.0' in t and t,
        10,
        "a known drone's telemetry, still taken",
    )
    assert latest
    assert bridge.proc.poll() is None
    output = bridge.output()
    assert "already keeps 3 drones (FLEETDECK_MAX_DRONES)" in output
    assert output.count("dropped telemetry message (fleet_full)") == 1  # one line, not 50
