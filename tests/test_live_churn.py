"""Websocket churn through a real daphne and a real Redis: thousands of sockets opened and closed
at once leave the live hub as they found it, and the next client gets its snapshot and telemetry.

Clients come and go while the hub is starting or closing its Redis subscription (the last client
leaving closes it, the next one opens another): a close that took down its successor's
connection once left clients registered for good, and new ones got 1011 or no snapshot.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
import uuid
from pathlib import Path

import redis
from websockets.asyncio.client import connect
from websockets.exceptions import WebSocketException

from fleet.bridge import batch, keys
from fleet.tests import messages
from tests.ros_probe import wait_until
from tests.support.ground import LiveSocket, web_with_user

SOCKETS = 2000
WORKERS = 8


async def _churn(url: str, count: int, workers: int) -> dict[str, int]:
    """Open and close ``count`` sockets from ``workers`` coroutines; every third reads its first
    frame, the others close at once, some before the server has even answered."""
    outcome: dict[str, int] = {}
    left = iter(range(count))

    async def worker() -> None:
        for n in left:
            try:
                async with asyncio.timeout(30), connect(url, open_timeout=30) as ws:
                    if n % 3 == 0:
                        frame = json.loads(await ws.recv())
                        key = f"first frame {frame['type']}"
                    else:
                        key = "closed at once"
            except (OSError, TimeoutError, WebSocketException) as exc:
                key = type(exc).__name__
            outcome[key] = outcome.get(key, 0) + 1

    await asyncio.gather(*(worker() for _ in range(workers)))
    return outcome


def _hub_subscriptions(client: redis.Redis) -> int:
    """Subscribers of the channels every web process's hub listens to while it has clients."""
    return sum(count for _, count in client.pubsub_numsub(keys.TELEMETRY_BATCH, keys.EVENTS))


def test_thousands_of_sockets_opened_and_closed_at_once_leave_no_stale_client(
    redis_url: str, tmp_path: Path
) -> None:
    web, token = web_with_user(redis_url, tmp_path, "churner", "viewer")
    pub = redis.Redis.from_url(redis_url, decode_responses=True)
    drone = f"churn{uuid.uuid4().hex[:6]}"
    telemetry = json.dumps(messages.telemetry(drone))
    pub.sadd(keys.DRONES, drone)
    pub.set(keys.record(drone), json.dumps({"droneId": drone}))
    pub.set(keys.telem(drone), telemetry)
    url = f"ws://127.0.0.1:{web.port}/ws/fleet?token={token}"
    reader = None
    try:
        started = time.monotonic()
        outcome = asyncio.run(_churn(url, SOCKETS, WORKERS))
        took = time.monotonic() - started
        assert sum(outcome.values()) == SOCKETS
        assert outcome.get("first frame snapshot", 0) == SOCKETS // 3 + 1, (outcome, took)

        # Every client gone: the hub has closed its subscription, so none is left registered.
        wait_until(lambda: _hub_subscriptions(pub) == 0, 30, "the hub to let go of Redis")
        reader = LiveSocket(url)
        snapshot = reader.wait(lambda f: f["type"] == "snapshot", "the snapshot")
        assert drone in snapshot["drones"]
        pub.publish(keys.TELEMETRY_BATCH, batch.encode([(drone, telemetry)]))
        reader.wait(lambda f: f["type"] == "telemetry" and drone in f["drones"], "telemetry")
        reader.close()
        reader = None
        wait_until(lambda: _hub_subscriptions(pub) == 0, 30, "the hub to let go of Redis again")
        output = web.output()
        assert "Traceback" not in output and "AssertionError" not in output, output[-6000:]
    finally:
        if reader is not None:
            reader.close()
        with contextlib.suppress(redis.RedisError):
            pub.delete(keys.record(drone), keys.telem(drone))
            pub.srem(keys.DRONES, drone)
        pub.close()
        web.stop()
