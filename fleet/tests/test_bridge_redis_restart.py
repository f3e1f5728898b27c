"""Redis restarted empty: the bridge writes the whole live state again (fleet set, records,
latest telemetry, alive key), so the fleet list and the websocket's snapshot come back without a
drone having to speak, and no persistence is needed (docs/deployment.md)."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import redis

from fleet.bridge import keys
from fleet.client import FleetClient
from fleet.domain.settings import FleetSettings
from fleet.tests import messages
from fleet.tests.conftest import BRIDGE_ENV
from fleet.tests.support import BridgeProcess, DroneNode, Subscriber, wait_for, wait_record
from tests.support.present import present, stored_json
from webapp.redis_server import RedisServer


@pytest.fixture
def server() -> Iterator[RedisServer]:
    server = RedisServer()
    server.start()
    yield server
    server.stop()


def test_a_redis_restarted_empty_gets_the_live_state_back(
    server: RedisServer, bridge_db: Path, topics: dict[str, str]
) -> None:
    env = {**BRIDGE_ENV, "FLEETDECK_DRONE_TIMEOUT_MS": "600000"}
    port = server.port
    assert port is not None
    client = FleetClient(server.url, settings=FleetSettings(drone_timeout_ms=600_000))
    rdb = redis.Redis.from_url(server.url, decode_responses=True)
    node = DroneNode(topics)
    bridge = BridgeProcess(server.url, f"sqlite:///{bridge_db}", topics, **env)
    try:
        node.wait_matched()
        for drone_id in ("rr01", "rr02"):
            node.publish("telem", messages.telemetry(drone_id, heading=12.5))
            wait_record(rdb, drone_id, lambda r: r["state"] == "ready", "ready")
        client.assign_mission("rr02", "m-9")
        before = {d: json.loads(rdb.get(keys.record(d)) or "null") for d in ("rr01", "rr02")}
        assert before["rr02"]["mission"] == "m-9"
        received = wait_for(lambda: client.counters().get("received.telemetry"), 10, "the counters flushed")

        # The drones say nothing from here on: what comes back comes from the bridge's memory.
        server.stop()
        server.start(port=port)
        assert rdb.dbsize() == 0
        events = Subscriber(rdb, keys.EVENTS)
        try:
            wait_for(lambda: client.drone_ids() == ["rr01", "rr02"], 20, "the fleet set back")
            wait_for(lambda: rdb.exists(keys.ALIVE), 10, "the alive key back")
            rebuilt = events.wait(lambda e: e["event"] == "LiveStateRebuilt", "LiveStateRebuilt")
            assert rebuilt["drones"] == 2
        finally:
            events.close()
        views = {v.drone.drone_id: v for v in client.drones()}
        assert views["rr02"].drone.mission_id == "m-9"
        for drone_id in ("rr01", "rr02"):
            telemetry = views[drone_id].telemetry
            assert telemetry is not None and telemetry["heading"] == 12.5
            assert stored_json(rdb.get(keys.record(drone_id)))["state"] == before[drone_id]["state"]
        assert wait_for(lambda: client.counters().get("redis.state_rebuilt"), 10, "the counter") >= 1
        # The counts from before the restart are back, not only those made since.
        assert client.counters().get("received.telemetry", 0) >= received
        assert "Redis has lost the live state" in bridge.output()
        assert bridge.proc.poll() is None

        # And the bridge goes on as before.
        node.publish("telem", messages.telemetry("rr01", heading=99.0))
        wait_for(
            lambda: (present(client.drone("rr01")).telemetry or {}).get("heading") == 99.0,
            10,
            "new telemetry",
        )
    finally:
        bridge.stop()
        node.close()
        rdb.close()


def test_a_request_to_end_a_mission_made_while_redis_is_down_is_on_its_stream_once_redis_is_back(
    server: RedisServer, bridge_db: Path, topics: dict[str, str]
) -> None:
    port = server.port
    assert port is not None
    client = FleetClient(server.url, settings=FleetSettings(drone_timeout_ms=600_000))
    rdb = redis.Redis.from_url(server.url, decode_responses=True)
    node = DroneNode(topics)
    bridge = BridgeProcess(
        server.url, f"sqlite:///{bridge_db}", topics, **{**BRIDGE_ENV, "FLEETDECK_DRONE_TIMEOUT_MS": "600000"}
    )
    try:
        node.wait_matched()
        node.publish("telem", messages.telemetry("rr03"))
        wait_record(rdb, "rr03", lambda r: r["state"] == "ready", "ready")
        client.assign_mission("rr03", "m-10")

        server.stop()
        node.publish("telem", messages.telemetry("rr03", healthFail=["gyrometer"]))
        time.sleep(1.0)  # the bridge handles it with Redis down (its writer retries meanwhile)
        server.start(port=port)
        requests = wait_for(lambda: client.read_end_requests("m-10", timeout_s=0.5)[0], 30, "the request")
        assert [(r.drone_id, r.cause) for r in requests] == [("rr03", "drone_error")]
        assert "Redis unreachable, retrying" in bridge.output()
    finally:
        bridge.stop()
        node.close()
        rdb.close()
