"""The snapshot read in one script from a real Redis: every drone of the set once, in the order of
its ids, its record and telemetry exactly as stored (``null`` when missing), in parts of bounded
size."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Iterator

import pytest
import redis
import redis.asyncio as aioredis

from fleet.bridge import keys
from fleet.live.coalesce import MAX_FRAME_CHARS
from fleet.live.snapshot import read_snapshot
from tests.support.redis_db import flushed_database

#: Redis database of these tests (fleet/live/tests/test_websocket.py has 5).
REDIS_DB = 12


@pytest.fixture
def snapshot_redis(redis_url: str) -> Iterator[str]:
    yield from flushed_database(redis_url, REDIS_DB)


def _read(url: str) -> list[str]:
    async def read() -> list[str]:
        client = aioredis.Redis.from_url(url, decode_responses=True)
        try:
            return await read_snapshot(client)
        finally:
            await client.aclose()

    return asyncio.run(read())


def test_an_empty_fleet_is_one_empty_part(snapshot_redis: str) -> None:
    assert [json.loads(part) for part in _read(snapshot_redis)] == [
        {"type": "snapshot", "part": 1, "parts": 1, "drones": {}}
    ]


def test_every_drone_once_in_id_order_with_its_values_as_stored(snapshot_redis: str) -> None:
    client = redis.Redis.from_url(snapshot_redis)
    # Text a JSON parser and re-serialiser would change: spacing, escapes, float digits, non-ASCII.
    stored_telemetry = (
        '{"seq": 7, "lat":40.630000000000003, "note":"\\u00e9t\\u00e9 \\"x\\"\\n", "name":"héllo ✈"}'
    )
    client.sadd(keys.DRONES, "d-b", "d.a", "D_c", "no-record", "no-telemetry")
    for drone_id in ("d-b", "d.a", "D_c", "no-telemetry"):
        client.set(keys.record(drone_id), json.dumps({"droneId": drone_id, "state": "ready"}))
    for drone_id in ("d-b", "d.a", "D_c", "no-record"):
        client.set(keys.telem(drone_id), stored_telemetry)

    (part,) = _read(snapshot_redis)

    assert part.startswith('{"type":"snapshot","part":1,"parts":1,"drones":{"D_c":')
    drones = json.loads(part)["drones"]
    assert list(drones) == ["D_c", "d-b", "d.a", "no-record", "no-telemetry"]
    assert drones["no-record"] == {"record": None, "telemetry": json.loads(stored_telemetry)}
    record = {"droneId": "no-telemetry", "state": "ready"}
    assert drones["no-telemetry"] == {"record": record, "telemetry": None}
    assert f'"telemetry":{stored_telemetry}}}' in part  # the drone's own text, not a re-encoding


def test_a_large_fleet_comes_in_bounded_parts_holding_every_drone(snapshot_redis: str) -> None:
    client = redis.Redis.from_url(snapshot_redis)
    ids = [f"drone{i:04d}" for i in range(1000)]
    pipe = client.pipeline(transaction=False)
    for drone_id in ids:
        pipe.sadd(keys.DRONES, drone_id)
        pipe.set(keys.record(drone_id), json.dumps({"droneId": drone_id, "pad": "r" * 500}))
        pipe.set(keys.telem(drone_id), json.dumps({"droneId": drone_id, "pad": "t" * 500}))
    pipe.execute()

    parts = [json.loads(text) for text in _read(snapshot_redis)]

    assert len(parts) > 1
    assert all(len(text) <= MAX_FRAME_CHARS for text in _read(snapshot_redis))
    assert [(p["part"], p["parts"]) for p in parts] == [(i, len(parts)) for i in range(1, len(parts) + 1)]
    seen = [drone_id for p in parts for drone_id in p["drones"]]
    assert seen == ids
    assert all(p["drones"][d]["record"]["droneId"] == d for p in parts for d in p["drones"])
