"""The snapshot of a large fleet through a real daphne and a real Redis: 1,500 drones make ~1.25 MB
of JSON, more than daphne sends in one websocket message (1 MiB), so the snapshot goes in parts;
every drone arrives, once, and no telemetry comes before or between the parts, although it is
published all along. A frame daphne still refuses closes the socket with 4011, not silence."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import redis

from fleet.bridge import batch, keys
from fleet.tests import messages
from tests.ros_probe import wait_until
from tests.support.ground import LiveSocket, web_with_user

DRONES = 1500
#: A Redis database of this file's own: the drones below are the whole fleet.
REDIS_DB = 11


def _stored(drone_id: str, telemetry: dict) -> tuple[dict, dict]:
    """A drone's record as the bridge keeps it (fleet.domain.drone.Drone.to_record), and the
    telemetry it keeps beside it."""
    return {
        "droneId": drone_id,
        "registered": 1,
        "lastMessage": telemetry["timestamp"],
        "state": "ready",
        "timedOut": False,
        "manual": False,
        "currentCommand": None,
        "queuedCommand": None,
        "errors": [],
        "warns": [],
        "battery": "ok",
        "sensors": [{"type": "temperature", "value": 21.5, "timestamp": 1, "lastSeen": 1}],
        "mission": None,
        "missionEndRequested": False,
        "revision": 3,
    }, telemetry


def _fleet(url: str, records: dict[str, tuple[dict, dict]]) -> redis.Redis:
    """This file's Redis database holding exactly ``records`` (each a record and telemetry)."""
    rdb = redis.Redis.from_url(url)
    rdb.flushdb()
    pipe = rdb.pipeline(transaction=False)
    for drone_id, (record, telemetry) in records.items():
        pipe.sadd(keys.DRONES, drone_id)
        pipe.set(keys.record(drone_id), json.dumps(record))
        pipe.set(keys.telem(drone_id), json.dumps(telemetry))
    pipe.execute()
    return rdb


def _publish_until(stop: threading.Event, url: str, ids: list[str]) -> None:
    """Every drone's telemetry in one batch every 20 ms, as the bridge does under load."""
    client = redis.Redis.from_url(url)
    try:
        while not stop.wait(0.02):
            client.publish(
                keys.TELEMETRY_BATCH, batch.encode((i, json.dumps(messages.telemetry(i, seq=1))) for i in ids)
            )
    finally:
        client.close()


def test_a_snapshot_larger_than_a_websocket_message_reaches_the_client_whole_before_any_telemetry(
    redis_url: str, tmp_path: Path
) -> None:
    url = redis_url.rsplit("/", 1)[0] + f"/{REDIS_DB}"
    ids = [f"big{index:04d}" for index in range(DRONES)]
    rdb = _fleet(url, {i: _stored(i, messages.telemetry(i, seq=0)) for i in ids})
    web, token = web_with_user(url, tmp_path, "big-fleet", "viewer")
    stop = threading.Event()
    publisher = threading.Thread(target=_publish_until, args=(stop, url, ids), daemon=True)
    publisher.start()
    reader = None
    try:
        reader = LiveSocket(f"ws://127.0.0.1:{web.port}/ws/fleet?token={token}")
        reader.wait(lambda f: f["type"] == "telemetry", "telemetry after the snapshot", timeout_s=60)
        frames = reader.snapshot()
        first_telemetry = next(i for i, f in enumerate(frames) if f["type"] == "telemetry")
        parts = frames[:first_telemetry]
        assert parts and all(f["type"] == "snapshot" for f in parts), [f["type"] for f in frames[:20]]
        count = parts[0]["parts"]
        assert count > 1  # the fleet is larger than one websocket message may be
        assert [(f["part"], f["parts"]) for f in parts] == [(i, count) for i in range(1, count + 1)]
        drones = [drone_id for f in parts for drone_id in f["drones"]]
        assert sorted(drones) == ids  # every drone, once
        entry = parts[-1]["drones"][drones[-1]]
        assert entry["record"]["state"] == "ready" and entry["telemetry"]["seq"] == 0
        assert sum(len(json.dumps(f)) for f in parts) > 1 << 20
    finally:
        stop.set()
        publisher.join(5)
        if reader is not None:
            reader.close()
        web.stop()
        rdb.flushdb()
        rdb.close()


def test_a_frame_the_server_refuses_closes_the_socket_with_4011(redis_url: str, tmp_path: Path) -> None:
    """One drone's record over daphne's 1 MiB (no part can be smaller than one drone)."""
    url = redis_url.rsplit("/", 1)[0] + f"/{REDIS_DB}"
    record, telemetry = _stored("huge", messages.telemetry("huge", seq=0))
    record["errors"] = ["x" * (1 << 20)]
    rdb = _fleet(url, {"huge": (record, telemetry)})
    web, token = web_with_user(url, tmp_path, "big-drone", "viewer")
    reader = None
    try:
        reader = LiveSocket(f"ws://127.0.0.1:{web.port}/ws/fleet?token={token}")
        wait_until(lambda: reader.closed is not None, 30, "the socket to close")
        assert reader.closed == 4011
        assert reader.snapshot() == []
        assert "could not send a" in web.output()
    finally:
        if reader is not None:
            reader.close()
        web.stop()
        rdb.flushdb()
        rdb.close()
